"""Robots from URDF: loading, every refusal (field path, exit 2, no traceback), and the bundled
planar3 URDF against the planar chain of the same links."""

from __future__ import annotations

import copy
import dataclasses
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from seadesign.cli.main import app
from seadesign.errors import EXIT_BAD_INPUT, SpecError
from seadesign.plants import Link, PayloadSlot
from seadesign.plants.nominal import nominal_arm
from seadesign.plants.symbolic import build_arm, inverse_dynamics_jets
from seadesign.spec.spec import load_spec, validate_spec

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "planar3.yaml"
URDF = (ROOT / "specs" / "robots" / "planar3.urdf").read_text()

#: Today's planar3 chain (the links planar3.yaml listed before it named the URDF).
PLANAR3_LINKS = (
    Link(0.40, 2.0, 0.200, 0.026667),
    Link(0.35, 1.5, 0.175, 0.015313),
    Link(0.30, 1.0, 0.150, 0.007500),
)


def planar_twin(arm: Any) -> Any:
    return dataclasses.replace(arm, urdf=None, links=PLANAR3_LINKS)


def test_planar3_loads_its_urdf() -> None:
    spec = load_spec(SPEC)
    assert spec.urdf is not None
    assert spec.urdf.joints == ("shoulder", "elbow", "wrist")
    assert spec.urdf.lengths == pytest.approx((0.40, 0.35, 0.30), abs=1e-15)
    assert [b.mass for b in spec.urdf.bodies] == [2.0, 1.5, 1.0]
    assert [b.com[0] for b in spec.urdf.bodies] == [0.2, 0.175, 0.15]


@pytest.mark.parametrize("slots", [(), ((1, 0.175), (2, 0.30))])
def test_urdf_arm_equals_the_planar_chain(slots: tuple[tuple[int, float], ...]) -> None:
    """M, C(q, qd) qd, g (and what is built from them) of the URDF arm from adam agree with the
    planar chain's recursions to 1e-12 over random states, payloads included."""
    arm = dataclasses.replace(
        nominal_arm(load_spec(SPEC)), payload_slots=tuple(PayloadSlot(*s) for s in slots)
    )
    a, b = build_arm(arm), build_arm(planar_twin(arm))
    rng = np.random.default_rng(11)
    P = len(slots)
    for _ in range(50):
        q, v = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-5.0, 5.0, 3)
        w = rng.uniform(0.0, 3.0, P)
        for f, args in (
            (lambda s: s.mass_matrix, (q, w)),
            (lambda s: s.coriolis, (q, v, w)),
            (lambda s: s.gravity, (q, w)),
            (lambda s: s.gravity_stiffness, (q, w)),
            (lambda s: s.static_load, (q, w)),
        ):
            np.testing.assert_allclose(
                np.array(f(a)(*args)), np.array(f(b)(*args)), rtol=0, atol=1e-12
            )
        points_a, J_a = a.kinematics(q)
        points_b, J_b = b.kinematics(q)
        np.testing.assert_allclose(np.array(points_a), np.array(points_b), atol=1e-14)
        np.testing.assert_allclose(np.array(J_a), np.array(J_b), atol=1e-14)
        x, u = rng.uniform(-1.0, 1.0, 15), rng.uniform(-5.0, 5.0, 3)
        for out_a, out_b in zip(a.outputs(x, u, w), b.outputs(x, u, w), strict=True):
            np.testing.assert_allclose(np.array(out_a), np.array(out_b), rtol=1e-12, atol=1e-10)
    jets_a, jets_b = inverse_dynamics_jets(arm), inverse_dynamics_jets(planar_twin(arm))
    r, w = rng.uniform(-1.0, 1.0, 15), rng.uniform(0.0, 2.0, P)
    for out_a, out_b in zip(jets_a(r, w), jets_b(r, w), strict=True):
        np.testing.assert_allclose(np.array(out_a), np.array(out_b), rtol=0, atol=1e-11)


def test_urdf_scaling_matches_planar_scaling() -> None:
    """The actual plant's link mass/inertia uncertainty scales the URDF's bodies as it scales
    planar links."""
    from seadesign.plants.nominal import robot_links

    spec = load_spec(SPEC)
    ms, js = np.array([1.1, 0.9, 1.05]), np.array([0.8, 1.2, 1.0])
    body = robot_links(spec, ms, js)
    arm = dataclasses.replace(nominal_arm(spec), **body)
    links = tuple(
        Link(lk.length, lk.mass * m, lk.com, lk.inertia * j)
        for lk, m, j in zip(PLANAR3_LINKS, ms, js, strict=True)
    )
    twin = dataclasses.replace(arm, urdf=None, links=links)
    q = np.array([0.3, -0.5, 0.8])
    np.testing.assert_allclose(
        np.array(build_arm(arm).mass_matrix(q, [0.0])),
        np.array(build_arm(twin).mass_matrix(q, [0.0])),
        atol=1e-12,
    )


# --------------------------------------------------------------------------------------------
# Refusals
# --------------------------------------------------------------------------------------------


def spec_dict() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load(SPEC.read_text())
    return data


def refused(tmp_path: Path, data: dict[str, Any], urdf: str | None = URDF) -> list[str]:
    if urdf is not None:
        (tmp_path / "robots").mkdir(exist_ok=True)
        (tmp_path / "robots" / "planar3.urdf").write_text(urdf)
    with pytest.raises(SpecError) as err:
        validate_spec(data, str(tmp_path / "spec.yaml"))
    return [str(p) for p in err.value.problems]


def test_missing_file(tmp_path: Path) -> None:
    data = spec_dict()
    data["robot"]["urdf"] = "robots/absent.urdf"
    (problem,) = refused(tmp_path, data, None)
    assert problem.startswith("robot.urdf: robots/absent.urdf") and "file not found" in problem


def test_malformed_xml(tmp_path: Path) -> None:
    (problem,) = refused(tmp_path, spec_dict(), URDF.replace("</robot>", ""))
    assert problem.startswith("robot.urdf:") and "not valid XML at line" in problem


@pytest.mark.parametrize("key", ["base_link", "tip_link"])
def test_unknown_link(tmp_path: Path, key: str) -> None:
    data = spec_dict()
    data["robot"][key] = "nowhere"
    (problem,) = refused(tmp_path, data)
    assert problem.startswith(f"robot.{key}: no link 'nowhere'")


def test_tip_not_below_base(tmp_path: Path) -> None:
    data = spec_dict()
    data["robot"]["base_link"], data["robot"]["tip_link"] = "tool", "base"
    (problem,) = refused(tmp_path, data)
    assert problem.startswith("robot.tip_link:") and "does not hang below" in problem


def test_a_loop_of_links_is_refused(tmp_path: Path) -> None:
    """Two links that are each other's parents, not attached to the robot: a problem of the
    file, not a crash while walking up the tree."""
    loop = """
  <link name="ring_a"/><link name="ring_b"/>
  <joint name="ab" type="fixed"><parent link="ring_a"/><child link="ring_b"/></joint>
  <joint name="ba" type="fixed"><parent link="ring_b"/><child link="ring_a"/></joint>
</robot>"""
    problems = refused(tmp_path, spec_dict(), URDF.replace("</robot>", loop))
    assert any("closes a loop of links" in p and "must form a tree" in p for p in problems)
    assert all(p.startswith("robot.urdf:") for p in problems if "loop" in p)


def test_joint_not_in_chain(tmp_path: Path) -> None:
    data = spec_dict()
    data["joints"][1]["name"] = "knee"
    problems = refused(tmp_path, data)  # (and the requirements naming elbow)
    assert any(p.startswith("joints[1].name: no revolute joint 'knee'") for p in problems)


def test_joints_out_of_order(tmp_path: Path) -> None:
    data = spec_dict()
    data["joints"][0]["name"], data["joints"][1]["name"] = "elbow", "shoulder"
    problems = refused(tmp_path, data)
    assert problems[0].startswith("joints[0].name: joint 'elbow' is revolute joint 1")
    assert problems[1].startswith("joints[1].name: joint 'shoulder' is revolute joint 0")


def test_non_revolute_joint_with_an_sea(tmp_path: Path) -> None:
    urdf = URDF.replace('name="elbow" type="revolute"', 'name="elbow" type="prismatic"')
    (problem,) = refused(tmp_path, spec_dict(), urdf)
    assert problem.startswith("joints[1].name: joint 'elbow'")
    assert "is prismatic: an SEA drives a revolute joint" in problem


@pytest.mark.parametrize("mass", ["-1.5", "nan", "inf"])
def test_negative_or_non_finite_mass(tmp_path: Path, mass: str) -> None:
    (problem,) = refused(tmp_path, spec_dict(), URDF.replace('value="1.5"', f'value="{mass}"'))
    assert problem.startswith("robot.urdf:") and "link 'forearm'" in problem
    assert "mass must be finite and >= 0" in problem


def test_a_massless_link_is_fine_with_mass_beyond_it(tmp_path: Path) -> None:
    """A massless link (a frame link) moved by a joint that also moves mass beyond it."""
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "planar3.urdf").write_text(URDF.replace('value="1.5"', 'value="0"'))
    spec = validate_spec(spec_dict(), str(tmp_path / "spec.yaml"))
    assert spec.urdf is not None
    assert [b.mass for b in spec.urdf.bodies] == [2.0, 0.0, 1.0]


def test_a_joint_that_moves_no_mass_is_refused(tmp_path: Path) -> None:
    (problem,) = refused(tmp_path, spec_dict(), URDF.replace('value="1.0"', 'value="0"'))
    assert problem.startswith("robot.urdf:")
    assert "nothing moved by joint 'wrist' has mass" in problem


def test_link_count_mismatch(tmp_path: Path) -> None:
    data = spec_dict()
    data["robot"]["tip_link"] = "forearm"  # two revolute joints, three spec joints
    problems = refused(tmp_path, data)
    assert problems == [
        "joints[2].name: no revolute joint 'wrist' on the chain from 'base' to 'forearm' of "
        "robots/planar3.urdf (its revolute joints, base to tip: shoulder, elbow)"
    ]
    data = spec_dict()
    data["joints"] = data["joints"][:2]
    for sc in data["scenarios"]:
        sc["references"] = sc["references"][:2]
        sc.pop("initial", None)
        sc["payloads"] = [p for p in sc.get("payloads", []) if p["link"] < 2]
        sc["requirements"] = [r for r in sc.get("requirements", []) if r["joint"] != "wrist"]
    data["actual"]["joints"] = data["actual"]["joints"][:2]
    problems = refused(tmp_path, data)
    assert any(p.startswith("joints: the chain from 'base' to 'tool'") for p in problems)
    assert any("has 3 revolute joint(s)" in p and "declares 2" in p for p in problems)


def test_links_and_urdf_exclusive(tmp_path: Path) -> None:
    data = spec_dict()
    data["robot"]["links"] = [{"length": 0.4, "mass": 2.0, "com": 0.2, "inertia": 0.03}] * 3
    problems = refused(tmp_path, data)
    assert problems[0].startswith("robot: give exactly one of links | urdf")
    data = spec_dict()
    del data["robot"]["base_link"]
    assert refused(tmp_path, data) == ["robot.base_link: required with urdf"]


def test_planar_links_still_work() -> None:
    data = spec_dict()
    robot = data["robot"]
    for key in ("urdf", "base_link", "tip_link"):
        del robot[key]
    robot["links"] = [dataclasses.asdict(lk) for lk in PLANAR3_LINKS]
    spec = validate_spec(copy.deepcopy(data), "")
    assert spec.urdf is None
    assert nominal_arm(spec).links == PLANAR3_LINKS


@pytest.mark.parametrize(
    ("edit", "path"),
    [
        (lambda d, u: (d["robot"].__setitem__("urdf", "robots/absent.urdf"), u)[1], "robot.urdf"),
        (lambda d, u: u.replace("<robot", "<robot <"), "robot.urdf"),
        (lambda d, u: (d["robot"].__setitem__("tip_link", "claw"), u)[1], "robot.tip_link"),
        (lambda d, u: u.replace('value="2.0"', 'value="-2"'), "robot.urdf"),
        (lambda d, u: u.replace('value="1.0"', 'value="0"'), "robot.urdf"),
        (lambda d, u: (d["joints"][2].__setitem__("name", "thumb"), u)[1], "joints[2].name"),
    ],
)
def test_cli_refuses_with_exit_2(tmp_path: Path, edit: Any, path: str) -> None:
    data = spec_dict()
    urdf = edit(data, URDF)
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "planar3.urdf").write_text(urdf)
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(data))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = CliRunner().invoke(app, ["check", str(spec)])
    assert result.exit_code == EXIT_BAD_INPUT
    assert f"{path}: " in result.output
    assert "Traceback" not in result.output


def test_unknown_tags_and_attributes_are_ignored_quietly(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """``<transmission>``, ``<gazebo>``, custom ``<dynamics>`` attributes and a ``<limit>``
    without effort: the spec loads, adam builds the same mass matrix and prints nothing."""
    import casadi as ca

    from seadesign.plants.urdf_dynamics import kindyn

    extra = URDF.replace(
        '<limit lower="-3.14159265" upper="3.14159265" effort="80" velocity="10"/>',
        '<limit lower="-3.14159265" upper="3.14159265"/><dynamics damping="0.1" K="3"/>',
    ).replace(
        "</robot>",
        '<transmission name="t"><type>x</type><joint name="elbow"><hardwareInterface>E'
        '</hardwareInterface></joint></transmission><gazebo reference="hand"><mu1>1</mu1>'
        "</gazebo></robot>",
    )
    ms = []
    for text in (URDF, extra):
        (tmp_path / "robots").mkdir(exist_ok=True)
        (tmp_path / "robots" / "planar3.urdf").write_text(text)
        urdf = validate_spec(spec_dict(), str(tmp_path / "spec.yaml")).urdf
        assert urdf is not None
        kd = kindyn(urdf, 9.81)
        ms.append(np.array(kd.mass_matrix_fun()(ca.DM.eye(4), [0.3, -0.2, 0.5])))
    np.testing.assert_array_equal(ms[0], ms[1])
    out = capfd.readouterr()
    assert "Unknown" not in out.out + out.err
