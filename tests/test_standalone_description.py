"""A description written with its meshes loads in Pinocchio and yourdfpy from its folder alone."""

import dataclasses
import os

import numpy as np
import pytest

from pru_upr import description


@pytest.fixture
def standalone(params, tmp_path):
    mine = dataclasses.replace(params, geometry=dataclasses.replace(params.geometry, l1=0.27, l2=0.27), name="mine")
    out = tmp_path / "desc"
    written = description.write_description(mine, out, meshes=True)
    return mine, out, written


def test_meshes_are_copied_and_referenced_relatively(standalone):
    _, out, written = standalone
    stls = sorted(p.name for p in (out / "meshes").iterdir())
    assert stls == sorted(p.name for p in description.packaged_mesh_dir().glob("*.stl")) and len(stls) >= 9
    assert {p.name for p in written} >= {"pru_upr.urdf", "pru_upr.yaml", *stls}
    text = (out / "pru_upr.urdf").read_text()
    assert "package://" not in text and 'filename="meshes/link.stl"' in text


def test_pinocchio_loads_it_from_the_folder_alone(standalone, tmp_path, monkeypatch):
    import pinocchio as pin

    mine, out, _ = standalone
    monkeypatch.chdir(tmp_path)  # nothing relative to the working directory
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    model, collision, visual = pin.buildModelsFromUrdf(str(out / "pru_upr.urdf"), package_dirs=[str(out)])
    assert model.nq == 12 and visual.ngeoms > 0 and collision.ngeoms == visual.ngeoms
    for g in visual.geometryObjects:
        assert g.meshPath.startswith(str(out)) and os.path.exists(g.meshPath), g.meshPath
    assert model.inertias[model.getJointId("link_1_joint")].mass == mine.bodies.link_1.mass


def test_yourdfpy_loads_it_from_the_folder_alone(standalone, tmp_path, monkeypatch):
    import yourdfpy

    _, out, _ = standalone
    monkeypatch.chdir(tmp_path)
    robot = yourdfpy.URDF.load(str(out / "pru_upr.urdf"))
    assert len(robot.scene.geometry) > 0
    assert len(robot.actuated_joints) == 12
    verts = np.concatenate([m.vertices for m in robot.scene.geometry.values()])
    assert np.isfinite(verts).all() and np.ptp(verts, axis=0).max() > 0.01
