"""Every notebook runs top to bottom on a fresh kernel, and its key cells print what they should."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))
#: A cell that runs longer than this (s) fails: a guard against hangs, not a speed target.
TIME_LIMIT = 60


def _text(nb) -> str:
    out = []
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            if o.output_type == "stream":
                out.append(o.text)
            elif o.output_type in ("execute_result", "display_data"):
                out.append(o.data.get("text/plain", ""))
                out.append(o.data.get("text/html", "")[:200])
                out.append(o.data.get("text/markdown", ""))
    return "\n".join(out)


EXPECTED = {
    "01_kinematics_and_workspace.ipynb": ["q = [0.30944199 0.28587229 0.13923135] m", "WorkspaceError", "<iframe"],
    "02_dynamics_two_solvers.ipynb": [
        "max |delta|",
        "rank of J_c              9",
        "screw theory minus Pinocchio",
        "tool-point error",
    ],
    "03_dynamic_manipulability.ipynb": ["omega_T =", "relative difference", "<iframe"],
    "04_control.ipynb": [
        "screw path minus Pinocchio path, tool point:",
        "computed torque after the first 50 ms: max tool-point error",
        "with the wrong model: max tool error",
        "my PD through the encoder",
        "<iframe",
    ],
    "05_calibration.ipynb": [
        "prediction error on other poses",
        "compensated error on other targets",
        "screw minus Pinocchio on the calibrated robot",
        "units?",
    ],
    "06_design.ipynb": ["free variables: ['l1', 'l2', 'a1', 'a2', 'a3', 'b3', 'H']", "feasible: True", "DesignStudy("],
}


#: Code cells (found by a string in their source) whose output must hold a PNG image.
IMAGES = {
    "02_dynamics_two_solvers.ipynb": ["plot_forces"],
    "03_dynamic_manipulability.ipynb": ["plot_dme_maps"],
    "05_calibration.ipynb": ["cal.figure()"],
    "06_design.ipynb": ["study.figure()"],
}


def _outputs(cell) -> list[str]:
    return [f"{o.output_type}: {list(o.get('data', {}))}" for o in cell.outputs]


def test_every_notebook_is_listed():
    assert {p.name for p in NOTEBOOKS} == set(EXPECTED)


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "outputs must be stripped in git"
    resources = {"metadata": {"path": str(tmp_path)}}
    client = NotebookClient(nb, timeout=TIME_LIMIT, kernel_name="python3", resources=resources)
    client.execute()
    text = _text(nb)
    for expected in EXPECTED[path.name]:
        assert expected in text, f"{path.name}: {expected!r} not in the outputs"
    for needle in IMAGES.get(path.name, ()):
        cell = next(c for c in nb.cells if c.cell_type == "code" and needle in c.source)
        shown = [o for o in cell.outputs if o.output_type in ("execute_result", "display_data")]
        images = [o for o in shown if "image/png" in o.data]
        assert images, f"{path.name}: the cell calling {needle} shows no image, only {_outputs(cell)}"
        assert len(images[0].data["image/png"]) > 20_000, "the figure is a blank or tiny PNG"
