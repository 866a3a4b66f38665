import dataclasses

import pytest

import pru_upr
from pru_upr.parameters import BODY_NAMES, BodyInertia, Geometry, Limits, Parameters, dumps


def test_paper_set_matches_table_1(params):
    g = params.geometry
    assert (g.l1, g.l2, g.a1, g.a2, g.a3, g.b3, g.H) == (0.259, 0.259, 0.074, 0.074, 0.074, 0.148, 0.049)
    assert params.bodies.platform.mass == 20.0
    assert params.bodies.platform.com == pytest.approx((2.166e-3, 0.0, 2.615e-3))
    assert params.bodies.link_1.moments == pytest.approx((2475.147e-6, 2472.760e-6, 101.114e-6))
    assert params.bodies.piston_3.is_massless
    assert params.bodies.total_mass == pytest.approx(1 + 5 + 1 + 5 + 10 + 20)
    assert params.gravity == (0.0, 0.0, -9.81)


def test_toml_round_trip(params, tmp_path):
    path = tmp_path / "p.toml"
    params.to_toml(path)
    again = Parameters.from_toml(path)
    assert again == params
    assert dumps(again) == dumps(params)


def test_replace_revalidates(params):
    longer = dataclasses.replace(params, geometry=dataclasses.replace(params.geometry, l1=0.3, l2=0.3))
    assert longer.geometry.l1 == 0.3
    with pytest.raises(pru_upr.ParameterError) as e:
        dataclasses.replace(params.geometry, b3=-0.1)
    assert e.value.field == "geometry.b3"


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass": -1.0}, "b.mass"),
        ({"mass": 1.0, "moments": (1.0, -1.0, 1.0)}, "b.moments"),
        ({"mass": 1.0, "moments": (1.0, 1.0, 3.0)}, "b.moments"),  # triangle inequality
        ({"mass": 0.0, "moments": (1.0, 1.0, 1.0)}, "b.mass"),
        ({"mass": float("nan")}, "b.mass"),
        ({"mass": 1.0, "com": (0.0, 1.0)}, "b.com"),
    ],
)
def test_bad_inertia_names_the_field(kwargs, field):
    with pytest.raises(pru_upr.ParameterError) as e:
        BodyInertia(name="b", **kwargs)
    assert e.value.field == field
    assert field in str(e.value)


def test_geometry_that_cannot_assemble(params):
    # b3 far away: limb 3 would need q3 > its upper limit at every height
    with pytest.raises(pru_upr.ParameterError, match="cannot assemble"):
        dataclasses.replace(params, geometry=dataclasses.replace(params.geometry, b3=2.0))


def test_bad_limits():
    with pytest.raises(pru_upr.ParameterError, match="actuator_lower"):
        Limits(actuator_lower=(0.5, 0.0, 0.0), actuator_upper=(0.4, 1.0, 1.0))
    with pytest.raises(pru_upr.ParameterError, match="unknown joint"):
        Limits(passive={"nope": (0.0, 1.0)})


def test_malformed_files(tmp_path, params):
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry\nl1 = 1")
    with pytest.raises(pru_upr.ParameterError, match="not valid TOML"):
        Parameters.from_toml(bad)
    with pytest.raises(pru_upr.ParameterError, match="does not exist"):
        Parameters.from_toml(tmp_path / "missing.toml")
    text = dumps(params)
    (tmp_path / "nol1.toml").write_text(text.replace("l1 = 0.259\n", ""))
    with pytest.raises(pru_upr.ParameterError, match=r"missing \['l1'\]"):
        Parameters.from_toml(tmp_path / "nol1.toml")
    (tmp_path / "neg.toml").write_text(text.replace("l1 = 0.259", "l1 = -0.259"))
    with pytest.raises(pru_upr.ParameterError) as e:
        Parameters.from_toml(tmp_path / "neg.toml")
    assert e.value.field == "geometry.l1"
    (tmp_path / "extra.toml").write_text(text.replace("[geometry]", "[geometry]\nl9 = 1.0"))
    with pytest.raises(pru_upr.ParameterError, match="unknown keys"):
        Parameters.from_toml(tmp_path / "extra.toml")
    (tmp_path / "nobody.toml").write_text(text.replace("[bodies.platform]", "[bodies.platfrom]"))
    with pytest.raises(pru_upr.ParameterError, match="platform"):
        Parameters.from_toml(tmp_path / "nobody.toml")


def test_every_body_named():
    assert set(BODY_NAMES) == {f.name for f in dataclasses.fields(pru_upr.Bodies)}
    # H = 0 puts the tool point at o: the tool-point formulas divide by H
    with pytest.raises(pru_upr.ParameterError, match=r"geometry\.H"):
        Geometry(1, 1, 1, 1, 1, 1, 0)


def test_bad_containers_are_parameter_errors():
    with pytest.raises(pru_upr.ParameterError, match=r"limits\.passive"):
        Limits(passive=[1, 2])


def test_non_utf8_file(tmp_path):
    path = tmp_path / "p.toml"
    path.write_bytes(b"name = \"\xff\xfe\"\n")
    with pytest.raises(pru_upr.ParameterError, match="UTF-8"):
        Parameters.from_toml(path)
