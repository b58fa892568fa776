"""The robot kinds (robot.kind, robot.kinds): the registry, each kind's declarations checked
against its own model (the sizes of the matrices it builds, the states its plant steps, the
torques its controller returns), the WMM's packed reference against its users (the Python
packer and unpacker, the compiled kernel's C source), and a scan of the code outside the kinds
for the bare state sizes and reference slot numbers that the kinds' declarations replace."""

from __future__ import annotations

import dataclasses
import io
import re
import tokenize
from pathlib import Path

import numpy as np
import pytest

import robot.kinds  # noqa: F401  (registers the built-in kinds)
from robot import kernel
from robot.controller import Reference, unpack_reference
from robot.kind import KINDS, Field, Layout, RobotKind
from robot.kinds.omni.controller import BasePose
from robot.kinds.omni.kind import OmniKind
from robot.kinds.wmm import WMMKind
from robot.model import WMM, WMMParams
from robot.plant import PlantState
from robot.registry import DuplicateNameError, UnknownNameError
from robot.trajectory import Unicycle

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ the registry
def test_the_built_in_kinds_are_registered_and_an_unknown_one_is_refused():
    assert KINDS["wmm"] is WMMKind and KINDS["omni"] is OmniKind
    assert WMMKind.kind == "wmm" and OmniKind.kind == "omni"
    assert WMMKind.wired and OmniKind.wired  # a scenario selects either (robots.*.kind)
    with pytest.raises(UnknownNameError, match="did you mean 'omni'"):
        KINDS["omin"]


def test_a_kind_registered_twice_names_both_files():
    with pytest.raises(DuplicateNameError, match="already registered"):
        KINDS.register("wmm")(type("Another", (RobotKind,), {}))
    assert KINDS["wmm"] is WMMKind


@pytest.mark.parametrize("kind", [WMMKind, OmniKind], ids=["wmm", "omni"])
def test_a_kinds_labels_and_units_agree_with_its_sizes(kind):
    kind.check()
    assert kind.sensed.q.stop - kind.sensed.q.start == kind.n_q
    assert kind.sensed.zd.stop - kind.sensed.zd.start == kind.n_z
    assert len(kind.reference_layout.labels()) == kind.reference_layout.size
    assert {p.name for p in kind.parts} >= {"base", "link1", "link2", "ee"}
    for p in kind.parts:
        for name in p.from_params:
            assert name in {f.name for f in dataclasses.fields(kind.params_class)}, (p, name)


# ------------------------------------------------------------------ the WMM
def test_the_wmm_kinds_sizes_are_its_models():
    m = WMM(WMMParams())
    q = WMMKind.initial_state(WMMParams(), axle=(0.3, -0.2), phi=0.4, ee=(1.0, 0.3))
    assert q.shape == (WMMKind.n_q,)
    S = m.S(q)  # qdot = S(q) zdot: n_q rows, n_z columns
    assert S.shape == (WMMKind.n_q, WMMKind.n_z)
    assert m.A(q).shape[1] == WMMKind.n_q
    assert m.StE().shape[1] == WMMKind.n_u  # the motors' map to the independent velocities
    state = WMMKind.plant(WMMParams()).step(PlantState.at_rest(q), [0.0] * WMMKind.n_u, 1e-3)
    assert state.q.shape == (WMMKind.n_q,) and state.zd.shape == (WMMKind.n_z,)
    out = WMMKind.controller(WMMParams()).compute(
        0.0, list(q), [0.0] * WMMKind.n_z,
        Reference((1.0, 0.3), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0),
                  Unicycle(0.3, -0.2, 0.4, 0.0, 0.0)))
    assert len(out.tau_m) == WMMKind.n_u


def test_the_wmm_kinds_labels_are_the_recordings_columns():
    from fleet.recording import ros2
    from fleet.recording.export import _LAYOUT
    from fleet.runtime.messages import Command, MessageError, RobotTelemetry, Sensors

    # the recording's columns (docs/recording-format.md; robot.model's q and zdot), which the
    # export now takes from the kind
    assert WMMKind.q_labels == ("x_c", "y_c", "phi", "theta_R", "theta_L", "theta_1", "theta_2")
    assert WMMKind.q_units == ("m", "m", "rad", "rad", "rad", "rad", "rad")
    assert WMMKind.z_labels == ("thetadot_R", "thetadot_L", "thetadot_1", "thetadot_2")
    assert WMMKind.z_units == ("rad/s",) * 4
    assert _LAYOUT["q"] == (WMMKind.q_labels, WMMKind.q_units)
    assert tuple(f"theta_{j}" for j in ("R", "L", "1", "2")) == ros2.JOINTS == WMMKind.q_labels[3:]
    assert len(_LAYOUT["tau"][0]) == WMMKind.n_u
    # the messages are sized by the kind: its sizes round-trip, one number more is refused
    msg = Sensors(3, 0.003, tuple(float(k) for k in range(WMMKind.n_q)),
                  tuple(float(k) for k in range(WMMKind.n_z)), (1.0, 2.0))
    assert Sensors.decode(msg.encode()) == msg
    with pytest.raises(MessageError):
        Sensors(3, 0.003, (0.0,) * (WMMKind.n_q + 1), (0.0,) * WMMKind.n_z, (1.0, 2.0)).encode()
    two = (0.0, 0.0)
    cmd = Command(3, tuple(float(k) for k in range(WMMKind.n_u)), two, two, two, two)
    assert Command.decode(cmd.encode()) == cmd
    with pytest.raises(MessageError):
        Command(3, (0.0,) * (WMMKind.n_u + 1), two, two, two, two).encode()
    # telemetry carries every robot's q at its own kind's size (a mixed fleet's)
    from fleet.runtime.messages import Telemetry

    robots = tuple(RobotTelemetry(k.kind, tuple(float(j) for j in range(k.n_q)), two, False)
                   for _, k in KINDS.items())
    assert Telemetry.decode(Telemetry(1, 0.1, 1.0, False, robots).encode()).robots == robots


def _distinct_reference() -> tuple[Reference, list[float]]:
    """A reference whose 13 numbers all differ, and them in the order the layout names."""
    values = [float(10 * k + 1) for k in range(WMMKind.reference_layout.size)]
    v = iter(values)
    ref = Reference((next(v), next(v)), (next(v), next(v)), (next(v), next(v)),
                    (next(v), next(v)), Unicycle(next(v), next(v), next(v), next(v), next(v)))
    return ref, values


def test_the_wmm_reference_layout_covers_the_13_slots_once():
    layout = WMMKind.reference_layout
    assert layout is kernel.REFERENCE and layout.size == kernel.REF_SIZE == 13
    seen = [0] * layout.size
    for f in layout.fields:
        for k in range(layout.slice(f.name).start, layout.slice(f.name).stop):
            seen[k] += 1
    assert seen == [1] * 13
    assert layout.base == slice(8, 13)  # the unicycle's five, as the kernel packs them


def test_the_packed_reference_puts_each_field_where_the_layout_says():
    ref, _ = _distinct_reference()
    packed = kernel.pack_reference(ref)
    L = WMMKind.reference_layout
    assert packed[L.x_d] == ref.x_d and packed[L.xd_d] == ref.xd_d
    assert packed[L.xdd_d] == ref.xdd_d and packed[L.F_d] == ref.F_d
    u = ref.base
    assert packed[L.base_xy] == (u.x, u.y)
    assert packed[L.base_phi] == (u.phi,) and packed[L.base_v] == (u.v,)
    assert packed[L.base_w] == (u.w,)
    assert unpack_reference(packed) == ref


def test_the_compiled_kernels_c_reads_the_reference_as_the_layout_says():
    src = (ROOT / "robot" / "csrc" / "fk_kernel.c").read_text()
    L, O = kernel.REFERENCE, kernel.OUTPUT

    def r(name: str, i: int = 0) -> str:
        return f"ref[{L.offset(name) + i}]"

    for i, x in ((0, "xd0"), (1, "xd1")):
        assert (f"double u{i} = (({r('xdd_d', i)} + (c->kv * ({r('xd_d', i)} - {x}))) + "
                f"(c->kp * ({r('x_d', i)} - x{i})))") in src
        assert f"(c->kf * ({r('F_d', i)} + F[{i}]))" in src
    assert f"double dx = {r('base_xy')} - ax, dy = {r('base_xy', 1)} - ay;" in src
    assert f"fk_wrap({r('base_phi')} - phi)" in src
    assert f"double v_r = {r('base_v')}, w_r = {r('base_w')};" in src
    used = {int(k) for k in re.findall(r"(?<!double )\bref\[(\d+)\]", src)}
    assert used == set(range(L.size))  # every slot read, none beyond
    # the one-robot entry packs its arguments in the layout's order
    m = re.search(r"double ref\[(\d+)\] = \{([^}]*)\};", src)
    assert m and int(m.group(1)) == L.size
    args = [a.strip() for a in m.group(2).split(",")]
    assert args == ["xd0", "xd1", "vd0", "vd1", "ad0", "ad1", "Fd0", "Fd1", "bx", "by", "bphi",
                    "bv", "bw"]
    # and the batch strides are the kind's sizes
    assert f"ref + {L.size} * i" in src and f"out + {O.size} * i" in src
    assert f"q + {WMMKind.n_q} * i" in src and f"z + {WMMKind.n_z} * i" in src
    for name, var in (("u", "u0"), ("v", "vR"), ("saturated", "saturated")):
        assert f"out[{O.offset(name)}] = {var};" in src
    assert f"i < {O.slice('tau_m').stop}; i++)\n        out[i] = tm[i];" in src


@pytest.mark.skipif(not kernel.available(), reason="compiled kernel not built")
def test_the_kernels_output_row_is_laid_out_as_declared():
    q = WMMKind.initial_state(WMMParams(), axle=(0.0, 0.0), phi=0.2, ee=(0.9, 0.4))
    ctrl = WMMKind.controller(WMMParams(), torque_limits=[5.0] * WMMKind.n_u)
    ref, _ = _distinct_reference()
    ref = dataclasses.replace(ref, x_d=(0.95, 0.35), xd_d=(0.1, 0.0), xdd_d=(0.0, 0.0),
                              F_d=(0.0, 0.0), base=Unicycle(0.0, 0.0, 0.2, 0.1, 0.0))
    zd = [0.1, -0.2, 0.3, 0.05]
    tau, u, v, sat = kernel.ControllerBatch([ctrl]).compute(
        0.0, np.array([q]), np.array([zd]), np.array([kernel.pack_reference(ref)]))
    py = ctrl._compute_python(0.0, list(q), zd, ref, (0.0, 0.0))
    assert tau[0].tolist() == list(py.tau_m) and u[0].tolist() == list(py.u)
    assert v[0, :2].tolist() == list(py.v[:2]) and bool(sat[0]) == py.saturated


# ------------------------------------------------------------------ the omni base
def test_the_omni_kinds_sizes_are_its_models():
    from robot.kinds.omni.model import Omni, OmniParams
    from robot.kinds.omni.plant import OmniState

    assert (OmniKind.n_q, OmniKind.n_z, OmniKind.n_u) == (5, 5, 6)
    p = OmniParams()
    m = Omni(p)
    q = OmniKind.initial_state(p, base=(0.1, 0.2, 0.3), ee=(0.9, 0.5))
    assert q.shape == (OmniKind.n_q,)
    assert m.M(q).shape == (OmniKind.n_z, OmniKind.n_z)
    assert m.B(q).shape == (OmniKind.n_z, OmniKind.n_u)
    assert m.Jq(q).shape == (2, OmniKind.n_z)
    state = OmniKind.plant(p).step(OmniState.at_rest(q), [0.0] * OmniKind.n_u, 1e-3)
    assert state.q.shape == (OmniKind.n_q,) and state.zd.shape == (OmniKind.n_z,)
    out = OmniKind.controller(p).compute(
        0.0, list(q), [0.0] * OmniKind.n_z,
        Reference((0.9, 0.5), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), BasePose(0.1, 0.2, 0.3)))
    assert len(out.tau_m) == OmniKind.n_u


def test_the_omni_reference_layout_holds_a_base_pose():
    L = OmniKind.reference_layout
    pose = [f.name for f in dataclasses.fields(BasePose)]
    assert L.base.stop - L.base.start == len(pose) == 9
    assert [lab.removeprefix("base_") for lab in L.labels()[L.base]] == \
        ["x", "y", "phi", "vx", "vy", "w", "ax", "ay", "alpha"] == pose
    assert L.labels()[: L.base.start] == WMMKind.reference_layout.labels()[: L.base.start]


# ------------------------------------------------------------------ layouts
def test_a_layout_refuses_what_it_cannot_lay_out():
    with pytest.raises(ValueError, match="twice"):
        Layout("x", (Field("a", 1), Field("a", 2)))
    with pytest.raises(ValueError, match="labels"):
        Field("a", 2, labels=("x",))
    with pytest.raises(ValueError, match="consecutive"):
        Layout("x", (Field("a", 1), Field("b", 1), Field("c", 1)), groups={"g": ("a", "c")})
    with pytest.raises(ValueError, match="reserved"):
        Layout("x", (Field("size", 1),))
    with pytest.raises(AttributeError, match="no field 'z'"):
        Layout("x", (Field("a", 1),)).z  # noqa: B018


# ------------------------------------------------------------------ no bare sizes or slots
# The WMM's own model files: its equations are written for its sizes (generated or derived).
WMM_OWN = {"robot/model.py", "robot/dynamics.py", "robot/_terms.py", "robot/codegen.py",
           "robot/codegen_c.py", "robot/plant.py", "robot/ik.py", "robot/base_tracking.py"}
# A state size (7 coordinates, 13 reference numbers) as an array's dimension or a message's
# length; the WMM's rate and motor size 4 as a message's length.
BARE_SIZE = re.compile(
    r"\(\s*[A-Za-z_][\w.]*\s*,\s*(?:7|13)\s*\)"  # np.zeros((n, 7)), _rows(q, n, 13)
    r"|reshape\(\s*-1\s*,\s*(?:7|13)\s*\)"
    r"|\(\s*(?:7|13)\s*,\s*\)"  # a shape (7,)
    r"|\bLen\(\s*(?:4|7|13)\s*\)"
    r"|\[\s*0(?:\.0)?\s*\]\s*\*\s*(?:4|7|13)\b")
# A slot of the packed reference by number: on the names a reference goes by, any literal
# index; on ``r``, the slots past the end-effector's 2-vectors and the base's.
BARE_SLOT = re.compile(
    r"\b(?:ref|refs|packed|reference)\[[\s\d:,]*\d[\s\d:,]*\]"
    r"|\br\[\s*(?:[6-9]|1[0-2])\s*\]"
    r"|\br\[\s*\d+\s*:\s*(?:8|13)\s*\]")


def _code_lines(path: Path) -> dict[int, str]:
    """The code of each line of ``path`` with its comments and strings left out."""
    lines: dict[int, list[str]] = {}
    skip = {tokenize.COMMENT, tokenize.STRING}
    fstring = getattr(tokenize, "FSTRING_MIDDLE", None)
    for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
        if tok.type in skip or tok.type == fstring:
            continue
        lines.setdefault(tok.start[0], []).append(tok.string)
    return {n: "".join(t) for n, t in lines.items()}


def bare_numbers(root: Path = ROOT) -> list[str]:
    found = []
    for pkg in ("robot", "payload", "fleet", "web"):
        for path in sorted((root / pkg).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            if rel.startswith("robot/kinds/") or rel in WMM_OWN:
                continue
            for n, line in _code_lines(path).items():
                if BARE_SIZE.search(line) or BARE_SLOT.search(line):
                    found.append(f"{rel}:{n}: {line}")
    return found


def test_no_bare_state_size_or_reference_slot_outside_the_kinds():
    assert bare_numbers() == [], "\n".join(
        ["read these from the robot's kind (robot.kind; the WMM: robot.kinds.wmm.WMMKind, "
         "robot.kernel.REFERENCE):"] + bare_numbers())


def test_the_scan_finds_what_it_looks_for(tmp_path):
    # the scan itself, on the forms the kinds replaced (so it cannot pass by finding nothing)
    bad = tmp_path / "fleet"
    bad.mkdir()
    (bad / "x.py").write_text(
        "import numpy as np\n"
        "q = np.zeros((n, 7))  # (n, 7) in a comment is fine\n"
        "doc = 'np.zeros((n, 7)) in a string is fine'\n"
        "u = Unicycle(*r[8:13])\n"
        "f = (r[6], r[7])\n"
        "b = packed[8:13]\n"
        "m: Annotated[tuple[float, ...], Len(7)]\n"
        "s = stack('q', (7,))\n"
        "ok = (r[0], r[1])\n")
    for pkg in ("robot", "payload", "web"):
        (tmp_path / pkg).mkdir()
    found = [f.split(":")[1] for f in bare_numbers(tmp_path)]
    assert found == ["2", "4", "5", "6", "7", "8"]
