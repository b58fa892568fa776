"""Writing scenarios from parts: formations expand into the anchors their geometry says (evenly
spaced, symmetric, a set distance inside the outline) and pass assembly; ``extends`` chains
resolve in order, merge robots by name and name the base file and line of a problem in it;
the scenarios rewritten with them resolve to the same scenario as their old files."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import pytest
import yaml
from test_scenario import _validate

from fleet.scenario import ScenarioError, from_dict, json_schema, load, loads

ROOT = Path(__file__).resolve().parents[1]
BEFORE = Path(__file__).with_name("golden") / "before"

HEAD = """\
name: f
duration: 2.0
metrics: {settle_time: 0.5}
plan: {kind: line, start: [0.0, 0.0, 0.0], velocity: [0.3, 0.0], ramp: 1.0}
"""


def formation(shape: str, group: str, **kw) -> str:
    return HEAD + f"payload: {{shape: {shape}, mass: 10.0}}\nrobots:\n  - {group}\n"


def anchors(sc):
    return [tuple(r.anchor) for r in sc.robots]


def flat(points):
    return [c for p in points for c in p]


# ---------------------------------------------------------------------------------- formations
@pytest.mark.parametrize("n", [3, 4, 5, 6])
def test_a_ring_on_a_disc_is_evenly_spaced_and_symmetric(n):
    R, off, start = 0.6, 0.1, 0.0
    sc = loads(formation(f"{{kind: circle, radius: {R}}}",
                         f"formation: {{kind: ring, count: {n}, offset: {off}, start: {start}}}"))
    a = anchors(sc)
    assert [r.name for r in sc.robots] == [f"r{k}" for k in range(n)]
    assert len(a) == n
    for k, (x, y) in enumerate(a):
        assert math.hypot(x, y) == pytest.approx(R - off, abs=1e-9)
        assert math.atan2(y, x) % (2 * math.pi) == pytest.approx(
            (start + 2 * math.pi * k / n) % (2 * math.pi), abs=1e-8)
    # evenly spaced around the centre: the anchors sum to zero
    assert sum(x for x, _ in a) == pytest.approx(0.0, abs=1e-8)
    assert sum(y for _, y in a) == pytest.approx(0.0, abs=1e-8)
    # and the placed robots share the load equally, by symmetry
    assert all(r.slot is None for r in sc.robots)
    assert all(isinstance(r["slot"], list) for r in sc.to_dict()["robots"])


def test_a_ring_with_a_radius_and_on_a_polygon_outline():
    sc = loads(formation("{kind: box, size: [1.6, 1.0]}",
                         "formation: {kind: ring, count: 4, offset: 0.1}"))
    # rays at 0, 90, 180, 270 degrees meet the box's sides at 0.8 and 0.5
    assert flat(anchors(sc)) == pytest.approx(
        flat([(0.7, 0.0), (0.0, 0.4), (-0.7, 0.0), (0.0, -0.4)]), abs=1e-9)
    sc = loads(formation("{kind: box, size: [1.0, 1.0]}",
                         "formation: {kind: ring, count: 2, radius: 0.3, center: [0.1, 0.0]}"))
    assert flat(anchors(sc)) == pytest.approx(flat([(0.4, 0.0), (-0.2, 0.0)]), abs=1e-9)


def test_three_along_a_beam_axis_are_evenly_spaced_from_end_to_end():
    sc = loads(formation("{kind: box, size: [2.4, 0.2]}",
                         "formation: {kind: along, count: 3, offset: 0.1}\n"
                         "    names: [rear, middle, front]"))
    assert [r.name for r in sc.robots] == ["rear", "middle", "front"]
    assert anchors(sc) == [(-1.1, 0.0), (0.0, 0.0), (1.1, 0.0)]
    # at fractions, on a given segment
    sc = loads(formation("{kind: box, size: [2.4, 0.2]}",
                         "formation: {kind: along, from: [-1.0, 0.0], to: [1.0, 0.0], "
                         "at: [0.0, 0.25, 1.0]}"))
    assert anchors(sc) == [(-1.0, 0.0), (-0.5, 0.0), (1.0, 0.0)]


def _line_distance(p, a, b):
    (x, y), (ax, ay), (bx, by) = p, a, b
    return abs((bx - ax) * (y - ay) - (by - ay) * (x - ax)) / math.hypot(bx - ax, by - ay)


def test_corners_of_a_polygon_are_offset_from_both_edges():
    verts = [[0.7, 0.0], [-0.35, 0.606], [-0.35, -0.606]]
    off = 0.08
    sc = loads(formation(f"{{kind: polygon, vertices: {verts}}}",
                         f"formation: {{kind: corners, offset: {off}}}"))
    a = anchors(sc)
    assert len(a) == 3
    for i, p in enumerate(a):
        prev, here, nxt = verts[i - 1], verts[i], verts[(i + 1) % 3]
        assert _line_distance(p, prev, here) == pytest.approx(off, abs=1e-8)
        assert _line_distance(p, here, nxt) == pytest.approx(off, abs=1e-8)
        # inside: nearer the centroid than its corner
        assert math.hypot(*p) < math.hypot(*here)
    box = loads(formation("{kind: box, size: [1.2, 0.8]}",
                          "formation: {kind: corners, offset: 0.1}"))
    assert flat(anchors(box)) == pytest.approx(
        flat([(-0.5, -0.3), (0.5, -0.3), (0.5, 0.3), (-0.5, 0.3)]))


def test_shared_and_per_member_keys():
    sc = loads(formation(
        "{kind: box, size: [2.4, 0.2]}",
        "formation: {kind: along, count: 2, offset: 0.1}\n"
        "    prefix: bot\n"
        "    strategy: {kind: squeeze, internal_force: 5.0}\n"
        "    controller: {gains: {kv: 20}}\n"
        "    members:\n"
        "      - {}\n"
        "      - {name: boss, strategy: {kind: motion}, controller: {gains: {kp: 90}}}"))
    a, b = sc.robots
    assert (a.name, b.name) == ("bot0", "boss")
    assert a.strategy.kind == "squeeze" and b.strategy.kind == "motion"
    assert b.controller.gains.kv == 20 and b.controller.gains.kp == 90


def test_set_and_overrides_name_a_formations_members(tmp_path):
    """``set:`` (and ``--set``) reach a member of a formation by the name the formation
    gives it, as a plain robot's name: only that member changes."""
    text = formation("{kind: circle, radius: 0.6}",
                     "formation: {kind: ring, count: 4, offset: 0.1}\n"
                     "    controller: {gains: {kv: 20}}")
    base = tmp_path / "base.yaml"
    base.write_text(text)
    (tmp_path / "s.yaml").write_text("extends: base.yaml\nset:\n"
                                     "  robots.r2.controller.gains.kv: 25\n")
    sc = load(tmp_path / "s.yaml")
    assert [(r.name, r.controller.gains.kv) for r in sc.robots] == [
        ("r0", 20.0), ("r1", 20.0), ("r2", 25.0), ("r3", 20.0)]
    sc = load(base, ["robots.r3.strategy={kind: motion}"])
    assert [r.name for r in sc.robots if r.strategy.kind == "motion"] == ["r3"]
    # names given by names: and members' own keys stay theirs
    named = formation("{kind: circle, radius: 0.6}",
                      "formation: {kind: ring, count: 2, offset: 0.1}\n"
                      "    names: [left, right]\n"
                      "    members: [{controller: {gains: {kp: 90}}}, {}]")
    sc = loads(named, overrides=["robots.left.controller.gains.kv=7"])
    left, right = sc.robots
    assert (left.controller.gains.kv, left.controller.gains.kp) == (7.0, 90.0)
    assert right.controller.gains.kv != 7.0
    with pytest.raises(ScenarioError, match="no item named 'r9'"):
        load(base, ["robots.r9.controller.gains.kv=1"])


@pytest.mark.parametrize(("group", "path", "words"), [
    ("formation: {kind: ring, count: 3, radus: 2}", "robots[0].formation.radus",
     "did you mean 'radius'"),
    ("formation: {kind: rign, count: 3}", "robots[0].formation.kind", "did you mean 'ring'"),
    ("formation: {kind: ring, count: 3}\n    names: [a, b]", "robots[0].names",
     "3 members, got 2"),
    ("formation: {kind: ring, count: 3}\n    anchor: [0, 0]", "robots[0].anchor",
     "sets its robots' anchors"),
    ("formation: {kind: corners}", "robots[0].formation", "no corners"),
    ("formation: {kind: ring, count: 2}\n    controller: {gains: {kv: -1}}",
     "robots[0].controller.gains.kv", "member 0 of the formation"),
    ("formation: {kind: ring, count: 2}\n    members: [{}, {strategy: {kind: nope}}]",
     "robots[0].members[1].strategy.kind", "member 1"),
])
def test_formation_errors_name_the_formation_in_the_file(group, path, words):
    with pytest.raises(ScenarioError) as e:
        loads(formation("{kind: circle, radius: 0.6}", group), source="f.yaml")
    issue = next(i for i in e.value.issues if i.path == path)
    assert words in issue.message and issue.line is not None and issue.line >= 6, str(e.value)


def test_generated_names_that_clash_are_reported_at_the_second_formation():
    text = formation("{kind: circle, radius: 0.6}", "formation: {kind: ring, count: 2}\n"
                     "  - formation: {kind: ring, count: 2, radius: 0.2}")
    with pytest.raises(ScenarioError) as e:
        loads(text)
    issue = e.value.issues[0]
    assert issue.path == "robots[1].name" and "duplicate robot name 'r0'" in issue.message
    assert issue.line == 8


def test_a_resolved_formation_has_no_formation_and_reloads_the_same():
    sc = loads(formation("{kind: circle, radius: 0.6}", "formation: {kind: ring, count: 5}"))
    d = sc.to_dict()
    assert "formation" not in yaml.safe_dump(d)
    again = loads(yaml.safe_dump(d))
    assert again.to_dict() == d
    assert [r.q0 for r in again.setup.robots] == [r.q0 for r in sc.setup.robots]


# ------------------------------------------------------------------------------------- extends
def write(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    return tmp_path / name


BASE = HEAD + """\
payload: {shape: {kind: box, size: [1.6, 0.2]}, mass: 10.0}
robots:
  - name: rear
    slot: [-0.9, -0.55, 0.0]
    anchor: [-0.7, 0.0]
    strategy: {kind: squeeze, internal_force: 5.0}
  - name: front
    slot: [0.5, -0.55, 0.0]
    anchor: [0.7, 0.0]
"""


def test_extends_chains_resolve_in_order(tmp_path):
    write(tmp_path, "c.yaml", BASE + "description: from c\nseed: 1\n")
    write(tmp_path, "b.yaml", "extends: c.yaml\nseed: 2\nduration: 3.0\n")
    a = write(tmp_path, "a.yaml", "extends: b.yaml\nname: a\nset: {duration: 4.0}\n")
    sc = load(a)
    assert (sc.name, sc.description, sc.seed, sc.duration) == ("a", "from c", 2, 4.0)
    # a list of bases merges in order, the file's own keys last
    write(tmp_path, "d.yaml", "seed: 7\ndescription: from d\n")
    e = write(tmp_path, "e.yaml", "extends: [c.yaml, d.yaml]\ndescription: own\n")
    sc = load(e)
    assert (sc.seed, sc.description, sc.name) == (7, "own", "f")


def test_robots_merge_by_name_and_a_new_kind_replaces_a_block(tmp_path):
    write(tmp_path, "base.yaml", BASE)
    child = write(tmp_path, "child.yaml", """\
extends: base.yaml
robots:
  - name: rear
    strategy: {kind: motion}
    controller: {gains: {kv: 30}}
  - name: extra
    slot: [0.0, 0.6, 3.141592653589793]
    anchor: [0.0, 0.05]
""")
    sc = load(child)
    assert [r.name for r in sc.robots] == ["rear", "front", "extra"]
    rear = sc.robot("rear")
    assert rear.strategy.kind == "motion"  # not squeeze with its internal_force left over
    assert tuple(rear.slot) == (-0.9, -0.55, 0.0) and rear.controller.gains.kv == 30


def test_set_takes_robot_names_and_every_item(tmp_path):
    write(tmp_path, "base.yaml", BASE)
    child = write(tmp_path, "child.yaml", "extends: base.yaml\nset:\n"
                  "  robots.*.controller.gains.kv: 25\n  robots.front.strategy.kind: motion\n")
    sc = load(child)
    assert [r.controller.gains.kv for r in sc.robots] == [25, 25]
    assert sc.robot("front").strategy.kind == "motion"
    # --set takes names too
    sc = load(child, ["robots.rear.controller.gains.kp=80"])
    assert sc.robot("rear").controller.gains.kp == 80


def test_a_problem_in_a_base_names_the_base_file_and_line(tmp_path):
    write(tmp_path, "base.yaml", BASE.replace("strategy: {kind: squeeze, internal_force: 5.0}",
                                              "strategy: {kind: squeeze, internal_froce: 5.0}"))
    child = write(tmp_path, "child.yaml", "extends: base.yaml\nset:\n"
                  "  robots.front.strategy.kind: moton\n")
    with pytest.raises(ScenarioError) as e:
        load(child)
    by_path = {i.path: i for i in e.value.issues}
    froce = by_path["robots[0].strategy.internal_froce"]
    assert froce.source == str(tmp_path / "base.yaml") and froce.line == 10
    assert f"{tmp_path / 'base.yaml'}:10: robots[0].strategy" in str(e.value)
    kind = by_path["robots[1].strategy.kind"]
    assert kind.source is None and kind.line == 3 and "did you mean 'motion'" in kind.message


@pytest.mark.parametrize(("files", "words", "where"), [
    ({"a.yaml": "extends: b.yaml\n", "b.yaml": "extends: a.yaml\n"},
     "extends cycle: a.yaml -> b.yaml -> a.yaml", "b.yaml:1"),
    ({"a.yaml": "name: a\nextends: nothere.yaml\n"}, "base scenario 'nothere.yaml' not found",
     "a.yaml:2"),
    ({"a.yaml": "extends: [b.yaml, 3]\n"}, "expected a scenario file name", "a.yaml:1"),
    ({"a.yaml": "extends: b.yaml\n", "b.yaml": "- 1\n"}, "not a mapping", "a.yaml:1"),
    ({"a.yaml": "extends: b.yaml\n", "b.yaml": "name: [\n"}, "YAML error", "b.yaml:2"),
    ({"a.yaml": "extends: b.yaml\nset: {robots.nobody.seed: 1}\n", "b.yaml": BASE},
     "no item named 'nobody' (names: rear, front", "a.yaml:2"),
])
def test_bad_extends_are_clear_errors(tmp_path, files, words, where):
    for name, text in files.items():
        write(tmp_path, name, text)
    with pytest.raises(ScenarioError) as e:
        load(tmp_path / "a.yaml")
    assert words in str(e.value) and f"{tmp_path / where}" in str(e.value), str(e.value)


def test_extends_and_formations_together(tmp_path):
    write(tmp_path, "disc.yaml", formation("{kind: circle, radius: 0.6}",
                                           "formation: {kind: ring, count: 4}"))
    child = write(tmp_path, "six.yaml", "extends: disc.yaml\nset: {robots.0.formation.count: 6}\n")
    sc = load(child)
    assert len(sc.robots) == 6
    # the formation is expanded after the merge: the ring follows a changed payload
    big = write(tmp_path, "big.yaml", "extends: disc.yaml\npayload: {shape: {radius: 0.9}}\n")
    assert math.hypot(*load(big).robots[0].anchor) == pytest.approx(0.85)


# ------------------------------------------------------------------------- the rewritten files
@pytest.mark.parametrize("name", ["equal_share", "leader_follower", "motion", "squeeze"])
def test_rewritten_strategy_files_resolve_to_their_old_scenarios(name):
    new = load(ROOT / "scenarios" / "transport" / "strategies" / f"{name}.yaml")
    old = load(BEFORE / f"strategy_{name}.yaml")
    assert yaml.safe_dump(new.to_dict()) == yaml.safe_dump(old.to_dict())


@pytest.mark.parametrize("path", ["strategies/equal_share.yaml", "strategies/leader_follower.yaml",
                                  "strategies/motion.yaml", "strategies/squeeze.yaml",
                                  "disc_ring.yaml", "beam_three.yaml"])
def test_the_short_files_have_no_hand_computed_slots_or_anchors(path):
    text = (ROOT / "scenarios" / "transport" / path).read_text()
    data = yaml.safe_load(text)
    assert not any("slot" in r or "anchor" in r for r in data.get("robots", []))
    assert "slot" not in str(data.get("set", {})) and "anchor" not in str(data.get("set", {}))
    assert len([ln for ln in text.splitlines() if ln.strip()]) <= 20
    assert "extends" in data or any("formation" in r for r in data["robots"])


# --------------------------------------------------------------------------------- JSON Schema
def test_the_json_schema_covers_extends_set_and_formations():
    schema = json_schema()
    for path in ("strategies/leader_follower.yaml", "disc_ring.yaml", "beam_three.yaml",
                 "beam_tow.yaml"):
        _validate(schema, yaml.safe_load((ROOT / "scenarios" / "transport" / path).read_text()),
                  schema)
    bad = yaml.safe_load((ROOT / "scenarios" / "transport" / "disc_ring.yaml").read_text())
    bad["robots"][0]["formation"]["kind"] = "rign"
    with pytest.raises(AssertionError):
        _validate(schema, bad, schema)
    bad = copy.deepcopy(bad)
    bad["robots"][0]["formation"] = {"kind": "ring", "count": 3}
    bad["robots"][0]["anchor"] = [0.0, 0.0]  # a formation sets the anchors
    with pytest.raises(AssertionError):
        _validate(schema, bad, schema)
    # without extends, name and robots are required
    with pytest.raises(AssertionError):
        _validate(schema, {"duration": 1.0}, schema)
    _validate(schema, {"extends": "base.yaml", "duration": 1.0}, schema)


def test_from_dict_of_a_formation():
    d = yaml.safe_load(formation("{kind: circle, radius: 0.6}",
                                 "formation: {kind: ring, count: 3}"))
    before = copy.deepcopy(d)
    sc = from_dict(d)
    assert len(sc.robots) == 3 and d == before


# ------------------------------------------------------------------------ the formation kinds
FORMATION_EXAMPLES = {
    "ring": ("{kind: circle, radius: 0.6}", {"count": 3, "offset": 0.1}, 3),
    "along": ("{kind: box, size: [2.4, 0.2]}", {"at": [0.0, 1.0]}, 2),
    "corners": ("{kind: box, size: [1.2, 0.8]}", {"offset": 0.1}, 4),
}


def test_every_formation_kind_has_an_example_here():
    from fleet.scenario.formations import FORMATIONS

    assert sorted(FORMATION_EXAMPLES) == FORMATIONS.names()


@pytest.mark.parametrize("kind", sorted(FORMATION_EXAMPLES))
def test_a_formation_kind_s_schema_is_its_runtime_class_s(kind):
    import dataclasses
    import json

    from fleet.scenario.formations import FORMATIONS
    from fleet.scenario.models import spec_model

    shape, fields, n = FORMATION_EXAMPLES[kind]
    block = json.dumps({"kind": kind, **fields})
    assert len(loads(formation(shape, f"formation: {block}")).robots) == n
    cls = FORMATIONS[kind]
    model = spec_model(cls, kind)
    for f in dataclasses.fields(cls):
        mf = model.model_fields[f.metadata.get("key", f.name)]
        assert mf.description == f.metadata["doc"]
        if f.default is not dataclasses.MISSING and not f.metadata.get("required"):
            assert mf.default == f.default
        else:
            assert mf.is_required()
    kinds = {d.get("properties", {}).get("kind", {}).get("const")
             for d in json_schema()["$defs"].values()}
    assert kind in kinds


# ------------------------------------------------------------------------ docs/scenarios.md
def _doc_blocks():
    text = (ROOT / "docs" / "scenarios.md").read_text()
    return [yaml.safe_load(b) for b in re.findall(r"```yaml\n(.*?)```", text, re.S)]


def test_the_examples_of_docs_scenarios_md_load():
    blocks = _doc_blocks()
    full = blocks[0]
    assert from_dict(full).name == "my-beam"
    tried = 1
    for b in blocks[1:]:
        if "extends" in b:
            continue  # the strategy files themselves are loaded above
        d = copy.deepcopy(full)
        if "payload" in b:
            d["payload"] = b["payload"]
        if b["robots"][0].get("formation") is None:
            d["robots"][0].update(b["robots"][0])
        else:
            d["robots"] = b["robots"]
        assert from_dict(d).robots, b
        tried += 1
    assert tried == 5
