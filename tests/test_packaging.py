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
    for f in ("pru_upr/urdf/pru_upr.urdf", "pru_upr/urdf/pru_upr.yaml", "pru_upr/urdf/pru_upr.xml",
              "pru_upr/data/paper.toml", "pru_upr/py.typed"):
        assert f in names, f


def test_top_level_description_folders_are_copies_of_the_packaged_ones():
    """The top-level urdf/ and meshes/ are plain files (no symlinks), equal to the packaged ones.

    The packaged files under src/pru_upr/ are the ones importlib.resources finds in every install
    mode (wheel, ``pip install -e .``, PYTHONPATH=src); the top-level copies are for readers of the
    repository. Regenerate both with ``python -m pru_upr.cli.urdf --write --top-level .``.
    """
    packaged = {"urdf": pru_upr.packaged_urdf_path().parent, "meshes": pru_upr.description.packaged_mesh_dir()}
    for folder, source in packaged.items():
        top = ROOT / folder
        assert top.is_dir() and not top.is_symlink(), top
        names = sorted(p.name for p in top.iterdir())
        assert names == sorted(p.name for p in source.iterdir() if p.is_file()), folder
        for name in names:
            assert not (top / name).is_symlink(), name
            assert (top / name).read_bytes() == (source / name).read_bytes(), (
                f"{folder}/{name} differs from the packaged file; "
                "run python -m pru_upr.cli.urdf --write --top-level ."
            )
