"""Serial robots through the screw package alone, checked against Pinocchio (here only).

The UR5 of example-robot-data is read by :mod:`pru_upr.screw.urdf_adapter` (yourdfpy, no
Pinocchio); its space Jacobian and inverse dynamics come from :mod:`pru_upr.screw`. Pinocchio's
``computeJointJacobians`` (WORLD frame, (linear; angular) rows) and ``rnea`` are the reference.
"""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

import numpy as np
import pytest

from pru_upr.errors import DescriptionError
from pru_upr.screw import algebra as A
from pru_upr.screw import chain as C
from pru_upr.screw import dynamics as D
from pru_upr.screw.urdf_adapter import serial_chain_from_urdf
from tolerances import SERIAL_FD, SERIAL_INERTIA_READ, SERIAL_MERGED_MASS, SERIAL_PINOCCHIO, SERIAL_VIRTUAL_WORK

pin = pytest.importorskip("pinocchio")

SAMPLES = 25


def _ur5_path() -> Path:
    share = Path(str(importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")))
    path = share / "example-robot-data" / "robots" / "ur_description" / "urdf" / "ur5_robot.urdf"
    assert path.is_file(), f"example-robot-data (a test dependency) has no UR5 at {path}"
    return path


@pytest.fixture(scope="module")
def ur5_path() -> Path:
    return _ur5_path()


@pytest.fixture(scope="module")
def ur5(ur5_path):
    return serial_chain_from_urdf(ur5_path)


@pytest.fixture(scope="module")
def ur5_pin(ur5_path):
    model = pin.buildModelFromUrdf(str(ur5_path))
    return model, model.createData()


def _states(rng: np.random.Generator, n: int, dof: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return rng.uniform(-np.pi, np.pi, (n, dof)), rng.normal(0, 1.5, (n, dof)), rng.normal(0, 3.0, (n, dof))


def _pin_jacobian(model, data, q: np.ndarray) -> np.ndarray:
    """Space Jacobian of the last joint in (angular; linear) rows, from Pinocchio's WORLD Jacobian."""
    pin.computeJointJacobians(model, data, q)
    J = pin.getJointJacobian(model, data, model.njoints - 1, pin.ReferenceFrame.WORLD)
    return np.vstack([J[3:], J[:3]])


def _compare_with_pinocchio(chain: C.SerialChain, model, data, rng, gravity=(0.0, 0.0, -9.81)) -> None:
    assert tuple(model.names)[1:] == chain.joint_names
    q, v, a = _states(rng, SAMPLES, chain.dof)
    J = chain.space_jacobian(q)
    tau = D.serial_inverse_dynamics(chain, q, v, a, gravity)
    _, poses = chain.forward(q)
    model.gravity.linear = np.asarray(gravity)
    for k in range(SAMPLES):
        msg = f"q = {q[k]!r}"
        np.testing.assert_allclose(J[k], _pin_jacobian(model, data, q[k]), atol=SERIAL_PINOCCHIO, err_msg=msg)
        np.testing.assert_allclose(tau[k], pin.rnea(model, data, q[k], v[k], a[k]), atol=SERIAL_PINOCCHIO, err_msg=msg)
        pin.forwardKinematics(model, data, q[k])
        for i in range(chain.dof):
            np.testing.assert_allclose(poses[k, i], data.oMi[i + 1].homogeneous, atol=SERIAL_PINOCCHIO, err_msg=msg)


def test_ur5_adapter_reads_the_inertias(ur5, ur5_pin):
    model, _ = ur5_pin
    assert ur5.joint_names == tuple(model.names)[1:]
    for i in range(ur5.dof):
        inertia = model.inertias[i + 1]
        np.testing.assert_allclose(ur5.masses[i], inertia.mass, atol=SERIAL_INERTIA_READ)
        np.testing.assert_allclose(ur5.coms[i], inertia.lever, atol=SERIAL_INERTIA_READ)
        np.testing.assert_allclose(ur5.inertias[i], inertia.inertia, atol=SERIAL_INERTIA_READ)


def test_ur5_jacobian_poses_and_rnea_match_pinocchio(ur5, ur5_pin, rng):
    _compare_with_pinocchio(ur5, *ur5_pin, rng)


def test_ur5_single_sample_shapes(ur5, rng):
    q, v, a = (x[0] for x in _states(rng, 1, ur5.dof))
    assert ur5.space_jacobian(q).shape == (6, 6)
    tau = D.serial_inverse_dynamics(ur5, q, v, a)
    assert tau.shape == (6,)
    np.testing.assert_allclose(tau, D.serial_inverse_dynamics(ur5, q[None], v[None], a[None])[0], atol=0)


def test_virtual_work_shortcut_equals_partial_screw_form(ur5, rng):
    """tau_j = -S_j . sum_{b >= j} F_b equals eq. (47) with the body Jacobians as partial screws."""
    q, v, a = _states(rng, 8, ur5.dof)
    S, T = ur5.forward(q)
    V = C.chain_twists(S, v)
    Acc = C.chain_accelerations(S, v, a)
    R = T[..., :3, :3]
    c = np.einsum("...ij,...j->...i", R, ur5.coms) + T[..., :3, 3]
    F = D.body_wrenches(ur5.masses, D.inertia_in_fixed_frame(R, ur5.inertias), V, Acc, c, (0, 0, -9.81))
    n = ur5.dof
    partial = np.einsum("nkj,bk->nbjk", S, np.tril(np.ones((n, n))))  # body b moves with joints k <= b
    np.testing.assert_allclose(
        D.generalized_forces(F, partial), D.serial_inverse_dynamics(ur5, q, v, a), atol=SERIAL_VIRTUAL_WORK
    )


def test_chain_rates_are_time_derivatives(ur5, rng):
    """Twists and accelerations (eqs. 15-17, 29-31) against finite differences of the PoE poses."""
    q0, v, a = (x[0] for x in _states(rng, 1, ur5.dof))
    h = 1e-5

    def at(t):
        q = q0 + v * t + 0.5 * a * t * t
        S, T = ur5.forward(q)
        return S, T, C.chain_twists(S, v + a * t)

    S, T, V = at(0.0)
    Sp, Tp, Vp = at(h)
    Sm, Tm, Vm = at(-h)
    for k in range(ur5.dof):
        dT = (Tp[k] - Tm[k]) / (2 * h)
        twist_hat = dT @ A.inverse_pose(T[k])
        np.testing.assert_allclose(twist_hat[:3, 3], V[k, 3:], atol=SERIAL_FD)
        np.testing.assert_allclose(A.skew(V[k, :3]), twist_hat[:3, :3], atol=SERIAL_FD)
    np.testing.assert_allclose((Sp - Sm) / (2 * h), C.screw_derivatives(S, v), atol=SERIAL_FD)
    np.testing.assert_allclose((Vp - Vm) / (2 * h), C.chain_accelerations(S, v, a), atol=SERIAL_FD)


# --- a harder robot: fixed children with mass, rotated inertial frames, a prismatic joint ------
_EXTRA = """
  <joint name="payload_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="payload"/>
    <origin rpy="0.3 -0.5 1.1" xyz="0.02 0.09 -0.03"/>
  </joint>
  <link name="payload">
    <inertial>
      <mass value="1.3"/>
      <origin rpy="0.7 0.2 -0.4" xyz="0.01 -0.04 0.05"/>
      <inertia ixx="0.011" ixy="0.002" ixz="-0.001" iyy="0.009" iyz="0.0015" izz="0.007"/>
    </inertial>
  </link>
  <joint name="payload_tip_joint" type="fixed">
    <parent link="payload"/>
    <child link="payload_tip"/>
    <origin rpy="0 0 0.5" xyz="0.0 0.0 0.12"/>
  </joint>
  <link name="payload_tip">
    <inertial>
      <mass value="0.4"/>
      <origin rpy="0 0 0" xyz="0.0 0.02 0.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0015"/>
    </inertial>
  </link>
"""


def _modified_ur5(ur5_path: Path) -> str:
    text = ur5_path.read_text()
    # rotate one link's inertial frame, make the elbow prismatic along an unaligned axis
    text = text.replace(
        '<origin rpy="0 0 0" xyz="0.0 0.0 0.28"/>', '<origin rpy="0.4 -0.2 0.9" xyz="0.01 -0.02 0.28"/>', 1
    )
    text = re.sub(
        r'(<joint name="elbow_joint" type=")revolute(">.*?<axis xyz=")0 1 0(")',
        r"\1prismatic\g<2>0.6 0.0 0.8\3",
        text,
        count=1,
        flags=re.S,
    )
    assert 'type="prismatic"' in text
    return text.replace("</robot>", _EXTRA + "</robot>")


def test_welded_children_rotated_inertials_and_prismatic_joint(ur5_path, rng):
    text = _modified_ur5(ur5_path)
    chain = serial_chain_from_urdf(text)
    model = pin.buildModelFromXML(text)
    # the payload and its tip are merged into wrist_3's body
    assert chain.masses[-1] == pytest.approx(0.1879 + 1.3 + 0.4, abs=SERIAL_MERGED_MASS)
    _compare_with_pinocchio(chain, model, model.createData(), rng, gravity=(0.3, -0.2, -9.7))


def test_adapter_errors(ur5_path, tmp_path):
    with pytest.raises(DescriptionError):
        serial_chain_from_urdf(tmp_path / "missing.urdf")
    with pytest.raises(DescriptionError):
        serial_chain_from_urdf("<robot name='x'><link name='a'/><joint name='j'")
    with pytest.raises(DescriptionError):
        serial_chain_from_urdf(_ur5_path(), tip="no_such_link")
    with pytest.raises(DescriptionError):  # wrist_3 would hang from the chain unmodelled
        serial_chain_from_urdf(_ur5_path(), tip="wrist_2_link")
    branched = ur5_path.read_text().replace(
        "</robot>",
        """<joint name="side_joint" type="revolute"><parent link="upper_arm_link"/><child link="side"/>
           <axis xyz="1 0 0"/><limit effort="1" lower="-1" upper="1" velocity="1"/></joint>
           <link name="side"/></robot>""",
    )
    with pytest.raises(DescriptionError):
        serial_chain_from_urdf(branched)
    floating = ur5_path.read_text().replace('name="world_joint" type="fixed"', 'name="world_joint" type="floating"')
    with pytest.raises(DescriptionError):
        serial_chain_from_urdf(floating)
    # a shorter chain is fine when nothing moves beyond its tip
    short = serial_chain_from_urdf(ur5_path, tip="wrist_3_link")
    assert short.dof == 6
