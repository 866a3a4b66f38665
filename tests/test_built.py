"""The robot as built: build errors, their compatibility, and the kinematics of a built set."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pru_upr import Parameters
from pru_upr import kinematics as K
from pru_upr.build import BuildErrors
from pru_upr.errors import ParameterError

PAPER = Parameters.paper()
RNG = np.random.default_rng(7)
ETA = np.stack([RNG.uniform(0.10, 0.22, 40), RNG.uniform(-0.4, 0.4, 40), RNG.uniform(-0.4, 0.4, 40)], axis=-1)


def built(seed: int, position: float = 1e-3, angle: float = np.radians(0.5)) -> Parameters:
    return PAPER.perturbed(position=position, angle=angle, seed=seed)


# --- the error model --------------------------------------------------------------------------
def test_ideal_is_default_and_paper_unchanged() -> None:
    assert PAPER.geometry.errors == BuildErrors()
    assert PAPER.geometry.is_ideal
    assert "errors" not in PAPER.to_dict()["geometry"]


def test_toml_round_trip_of_a_built_set(tmp_path) -> None:
    p = built(3)
    path = tmp_path / "built.toml"
    p.to_toml(path)
    assert "[geometry.errors]" in path.read_text()
    back = Parameters.from_toml(path)
    assert back == p
    assert back.geometry.errors == p.geometry.errors


def test_perturbed_is_seeded_compatible_and_sized() -> None:
    a, b, c = built(1), built(1), built(2)
    assert a == b and a != c
    e = a.geometry.errors
    assert e.slider_1_axis[1] == 0.0 and e.slider_2_axis[1] == 0.0
    assert e.anchor_1[0] == e.anchor_2[0] and e.anchor_1[2] == e.anchor_2[2]
    p1, p2 = e.planes()
    assert abs(p1 - p2) < 1e-15
    assert max(abs(v) for v in e.slider_1 + e.anchor_3) <= 1e-3
    assert max(abs(v) for v in e.piston_3_axis) <= np.radians(0.5)


@pytest.mark.parametrize(
    ("errors", "field"),
    [
        ({"slider_1_axis": (0.0, 1e-3)}, "geometry.errors.slider_1_axis[1]"),
        ({"ujoint_1": (3e-4, 0.0, 0.0)}, "geometry.errors.ujoint_2[0]"),
        ({"anchor_1": (0.0, 0.0, 3e-4)}, "geometry.errors.anchor_2[2]"),
        ({"anchor_2": (3e-4, 0.0, 0.0)}, "geometry.errors.anchor_2[0]"),
    ],
)
def test_incompatible_set_is_refused_with_field_and_gap(errors: dict, field: str) -> None:
    with pytest.raises(ParameterError, match="loops would be left open by about") as info:
        dataclasses.replace(PAPER.geometry, errors=BuildErrors(**errors))
    assert info.value.field == field


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ({"anchor_3": [True, 0.0, 0.0]}, "geometry.errors.anchor_3[0]"),
        ({"anchor_3": [float("nan"), 0.0, 0.0]}, "geometry.errors.anchor_3[0]"),
        ({"tool": [0.0, 0.0]}, "geometry.errors.tool"),
        ({"piston_3_axis": [0.0, 1.0]}, "geometry.errors.piston_3_axis[1]"),
        ({"nonsense": [0.0, 0.0, 0.0]}, "geometry.errors.nonsense"),
    ],
)
def test_bad_error_fields_are_refused(table: dict, field: str) -> None:
    d = PAPER.to_dict()
    d["geometry"]["errors"] = table
    with pytest.raises(ParameterError) as info:
        Parameters.from_dict(d)
    assert info.value.field == field


def test_errors_too_large_to_assemble_are_refused() -> None:
    g = dataclasses.replace(PAPER.geometry, errors=BuildErrors(ujoint_3=(0.0, 0.0, 0.3)))
    with pytest.raises(ParameterError, match="too large for the robot to assemble") as info:
        dataclasses.replace(PAPER, geometry=g)
    assert info.value.field == "geometry.errors.ujoint_3[2]" and info.value.value == 0.3


# --- kinematics of a built set ------------------------------------------------------------------
def test_built_formulas_reduce_to_eq8_on_the_ideal_geometry() -> None:
    from pru_upr import _built

    g = PAPER.geometry
    t = _built.terms(g, *ETA.T)
    assert np.abs(np.stack(t["q"], axis=-1) - K.inverse_kinematics(g, ETA)).max() < 1e-15
    assert np.abs(np.stack(_built.tree(t, ETA[:, 1], ETA[:, 2]), axis=-1) - K.joint_positions(g, ETA)).max() < 1e-14


@pytest.mark.parametrize("seed", range(4))
def test_fk_of_ik_is_identity_on_built_sets(seed: int) -> None:
    g = built(seed).geometry
    q = K.inverse_kinematics(g, ETA)
    assert np.abs(K.forward_kinematics(g, q, tol=1e-14) - ETA).max() < 1e-12
    assert np.abs(q - K.inverse_kinematics(PAPER.geometry, ETA)).max() > 1e-5  # the errors matter


def test_jacobians_of_a_built_set_match_finite_differences() -> None:
    g = built(5).geometry
    h = 1e-6
    eye = np.eye(3)
    fd = np.stack(
        [
            (K.inverse_kinematics(g, ETA + h * eye[k]) - K.inverse_kinematics(g, ETA - h * eye[k])) / (2 * h)
            for k in range(3)
        ],
        axis=-1,
    )
    assert np.abs(K.actuator_jacobian(g, ETA) - fd).max() < 1e-7
    pos = [K.platform_pose(ETA + s * h * eye[k], g)[0] for k in range(3) for s in (1, -1)]
    fd_p = np.stack([(pos[2 * k] - pos[2 * k + 1]) / (2 * h) for k in range(3)], axis=-1)
    Je = K.twist_jacobian(ETA, g)
    assert np.abs(Je[:, 3:] - fd_p).max() < 1e-8
    assert np.abs(Je[:, 3, :]).max() > 1e-5  # the parasitic x moves
    ed = RNG.normal(size=ETA.shape)
    fd_dot = (K.twist_jacobian(ETA + h * ed, g) - K.twist_jacobian(ETA - h * ed, g)) / (2 * h)
    assert np.abs(K.twist_jacobian_dot(ETA, ed, g) - fd_dot).max() < 1e-7
    G = K.tree_jacobian(g, ETA)
    fd_tree = np.stack(
        [(K.joint_positions(g, ETA + h * eye[k]) - K.joint_positions(g, ETA - h * eye[k])) / (2 * h) for k in range(3)],
        axis=-1,
    )
    assert np.abs(G - fd_tree).max() < 1e-7


def test_tool_point_round_trip_on_a_built_set() -> None:
    g = built(6).geometry
    tool = K.tool_point(g, ETA)
    assert np.abs(K.tool_to_eta(g, tool) - ETA).max() < 1e-12
    assert np.abs(tool - K.tool_point(PAPER.geometry, ETA)).max() > 1e-5
