"""The wheel carries the robot description, so an installed package finds its URDF and meshes."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import pru_upr

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_wheel_ships_the_description(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    (wheel,) = tmp_path.glob("pru_upr-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    meshes = {p.name for p in pru_upr.description.packaged_mesh_dir().glob("*.stl")}
    assert meshes and {f"pru_upr/meshes/{m}" for m in meshes} <= names
    for f in ("pru_upr/urdf/pru_upr.urdf", "pru_upr/urdf/pru_upr.yaml", "pru_upr/data/paper.toml", "pru_upr/py.typed"):
        assert f in names, f


def test_top_level_description_folders_are_the_packaged_ones():
    assert (ROOT / "urdf").resolve() == pru_upr.packaged_urdf_path().parent.resolve()
    assert (ROOT / "meshes" / "platform.stl").resolve().is_file()
