"""A robot's own parameters for any kind (issue 27): an omni robot's ``params`` are its kind's
(:class:`robot.kinds.omni.model.OmniParams`), validated as the WMM's are (an unknown key or a
bad value is an error of the file naming the key and the known keys, before any process
starts), documented by ``fleet schema``, and carried to its plant and controller, in process
and in the controller processes of lockstep. The physics checks compare the plant's kinetic
energy and reach against what the parameters say, written out by hand."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from fleet.recording import differences
from fleet.recording import load as load_recording
from fleet.scenario import ScenarioError, from_dict, json_schema, load, loads
from fleet.sim.runner import run
from fleet.sim.scene_setup import scene_setup
from robot.body import BodyParams, poses
from robot.kind import KINDS
from robot.kinds.omni.model import OmniParams
from tests.test_mixed_fleet import lockstep_equals_in_process, refused_before_any_process

ROOT = Path(__file__).resolve().parents[1]
MIXED = str(ROOT / "scenarios" / "transport" / "mixed_team.yaml")
SHORT = ["duration=1.0", "metrics.settle_time=0.5", "time.deadline=30"]
# a heavier base and a longer arm (its mount further ahead) on the omni robot of the team
HEAVY = "robots.omni.params={m_c: 35.0, I_c: 1.3, L1: 0.6, L_a: 0.15}"
CHANGED = {"m_c": 35.0, "I_c": 1.3, "L1": 0.6, "L_a": 0.15}


def test_an_omni_robot_s_params_are_its_kind_s_and_survive_the_resolved_scenario():
    sc = load(MIXED, [HEAVY])
    want = dataclasses.replace(OmniParams(), **CHANGED)
    r = sc.robot("omni")
    assert r.kind_params() == want
    setup = sc.setup.robots[2]
    assert setup.params == want and setup.model == want  # its controller believes its plant
    # the resolved scenario writes every OmniParams field and reloads to the same robot
    data = sc.to_dict()
    assert data["robots"][2]["params"] == dataclasses.asdict(want)
    again = from_dict(data)
    assert again.robot("omni").kind_params() == want
    assert again.setup.robots[2].q0 == setup.q0
    # the WMMs keep theirs: every WMMParams field, the defaults
    assert "d" in data["robots"][0]["params"] and "a" not in data["robots"][0]["params"]
    with pytest.raises(TypeError, match="kind_params"):
        r.plant_params()


def test_the_plant_s_inertia_and_reach_are_what_the_params_say():
    sc = load(MIXED, [HEAVY])
    setup = sc.setup.robots[2]
    p = setup.params
    plant, ctrl = setup.plant(()), setup.controller()
    q0 = list(setup.q0)
    # kinetic energy of pure motions, written out from the parameters
    v = 0.7
    moves = {  # zd -> 1/2 m_eff v^2
        (v, 0, 0, 0, 0): p.m_c + p.m1 + p.m2 + 4 * p.I_w / p.r**2,  # four wheels spin v / r
        (0, 0, 0, 0, v): p.I2 + p.m2 * p.Lcm2**2,  # link 2 alone (absolute angles)
        (0, 0, 0, v, 0): p.I1 + p.m1 * p.Lcm1**2 + p.m2 * p.L1**2,  # link 1 carries link 2's mass
    }
    for zd, m_eff in moves.items():
        assert plant.kinetic_energy(q0, list(zd)) == pytest.approx(0.5 * m_eff * v**2,
                                                                   rel=1e-12), zd
    # heavier than the default base: its translation needs more effort
    default = load(MIXED).setup.robots[2].plant(())
    assert plant.kinetic_energy(q0, [v, 0, 0, 0, 0]) > \
        default.kinetic_energy(q0, [v, 0, 0, 0, 0]) + 0.5 * 14.0 * v**2
    # the arm stretched out along the heading reaches L_a + L1 + L2 ahead of C
    phi = q0[2]
    straight = [q0[0], q0[1], phi, phi, phi]
    for model in (plant, ctrl):
        (ex, ey), _ = model.ee_state(straight, [0.0] * 5)
        assert math.hypot(ex - q0[0], ey - q0[1]) == pytest.approx(p.L_a + p.L1 + p.L2,
                                                                   abs=1e-12)
    # at rest the end-effector is on its anchor, with the longer arm's angles
    pose = sc.setup.pose0
    anchor = np.array(pose[:2]) + np.array([[math.cos(pose[2]), -math.sin(pose[2])],
                                            [math.sin(pose[2]), math.cos(pose[2])]]) @ \
        np.array(sc.robot("omni").anchor)
    assert np.allclose(plant.ee_state(q0, [0.0] * 5)[0], anchor, atol=1e-9)
    assert q0 != list(load(MIXED).setup.robots[2].q0)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The team in process (1.5 s) with the heavier, longer-armed omni robot (``heavy``), with
    only its base 15 kg heavier (``base``) and with the default one."""
    out = {}
    for name, more in (("heavy", [HEAVY]), ("base", ["robots.omni.params={m_c: 35.0}"]),
                       ("default", [])):
        d = tmp_path_factory.mktemp(name)
        res = run(load(MIXED, ["duration=1.5", "metrics.settle_time=0.5", *more]), d,
                  progress=False)
        assert res.outcome == "finished" and res.summary["faults"] == []
        out[name] = load_recording(d)
    return out


def test_the_team_with_a_heavier_longer_armed_omni_carries_the_box(runs):
    rec = runs["heavy"]
    pay = rec.tracks["payload"]
    assert np.hypot(*(pay.pose[:, :2] - pay.pose_des[:, :2]).T).max() < 1e-3
    assert pay.pose[-1, 0] > 0.15
    anchors = pay.anchors.reshape(len(pay), -1, 2)
    i = rec.robot_names.index("omni")
    assert np.hypot(*(rec.robots["omni"].ee - anchors[:, i]).T).max() < 5e-3
    # the resolved scenario of the recording holds the omni's own params
    assert rec.scenario["robots"][i]["params"]["m_c"] == 35.0
    assert rec.scenario["robots"][i]["params"]["L1"] == 0.6


def test_a_heavier_omni_base_needs_its_extra_mass_times_its_acceleration(runs):
    """Newton on the base: on the same plan the 15 kg heavier base's wheels push the extra
    ``15 kg * a`` along x (the wrench of the four wheel torques ``sum tau / r``, X layout),
    through the ramp of the plan."""
    heavy, plain = runs["base"].robots["omni"], runs["default"].robots["omni"]
    r = OmniParams().r
    dF = (heavy.tau[:, :4].sum(axis=1) - plain.tau[:, :4].sum(axis=1)) / r
    a = np.gradient(heavy.zd[:, 0], heavy.t)  # heading 0: the base frame's x is the world's
    assert np.abs(heavy.q[:, 2]).max() < 1e-3
    want = 15.0 * a
    assert want.max() > 5.0  # it does accelerate (about 0.43 m/s^2 at most)
    assert np.abs(dF - want).max() < 0.02 * want.max(), np.abs(dF - want).max()


def test_lockstep_with_the_omni_s_params_equals_in_process_bit_for_bit(tmp_path):
    a = lockstep_equals_in_process(load(MIXED, [*SHORT, HEAVY]), tmp_path)
    # and it is not the default robot's run
    plain = run(load(MIXED, SHORT), tmp_path / "plain", progress=False)
    assert plain.summary["faults"] == []
    assert differences(a, load_recording(tmp_path / "plain"))


def test_a_bad_omni_param_is_an_error_of_the_file_naming_the_key_and_the_known_keys(tmp_path):
    text = Path(MIXED).read_text().replace(
        "    kind: omni\n", "    kind: omni\n    params: {m_c: 30.0, mass: 30.0}\n")
    with pytest.raises(ScenarioError) as e:
        loads(text, source="team.yaml")
    msg = str(e.value)
    assert "team.yaml:" in msg and "robots[2].params.mass: unknown key" in msg
    assert "allowed keys: " + ", ".join(f.name for f in dataclasses.fields(OmniParams)) in msg
    # a WMM's key on an omni robot, and an omni's on a WMM
    with pytest.raises(ScenarioError, match=r"robots\[2\]\.params\.d: unknown key"):
        load(MIXED, ["robots.omni.params={d: 0.1}"])
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.params\.length: unknown key"):
        load(MIXED, ["robots.rear.params={length: 0.6}"])
    # its kind's own checks, naming the key
    with pytest.raises(ScenarioError, match=r"robots\[2\]\.params\.width: must hold the wheels"):
        load(MIXED, ["robots.omni.params={b: 0.3}"])
    with pytest.raises(ScenarioError, match=r"robots\[2\]\.params\.m_c: must be > 0"):
        load(MIXED, ["robots.omni.params.m_c=-1.0"])
    # before any process starts: fleet run refuses the file in lockstep
    refused_before_any_process(tmp_path, text, "robots[2].params.mass: unknown key")


def test_fleet_schema_documents_each_kind_s_params():
    schema = json_schema()
    defs = schema["$defs"]
    refs = [s["$ref"] for s in defs["RobotSpec"]["properties"]["params"]["anyOf"]]
    assert refs == ["#/$defs/PlantParams", "#/$defs/OmniParams"]
    props = defs["OmniParams"]["properties"]
    assert list(props) == [f.name for f in dataclasses.fields(OmniParams)]
    for f in dataclasses.fields(OmniParams):
        assert re.search(r"\(.+\)\.$", props[f.name]["description"]), f.name
        assert props[f.name]["default"] == getattr(OmniParams(), f.name)
    assert defs["OmniParams"]["additionalProperties"] is False


def test_a_recording_resolved_before_an_omni_had_its_own_params_still_loads():
    """Its omni robot's params were written as the WMM's defaults: they load as the kind's
    defaults (any other WMM key on an omni robot stays an error)."""
    data = load(MIXED).to_dict()
    wmm_defaults = data["robots"][0]["params"]
    data["robots"][2]["params"] = dict(wmm_defaults)
    sc = from_dict(data)
    assert sc.robot("omni").kind_params() == OmniParams()
    data["robots"][2]["params"] = {**wmm_defaults, "m_c": 30.0}
    with pytest.raises(ScenarioError, match=r"robots\[2\]\.params\.d: unknown key"):
        from_dict(data)


def test_the_views_draw_the_omni_with_its_own_params(runs):
    """The drawing's end-effector is the plant's with the longer arm, from the setup and from
    the recording's resolved scenario; the mapping an old recording wrote (the WMM's defaults)
    is drawn with the kind's defaults."""
    rec = runs["heavy"]
    k = len(rec.robots["omni"]) // 2
    rows = [rec.robots[n].q[k] for n in rec.robot_names]
    sc = load(MIXED, [HEAVY])
    i = rec.robot_names.index("omni")
    for body in (scene_setup(sc).body, BodyParams.from_params(
            [dict(r["params"], **({"kind": r["kind"]} if "kind" in r else {}))
             for r in rec.scenario["robots"]])):
        assert body.drawings[i].L1 == 0.6 and body.drawings[i].L_a == 0.15
        np.testing.assert_allclose(poses(rows, body).ee[i], rec.robots["omni"].ee[k],
                                   atol=1e-12)
    old = BodyParams.from_params([dict(rec.scenario["robots"][0]["params"], kind="omni")])
    assert old.drawings[0] == KINDS["omni"].drawing()
