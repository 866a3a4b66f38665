"""Self-collision checks (Coal through Pinocchio's GeometryModel)."""

import numpy as np
import pinocchio as pin
import pytest

from pru_upr import description
from pru_upr import kinematics as kin
from pru_upr.errors import InputError, WorkspaceError
from pru_upr.pinocchio.collision import DESIGNED_CONTACTS, SelfCollision
from pru_upr.trajectory import paper_helix
from tolerances import COLLISION_ANALYTIC_DISTANCE, COLLISION_SAME_DISTANCE, REF_ETA

#: The packaged limb-3 tube and rod are 0.09 m long (description: stroke3 = 0.09 k).
PACKAGED_STROKE3 = 0.09
#: A length for them that the helix (q3 >= 0.112 m) cannot clear: the rod's end reaches B3.
LONG_STROKE3 = 0.1

#: Half-length of a U-joint cross pin in the packaged mesh (m), paper scale.
CROSS_PIN = 0.015


@pytest.fixture(scope="module")
def sc(cl) -> SelfCollision:
    return SelfCollision(cl)


@pytest.fixture(scope="module")
def helix():
    return paper_helix()


@pytest.fixture(scope="module")
def helix_distances(sc, helix):
    return sc.distances(helix.eta)


def limb3_of_length(cl, length):
    """Collision geometry from the packaged URDF with the limb-3 tube and rod of another length."""
    text = description.urdf_text(cl.params)
    new = text
    for mesh in ("cylinder_3", "piston_3"):
        old = f'{mesh}.stl" scale="1.0 1.0 {PACKAGED_STROKE3}"'
        assert old in text, f"the URDF no longer scales {mesh} by {PACKAGED_STROKE3}: update this test"
        new = new.replace(old, f'{mesh}.stl" scale="1.0 1.0 {length}"')
    return pin.buildGeomFromUrdfString(
        cl.model, new, pin.GeometryType.COLLISION, package_dirs=description.package_dirs()
    )


# The pair list --------------------------------------------------------------------------------
def test_pair_list(sc, cl):
    checked = {frozenset(p) for p in sc.pair_names}
    excluded = {frozenset(p[:2]): p[2] for p in sc.excluded}
    n = len(sc.names)
    assert len(checked) + len(excluded) == n * (n - 1) // 2 and not checked & set(excluded)
    assert all(reason for reason in excluded.values())
    for pair in DESIGNED_CONTACTS:
        assert excluded[pair] == DESIGNED_CONTACTS[pair]
    # parent/child bodies and bodies joined across the welds are never checked
    for a, b in [
        ("rail_1", "slider_1"),
        ("slider_1", "link_1"),
        ("link_1", "cross_1"),
        ("cross_1", "platform_a1_side"),
        ("cross_2", "platform_a2_side"),
        ("post_3", "cross_3"),
        ("cylinder_3", "piston_3"),
        ("piston_3", "platform_a1_side"),
        ("platform_a1_side", "tool"),
    ]:
        assert frozenset({a, b}) in excluded, (a, b)
    # pairs that really can meet stay checked
    for a, b in [
        ("link_1", "rail_1"),
        ("link_1", "link_2"),
        ("cylinder_3", "platform_a1_side"),
        ("cross_3", "piston_3"),
        ("post_3", "piston_3"),
        ("link_1", "platform_a2_side"),
        ("cylinder_3", "base_plate"),
        ("tool", "link_2"),
    ]:
        assert frozenset({a, b}) in checked, (a, b)
    assert len(sc.pair_names) == 81


def test_designed_contacts_touch_everywhere(sc, helix):
    """The excluded U-joint pairs are in contact at every pose: checking them would flag every pose."""
    eta = helix.eta[::60]
    for pair in DESIGNED_CONTACTS:
        a, b = sorted(pair)
        assert np.all(sc.distance_between(a, b, eta) <= 0.0), (a, b)


def test_distance_against_closed_form(sc, rng):
    """The crosses at A1 and A2 point flat pin ends at each other along v: gap a1 + a2 - 2 pin."""
    g = sc.model.geometry
    eta = np.column_stack([rng.uniform(0.11, 0.2, 10), rng.uniform(-0.5, 0.5, 10), rng.uniform(-0.5, 0.5, 10)])
    d = sc.distance_between("cross_1", "cross_2", eta)
    assert np.abs(d - (g.a1 + g.a2 - 2 * CROSS_PIN)).max() <= COLLISION_ANALYTIC_DISTANCE
    k = sc.pair_names.index(("cross_1", "cross_2"))
    assert np.abs(sc.distances(eta)[:, k] - d).max() <= COLLISION_SAME_DISTANCE


# The paper helix --------------------------------------------------------------------------------
def test_helix_collision_free(sc, helix, helix_distances):
    c = sc.min_distance(helix)
    assert c.collision_free and c.minimum > 5e-3, str(c)
    assert c.distance.shape == (601,) and c.t[c.argmin] == helix.t[c.argmin]
    assert c.minimum == pytest.approx(helix_distances.min())
    assert "mm between" in str(c)


def test_a_longer_limb3_rod_hits_the_cross_at_b3(cl, helix):
    """With a 0.1 m rod the helix's shortest q3 (0.112 m) drives the rod's end into the cross at B3."""
    sc = SelfCollision(cl, geometry_model=limb3_of_length(cl, LONG_STROKE3))
    c = sc.min_distance(helix)
    assert not c.collision_free and set(c.closest_pair) == {"cross_3", "piston_3"}, str(c)


# Poses that collide -----------------------------------------------------------------------------
def test_low_pose_collides(sc, cl):
    """Low in the workspace the limb-3 rod, longer than q3, runs back through the post at B3."""
    low = np.array([0.05, 0.0, 0.1])
    assert kin.check(cl.geometry, low, cl.params.limits).reachable
    assert sc.in_collision(low)
    hits = sc.colliding_pairs(low)
    assert ("post_3", "piston_3") in [h[:2] for h in hits]
    assert hits[0][2] == min(h[2] for h in hits) < 0.0


def test_link_moved_into_the_base(sc, cl):
    """A tree configuration with link 1 swung below the rail (not closed) must collide with the base."""
    q = np.array(cl.tree_configuration(REF_ETA))
    k = sc.pair_names.index(("rail_1", "link_1"))
    assert sc.tree_distances(q)[k] > 0.02
    j = cl.idx_q[kin.TREE_JOINT_NAMES.index("link_1_joint")]
    hits = []
    for theta in (2.2, -2.2):  # beyond horizontal, one way or the other
        q[j] = theta
        d = sc.tree_distances(q)
        hits.append(min(d[sc.pair_names.index(("base_plate", "link_1"))], d[k]))
    assert min(hits) < 0.0


def test_in_collision_batch(sc, helix, helix_distances):
    eta = np.vstack([helix.eta[100:400:50], [0.05, 0.0, 0.1]])
    flags = sc.in_collision(eta)
    assert flags.dtype == bool and flags.shape == (7,)
    assert flags.tolist() == [False] * 6 + [True]
    assert np.array_equal(sc.in_collision(helix.eta[:40]), helix_distances[:40].min(axis=1) <= 0.0)
    assert sc.in_collision(helix.eta[300], margin=0.05)  # the links pass within 5 cm of the rails
    assert sc.in_collision(helix.eta[300]).shape == ()


def test_bad_input(sc):
    with pytest.raises(InputError):
        sc.in_collision(np.zeros((2, 2)))
    with pytest.raises(InputError):
        sc.distance_between("link_1", "no_such_part", REF_ETA)
    with pytest.raises(InputError):
        sc.colliding_pairs(np.tile(REF_ETA, (2, 1)))
    with pytest.raises(WorkspaceError):
        sc.in_collision([0.3, 0.0, 0.0])
