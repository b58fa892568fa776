"""Scenario files: strict validation, helpful errors, overrides, schema and round trips."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle
import re
from typing import Any

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet import scenario as sc
from fleet.scenario import ScenarioError
from robot.model import WMMParams
from robot.plant import ConstantForce, PositionSineForce, TimeSineForce
from robot.trajectory import Circle, Hold, Line, Sine

FULL = """\
name: paper-test1
description: "sine end-effector path, straight base"
duration: 5.0
seed: 3
time: {physics_dt: 0.001, control_period: 0.002, mode: lockstep}
metrics: {settle_time: 1.0}
robots:
  - name: r1
    params: {m_c: 18.0}
    controller:
      kind: redundancy_resolution
      gains: {kv: 12, kp: 36}
      model: {m_c: 17.25, I1: 0.15}
      torque_limits: [20, 20, 30, 15]
    task:
      ee: {kind: sine, start: [0.7, 0.2], speed: 0.1, amplitude: 0.05, wavenumber: 2.0}
      base: {kind: line, start: [0, 0], velocity: [0.1, 0]}
      force: [0, -5]
    initial: {phi: 0.0, elbow: negative}
    disturbances:
      - {kind: constant, force: [1, 0], start: 1, stop: 2}
      - {kind: time_sine, amplitude: [0, 2], frequency: 3.0}
      - {kind: position_sine, amplitude: [1, 1], wavenumber: 4, axis: y}
  - name: r2
    task:
      ee: {kind: circle, center: [0.7, 2.0], radius: 0.1, angular_velocity: 0.5}
      base: {kind: hold, point: [0, 2.0], heading: 0.0}
environment:
  walls:
    - {name: floor, point: [0, -1], normal: [0, 3], stiffness: 5000, damping: 10,
       measured: false}
"""

MINIMAL = """\
name: minimal
robots:
  - name: r1
    task:
      ee: {kind: hold, point: [0.7, 0.0]}
      base: {kind: hold, point: [0.0, 0.0]}
"""


def error_of(text: str = FULL, overrides: tuple[str, ...] = (), source: str = "s.yaml"
             ) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        sc.loads(text, source=source, overrides=overrides)
    return info.value


def only_issue(err: ScenarioError) -> sc.Issue:
    assert len(err.issues) == 1, str(err)
    return err.issues[0]


# ------------------------------------------------------------------------------- valid files
def test_full_scenario_loads_and_round_trips():
    s = sc.loads(FULL)
    assert s.name == "paper-test1" and s.seed == 3 and s.time.mode == "lockstep"
    assert s.n_steps == 5000 and s.control_every == 2
    r1, r2 = s.robots
    assert r1.task is not None and r2.task is not None
    assert r1.task.ee.kind == "sine" and r2.task.base.kind == "hold"
    assert isinstance(r1.task.build().ee, Sine) and isinstance(r2.task.build().base, Hold)
    assert [type(d.build()) for d in r1.disturbances] == [
        ConstantForce, TimeSineForce, PositionSineForce]
    assert r1.controller.gains.kv == 12.0 and r1.controller.gains.kf == 10.0
    assert r1.controller.torque_limits == (20.0, 20.0, 30.0, 15.0)
    assert s.environment.walls[0].build().normal == (0.0, 1.0)

    d = s.to_dict()
    json.dumps(d)  # plain data
    assert sc.from_dict(d) == s
    assert sc.loads(yaml.safe_dump(d)) == s
    assert sc.from_dict(d).to_dict() == d


def test_defaults_are_filled_in():
    s = sc.loads(MINIMAL)
    d = s.to_dict()
    assert d["description"] == "" and d["duration"] == 10.0 and d["seed"] == 0
    assert d["time"] == {"physics_dt": 0.001, "control_period": 0.001, "mode": "lockstep",
                         "deadline": 1.0, "actuation_delay": 0, "controllers": "per_robot",
                         "hosts": 1}
    assert d["faults"] == {"policy": "zero_torque", "on_fault": "continue", "brake_gain": 2.0,
                           "inject": []}
    assert d["zenoh"] == {"mode": "peer", "listen": [], "connect": [], "lowlatency": True,
                          "tls": None}
    assert d["telemetry"] == {"rate": 30.0}
    assert d["metrics"] == {"settle_time": 2.0}
    r = d["robots"][0]
    assert r["controller"] == {
        "kind": "redundancy_resolution",
        "gains": {"kv": 10.0, "kp": 25.0, "kf": 10.0, "k2": 5.0, "xi": 2.0, "kpv": 4.0,
                  "kpw": 8.0, "k5": 0.0, "k6": 0.0},
        "model": {},
        "torque_limits": None,
    }
    assert r["params"] == dataclasses.asdict(WMMParams())
    assert r["task"]["force"] == [0.0, 0.0]
    assert r["task"]["ee"] == {"kind": "hold", "point": [0.7, 0.0], "heading": 0.0}
    assert r["initial"] == {"phi": None, "elbow": "positive"}
    assert r["disturbances"] == [] and d["environment"] == {"walls": [], "obstacles": []}
    assert d["payload"] is None and d["plan"] is None and r["slot"] is None
    assert s.n_steps == 10_000 and s.control_every == 1


def test_plant_and_model_params():
    r1, r2 = sc.loads(FULL).robots
    plant, model = r1.plant_params(), r1.model_params()
    assert plant == WMMParams().with_(m_c=18.0)
    assert model == plant.with_(m_c=17.25, I1=0.15)
    assert r2.model_params() == r2.plant_params() == WMMParams()


def test_model_overrides_follow_the_plant():
    # controller.model is a change relative to params, not a stored copy of them
    s = sc.loads(FULL, overrides=["robots.0.params.L1=0.6"])
    assert s.robots[0].model_params().L1 == 0.6
    assert s.robots[0].model_params().m_c == 17.25


def test_ints_and_yaml12_floats_are_numbers():
    s = sc.loads(MINIMAL.replace("name: minimal", "name: m\nduration: 3\ntime: "
                                 "{physics_dt: 1e-3, control_period: 2.0e-3}"))
    assert s.duration == 3.0 and isinstance(s.duration, float)
    assert s.time.physics_dt == 0.001 and s.time.control_period == 0.002


def test_plain_safe_load_is_unchanged():
    # the scenario loader's YAML 1.2 floats must not leak into yaml.SafeLoader itself
    assert yaml.safe_load("1e3") == "1e3"
    assert yaml.safe_load("a: 1\na: 2\n") == {"a": 2}


def test_control_period_multiple_within_roundoff():
    s = sc.loads(FULL, overrides=["time.control_period=0.003"])  # 0.003/0.001 = 2.9999999999999996
    assert s.control_every == 3


def test_controller_kind_defaults():
    s = sc.loads(MINIMAL, overrides=["robots.0.controller={gains: {kv: 3}}"])
    assert s.robots[0].controller.kind == "redundancy_resolution"
    assert s.robots[0].controller.gains.kv == 3.0


def test_kind_lists():
    assert sc.TRAJECTORY_KINDS == ("hold", "line", "sine", "circle")
    assert sc.DISTURBANCE_KINDS == ("constant", "time_sine", "position_sine")
    assert sc.CONTROLLER_KINDS == ("redundancy_resolution",)


def test_initial_positions_and_headings():
    def start(path):  # where a robot on this path starts, and its heading
        return path.sample(0.0)[0], path.unicycle(0.0).phi

    pos, heading = start(Sine(start=(1, 2), amplitude=0.5, wavenumber=3, speed=2, phase=0.5))
    assert pos == pytest.approx((1, 2 + 0.5 * math.sin(0.5)))
    assert heading == pytest.approx(math.atan2(0.5 * 3 * 2 * math.cos(0.5), 2))
    pos, heading = start(Circle(center=(1, 1), radius=2, angular_velocity=-1, phase=math.pi / 2))
    assert pos == pytest.approx((1, 3))
    assert heading == pytest.approx(0.0)  # clockwise at the top: +x
    assert start(Line(start=(0, 0), velocity=(0, 0)))[1] == 0.0
    assert start(Line(start=(0, 0), velocity=(0, -1)))[1] == -math.pi / 2
    assert start(Hold(point=(0, 0), heading=1.25))[1] == 1.25


# ------------------------------------------------------------------------- unknown keys
@pytest.mark.parametrize(
    ("override", "path", "suggestion"),
    [
        ("durration=3", "durration", "duration"),
        ("time.physics_dtt=0.001", "time.physics_dtt", "physics_dt"),
        ("robots.0.controller.gains.kvv=1", "robots[0].controller.gains.kvv", "kv"),
        ("robots.0.controller.kv=1", "robots[0].controller.kv", "gains.kv"),
        ("robots.0.task.ee.amplitud=1", "robots[0].task.ee.amplitud", "amplitude"),
        ("robots.0.disturbances.1.frequncy=2", "robots[0].disturbances[1].frequncy", "frequency"),
        ("environment.walls.0.stifness=1", "environment.walls[0].stifness", "stiffness"),
        ("robots.0.params.L_A=0.1", "robots[0].params.L_A", "L_a"),
        ("robots.1.initial.ph=0", "robots[1].initial.ph", "phi"),
    ],
)
def test_unknown_key_names_path_and_suggests(override, path, suggestion):
    issue = only_issue(error_of(overrides=(override,)))
    assert issue.path == path
    assert "unknown key" in issue.message
    assert f"did you mean {suggestion!r}?" in issue.message
    assert f"set by override {override!r}" in issue.message


def test_unknown_key_in_file_gives_file_and_line(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text(FULL.replace("gains: {kv: 12, kp: 36}", "gains: {kv: 12, kpp: 36}"))
    with pytest.raises(ScenarioError) as info:
        sc.load(f)
    line = FULL.splitlines().index("      gains: {kv: 12, kp: 36}") + 1
    msg = str(info.value)
    assert msg.startswith(f"{f}:{line}: robots[0].controller.gains.kpp: unknown key")
    assert "did you mean 'kp'?" in msg and "allowed keys: kv, kp, kf" in msg


def test_several_problems_are_all_reported():
    err = error_of(overrides=("duration=-1", "robots.1.name=r 2", "seed=1.5"))
    assert {i.path for i in err.issues} == {"duration", "robots[1].name", "seed"}
    assert str(err).startswith("s.yaml: 3 problems in the scenario:\n")
    again = pickle.loads(pickle.dumps(err))
    assert again.issues == err.issues and str(again) == str(err)


# -------------------------------------------------------------------------- unknown kinds
@pytest.mark.parametrize(
    ("override", "path", "family", "suggestion", "known"),
    [
        ("robots.0.task.ee.kind=sin", "robots[0].task.ee.kind", "trajectory", "sine",
         sc.TRAJECTORY_KINDS),
        ("robots.0.disturbances.0.kind=constnat", "robots[0].disturbances[0].kind",
         "disturbance", "constant", sc.DISTURBANCE_KINDS),
        ("robots.0.controller.kind=redundancy", "robots[0].controller.kind", "controller",
         "redundancy_resolution", sc.CONTROLLER_KINDS),
    ],
)
def test_unknown_kind_lists_known_kinds(override, path, family, suggestion, known):
    issue = only_issue(error_of(overrides=(override,)))
    assert issue.path == path
    assert f"unknown {family} kind" in issue.message
    assert f"did you mean {suggestion!r}?" in issue.message
    assert f"known {family} kinds: {', '.join(known)}" in issue.message


def test_missing_kind():
    issue = only_issue(error_of(overrides=("robots.1.task.base={point: [0, 2]}",)))
    assert issue.path == "robots[1].task.base"
    assert "'kind' missing" in issue.message and "hold, line, sine, circle" in issue.message


# ----------------------------------------------------------------------------- wrong values
@pytest.mark.parametrize(
    ("override", "path", "words"),
    [
        ("duration='10'", "duration", "expected a number, got the string '10'"),
        ("duration=ten", "duration", "expected a number"),
        ("duration=0", "duration", "must be > 0"),
        ("duration=.inf", "duration", "finite"),
        ("seed=1.5", "seed", "expected an integer"),
        ("seed=-1", "seed", "must be >= 0"),
        ("name=has space", "name", "must match"),
        ("time.mode=lock_step", "time.mode", "did you mean 'lockstep'?"),
        ("environment.walls.0.measured='yes'", "environment.walls[0].measured",
         "expected true or false"),
        ("environment.walls.0.normal=[0, 0]", "environment.walls[0].normal", "nonzero"),
        ("robots.0.task.force=[1, 2, 3]", "robots[0].task.force", "exactly 2 numbers"),
        ("robots.0.task.force=[1, 'a']", "robots[0].task.force[1]", "expected a number"),
        ("robots.0.task.force=1", "robots[0].task.force", "expected a list"),
        ("robots.0.task.force=[1]", "robots[0].task.force", "exactly 2 numbers, got a list of 1"),
        ("robots.0.controller.torque_limits=[1, 2, 3]", "robots[0].controller.torque_limits",
         "exactly 4 numbers"),
        ("robots.0.controller.torque_limits=[1, 2, 3, -4]",
         "robots[0].controller.torque_limits[3]", "must be > 0"),
        ("robots.0.controller.gains.k2=0", "robots[0].controller.gains.k2", "must be > 0"),
        ("robots.0.controller.gains.kv=-1", "robots[0].controller.gains.kv", "must be >= 0"),
        ("robots.0.disturbances.0.stop=0.5", "robots[0].disturbances[0].stop", "> start"),
        ("robots.1.task.ee.angular_velocity=0", "robots[1].task.ee.angular_velocity", "nonzero"),
        ("robots.1.task.ee.radius=-1", "robots[1].task.ee.radius", "must be > 0"),
        ("robots.0.initial.elbow=up", "robots[0].initial.elbow", "positive, negative"),
        ("robots.0.task=3", "robots[0].task", "expected a mapping"),
        ("robots=[]", "robots", "at least one robot is needed without a payload"),
    ],
)
def test_wrong_value(override, path, words):
    issue = only_issue(error_of(overrides=(override,)))
    assert issue.path == path
    assert words in issue.message


def test_negative_mass_in_plant_params():
    issue = only_issue(error_of(overrides=("robots.0.params.m_c=-2",)))
    assert issue.path == "robots[0].params.m_c"
    assert "must be > 0, got -2" in issue.message


def test_impossible_controller_model():
    issue = only_issue(error_of(overrides=("robots.0.controller.model.I1=0",)))
    assert issue.path == "robots[0].controller.model.I1"
    assert "must be > 0" in issue.message
    issue = only_issue(error_of(overrides=("robots.0.controller.model.I1=null",)))
    assert issue.path == "robots[0].controller.model.I1"
    assert "expected a number, got null" in issue.message


def test_required_keys():
    issue = only_issue(error_of(MINIMAL.replace("name: minimal\n", "")))
    assert issue.path == "name" and "required" in issue.message
    err = error_of(overrides=("robots.1.task.ee={kind: circle, center: [0.7, 2]}",))
    assert [i.path for i in err.issues] == [
        "robots[1].task.ee.radius", "robots[1].task.ee.angular_velocity"]
    assert all("required key missing" in i.message for i in err.issues)


def test_duplicate_names():
    issue = only_issue(error_of(overrides=("robots.1.name=r1",)))
    assert issue.path == "robots[1].name" and "duplicate robot name 'r1'" in issue.message
    two_walls = ("environment.walls=[{name: w, point: [0, 0], normal: [0, 1]},"
                 " {name: w, point: [0, 1], normal: [0, -1]}]")
    issue = only_issue(error_of(overrides=(two_walls,)))
    assert issue.path == "environment.walls[1].name"


def test_time_cross_checks():
    issue = only_issue(error_of(overrides=("metrics.settle_time=5",)))
    assert issue.path == "metrics.settle_time" and "< duration" in issue.message
    # a shorter run than the settled window starts: one line that says what to give too
    issue = only_issue(error_of(overrides=("duration=0.8",)))
    assert issue.path == "metrics.settle_time"
    assert "\n" not in issue.message and "--set metrics.settle_time=0.4" in issue.message
    issue = only_issue(error_of(overrides=("time.control_period=0.0025",)))
    assert issue.path == "time.control_period" and "integer multiple" in issue.message
    issue = only_issue(error_of(overrides=("time.control_period=0.0004",)))
    assert issue.path == "time.control_period"
    issue = only_issue(error_of(overrides=("time.physics_dt=6", "time.control_period=6")))
    assert issue.path == "time.physics_dt"


# ---------------------------------------------------------------------------- reachability
def test_unreachable_end_effector_start():
    # base at the origin heading +x: the mount is at d + L_a = 0.216 m; reach (0.152, 0.876) m
    err = error_of(overrides=("robots.0.task.ee={kind: hold, point: [1.2, 0.0]}",))
    issue = only_issue(err)
    assert issue.path == "robots[0].task.ee"
    assert "0.984 m from the arm mount" in issue.message
    assert "(0.152, 0.876) m" in issue.message
    assert "(0.73, 0)" in issue.message  # a suggested start, mid-reach towards the given one


def test_too_close_and_on_the_boundary():
    p = WMMParams()
    mount = p.d + p.L_a
    for x in (mount + 0.1, mount + p.L1 + p.L2):
        ee = f"robots.0.task.ee={{kind: hold, point: [{x}, 0]}}"
        issue = only_issue(error_of(overrides=(ee,)))
        assert issue.path == "robots[0].task.ee"


def test_reach_uses_the_initial_heading():
    # heading pi puts the mount behind the base path's start, out of reach of [0.7, 0.2]
    issue = only_issue(error_of(overrides=("robots.0.initial.phi=3.14159",)))
    assert issue.path == "robots[0].task.ee"
    # without initial.phi the base path's heading counts: a hold path's heading
    ok = sc.loads(FULL, overrides=("robots.1.task.base.heading=0.2",))
    assert ok.robots[1].initial_heading() == 0.2
    issue = only_issue(error_of(overrides=("robots.1.task.base.heading=3.0",)))
    assert issue.path == "robots[1].task.ee"


def test_reach_uses_the_plant_not_the_controller_model():
    far = "robots.0.task.ee={kind: hold, point: [1.2, 0.0]}"
    issue = only_issue(error_of(overrides=(far, "robots.0.controller.model.L2=0.9")))
    assert issue.path == "robots[0].task.ee"
    s = sc.loads(FULL, overrides=(far, "robots.0.params.L2=0.9"))
    assert s.robots[0].plant_params().L2 == 0.9


# --------------------------------------------------------------------------- files and YAML
def test_missing_file(tmp_path):
    f = tmp_path / "nope.yaml"
    with pytest.raises(ScenarioError, match=re.escape(f"{f}: scenario file not found")):
        sc.load(f)


def test_yaml_syntax_error_names_file_and_line(tmp_path):
    f = tmp_path / "broken.yaml"
    f.write_text("name: x\nrobots:\n  - name: r1\n    task: {ee: [1, 2\n")
    with pytest.raises(ScenarioError) as info:
        sc.load(f)
    issue = only_issue(info.value)
    assert str(info.value).startswith(f"{f}:{issue.line}: YAML error")
    assert issue.line is not None and issue.line >= 4


def test_duplicate_yaml_key():
    issue = only_issue(error_of("name: a\nname: b\n"))
    assert issue.line == 2 and "duplicate key 'name'" in issue.message


@pytest.mark.parametrize(("text", "words"), [("", "empty"), ("- 1\n", "mapping"),
                                             ("a: 1\n---\nb: 2\n", "single document")])
def test_not_a_scenario(text, words):
    assert words in only_issue(error_of(text)).message


# ------------------------------------------------------------------------------- overrides
def test_good_overrides():
    s = sc.loads(FULL, overrides=(
        "robots.0.controller.gains.kv=20",
        "robots[1].controller.gains.kp=49",
        "robots.1.initial.phi=0.1",  # a block the file leaves out
        "robots.1.task.base={kind: line, start: [0, 2], velocity: [0.2, 0]}",
        "description=with = sign",
    ))
    assert s.robots[0].controller.gains.kv == 20.0
    assert s.robots[1].controller.gains.kp == 49.0
    assert s.robots[1].initial.phi == 0.1
    assert s.robots[1].task is not None
    assert isinstance(s.robots[1].task.build().base, Line)
    assert s.description == "with = sign"


@pytest.mark.parametrize(
    ("override", "words"),
    [
        ("duration", "expected KEY.PATH=VALUE"),
        ("=3", "bad key path"),
        ("robots..0.name=x", "bad key path"),
        ("robots.0.controller.gains.kv =[1", "not valid YAML"),
        ("robots.5.name=x", "robots has 2 item(s)"),
        ("robots.name=x", "robots has no item named 'name'"),  # robots by name
        ("duration.x=1", "duration is not a mapping"),
        ("seed.0=1", "seed is not a list"),
        ("cargo.0.mass=1", "cargo is not in the scenario"),
    ],
)
def test_bad_overrides(override, words):
    issue = only_issue(error_of(overrides=(override,)))
    assert f"override {override!r}" in issue.message and words in issue.message


def test_override_of_unknown_top_level_block_is_caught_by_validation():
    issue = only_issue(error_of(overrides=("cargo.mass=1",)))
    assert issue.path == "cargo" and "unknown key" in issue.message


def test_load_overrides(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(FULL)
    assert sc.load(str(f), ["seed=9"]).seed == 9
    with pytest.raises(TypeError):
        sc.load(f, "seed=9")  # one string, not a list of them


def test_from_dict_does_not_modify_its_input():
    d = sc.loads(FULL).to_dict()
    before = json.dumps(d)
    sc.from_dict(d, overrides=["seed=5"])
    assert json.dumps(d) == before


# ----------------------------------------------------------------------------- JSON Schema
def _validate(schema: dict[str, Any], value: Any, root: dict[str, Any], where: str = "") -> None:
    """A small JSON Schema (2020-12) checker: the keywords pydantic emits."""
    if "$ref" in schema:
        name = schema["$ref"].removeprefix("#/$defs/")
        _validate(root["$defs"][name], value, root, where)
    types = {"object": dict, "array": list, "string": str, "boolean": bool, "null": type(None)}
    t = schema.get("type")
    if t in ("number", "integer"):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        assert ok and (t == "number" or float(value).is_integer()), (where, value)
    elif t is not None:
        assert isinstance(value, types[t]), (where, t, value)
    if "const" in schema:
        assert value == schema["const"], where
    if "enum" in schema:
        assert value in schema["enum"], where
    if "minimum" in schema:
        assert value >= schema["minimum"], where
    if "exclusiveMinimum" in schema:
        assert value > schema["exclusiveMinimum"], where
    if "pattern" in schema:
        assert re.search(schema["pattern"], value), where
    if isinstance(value, dict):
        props = schema.get("properties", {})
        for key in schema.get("required", []):
            assert key in value, (where, key)
        for key, v in value.items():
            if key in props:
                _validate(props[key], v, root, f"{where}.{key}")
            else:
                assert schema.get("additionalProperties", True) is not False, (where, key)
    if isinstance(value, list):
        assert len(value) >= schema.get("minItems", 0), where
        assert len(value) <= schema.get("maxItems", math.inf), where
        prefix = schema.get("prefixItems", [])
        for i, v in enumerate(value):
            sub = prefix[i] if i < len(prefix) else schema.get("items")
            if sub is not None:
                _validate(sub, v, root, f"{where}[{i}]")
    if "if" in schema:
        try:
            _validate(schema["if"], value, root, where)
        except AssertionError:
            pass
        else:
            _validate(schema.get("then", {}), value, root, where)
    if "not" in schema:
        try:
            _validate(schema["not"], value, root, where)
        except AssertionError:
            pass
        else:
            raise AssertionError((where, "not"))
    for key in ("anyOf", "oneOf"):
        if key in schema:
            matches = 0
            for sub in schema[key]:
                try:
                    _validate(sub, value, root, where)
                    matches += 1
                except AssertionError:
                    pass
            assert matches >= 1 if key == "anyOf" else matches == 1, (where, key, matches)


def test_json_schema_structure():
    schema = sc.json_schema()
    json.dumps(schema)
    assert schema["$schema"].startswith("https://json-schema.org/")
    assert schema["type"] == "object" and schema["additionalProperties"] is False
    assert {"name", "duration", "time", "metrics", "robots", "environment"} <= set(
        schema["properties"])
    # name, unless it extends a base (robots may be left out: a passive payload)
    assert set(schema["then"]["required"]) == {"name"}
    assert schema["if"] == {"not": {"required": ["extends"]}}
    defs = schema["$defs"]
    assert "(s)" in schema["properties"]["duration"]["description"]
    assert "(1/s)" in defs["Gains"]["properties"]["kv"]["description"]
    assert defs["PlantParams"]["properties"]["m_c"]["description"] == "Base mass (kg)."
    for name in ("HoldPath", "LinePath", "SinePath", "CirclePath", "ConstantDisturbance"):
        assert defs[name]["required"][0] == "kind", name
    task = defs["TaskSpec"]["properties"]["ee"]
    assert task["discriminator"]["propertyName"] == "kind"
    assert set(task["discriminator"]["mapping"]) == set(sc.TRAJECTORY_KINDS)


def test_every_wmm_parameter_is_described_with_a_unit():
    props = sc.json_schema()["$defs"]["PlantParams"]["properties"]
    names = [f.name for f in dataclasses.fields(WMMParams)]
    assert list(props) == names
    for name in names:
        assert re.search(r"\(.+\)\.$", props[name]["description"]), name
        assert props[name]["default"] == getattr(WMMParams(), name)


def test_json_schema_validates_an_example():
    schema = sc.json_schema()
    for text in (FULL, MINIMAL):
        _validate(schema, yaml.safe_load(text), schema)  # as written
        _validate(schema, sc.loads(text).to_dict(), schema)  # fully resolved
    bad = sc.loads(FULL).to_dict()
    bad["robots"][0]["controller"]["gains"]["kvv"] = 1
    with pytest.raises(AssertionError):
        _validate(schema, bad, schema)
    bad = sc.loads(FULL).to_dict()
    bad["robots"][0]["task"]["ee"]["kind"] = "sin"
    with pytest.raises(AssertionError):
        _validate(schema, bad, schema)
    bad = sc.loads(FULL).to_dict()
    del bad["robots"][0]["task"]["ee"]["kind"]
    with pytest.raises(AssertionError):
        _validate(schema, bad, schema)


# ----------------------------------------------------------------------- property: round trip
finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
nonneg = st.floats(min_value=0.0, max_value=1e6, allow_nan=False)
positive = st.floats(min_value=1e-9, max_value=1e6, allow_nan=False)
vec = st.tuples(finite, finite)
gains = st.fixed_dictionaries({
    "kv": nonneg, "kp": nonneg, "kf": nonneg, "k2": positive, "xi": positive,
    "kpv": positive, "kpw": positive, "k5": nonneg, "k6": nonneg,
})
nonzero_vec = vec.filter(lambda v: v != (0.0, 0.0))


@settings(max_examples=60, deadline=None)
@given(
    g=gains,
    force=vec,
    amp=vec,
    base=st.tuples(st.floats(-100, 100), st.floats(-100, 100)),
    heading=st.floats(-math.pi, math.pi),
    rho=st.floats(0.16, 0.87),
    angle=st.floats(-math.pi, math.pi),
    limits=st.none() | st.tuples(positive, positive, positive, positive),
    normal=nonzero_vec,
    point=vec,
)
def test_random_valid_scenarios_round_trip(g, force, amp, base, heading, rho, angle, limits,
                                           normal, point):
    p = WMMParams()
    mount = (base[0] + (p.d + p.L_a) * math.cos(heading),
             base[1] + (p.d + p.L_a) * math.sin(heading))
    ee = [mount[0] + rho * math.cos(angle), mount[1] + rho * math.sin(angle)]
    data = {
        "name": "prop",
        "robots": [{
            "name": "r",
            "controller": {"gains": g, "torque_limits": None if limits is None else list(limits)},
            "task": {"ee": {"kind": "hold", "point": ee},
                     "base": {"kind": "hold", "point": list(base), "heading": heading},
                     "force": list(force)},
            "disturbances": [{"kind": "time_sine", "amplitude": list(amp), "frequency": 1.0}],
        }],
        "environment": {"walls": [{"name": "w", "point": list(point), "normal": list(normal)}]},
    }
    s = sc.from_dict(data)
    r = s.robots[0]
    assert r.controller.gains.model_dump() == g
    assert r.task is not None
    assert r.task.force == force and r.disturbances[0].amplitude == amp
    assert math.hypot(*s.environment.walls[0].build().normal) == pytest.approx(1.0)
    d = s.to_dict()
    assert sc.from_dict(d) == s
    assert sc.loads(yaml.safe_dump(d)) == s


@pytest.mark.parametrize("name", ["x" * 1000, "a\0b"])
def test_extends_a_name_no_file_can_have_is_the_files_error(tmp_path, name):
    """A base name too long for the file system (ENAMETOOLONG) or with a NUL byte: an error of
    the scenario at its extends key, not an internal one."""
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"extends": name, "name": "x"}))
    with pytest.raises(ScenarioError) as e:
        sc.load(path)
    assert "extends: base scenario" in str(e.value) and "is not a file name" in str(e.value)
