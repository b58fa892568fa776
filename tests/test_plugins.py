"""A researcher's own kinds from files outside the package: plugins, as a user writes and runs
them. A strategy in ``my_share.py`` beside ``my_scenario.yaml`` (``plugins: [my_share.py]``)
passes ``fleet check``, runs in process, lockstep and grouped with the same recording, in a
sweep on local workers and on Ray, and in ``fleet compare``; an installed package's entry point
is seen without ``plugins:``; every bad plugin is exit 2 or a named fault of its robot, never a
traceback."""

from __future__ import annotations

import base64
import csv
import hashlib
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fleet.recording import differences
from fleet.recording import load as load_recording
from fleet.runtime.bus import free_tcp_port
from fleet.scenario import ScenarioError, from_dict, json_schema, load, loads
from robot.sharing import STRATEGIES, Strategy
from tests import test_distributed
from tests.plugin_state import kept_registries
from tests.ray_private import private_ray
from tests.test_distributed import wait_line

ROOT = Path(__file__).resolve().parents[1]
BEAM_TOW = (ROOT / "scenarios" / "transport" / "beam_tow.yaml").as_posix()
SHORT = ["duration=1.0", "metrics.settle_time=0.5", "time.deadline=30"]

# A strategy as a researcher writes it: the minimum-norm share of the planned wrench, scaled.
MY_SHARE = '''
"""Scaled minimum-norm share (a user's strategy)."""
import math
from dataclasses import dataclass

from fleet.plugins import Strategy, param, register_strategy


@register_strategy("my_share")
@dataclass
class MyShare(Strategy):
    scale: float = param(1.0, ge=0, doc="Scale of the share (1).")
    squeeze: float = param(0.0, ge=0, doc="Internal force (N).")

    def start(self):
        self._share = self.ctx.share_matrix()
        self._squeeze = self.ctx.internal_direction()[2 * self.ctx.index:2 * self.ctx.index + 2]

    def desired_force(self, t):
        ctx = self.ctx
        fx, fy, tz = ctx.belief.wrench(ctx.plan, t)
        th = ctx.plan.sample(t)[0][2]
        c, s = math.cos(th), math.sin(th)
        bx, by = c * fx + s * fy, -s * fx + c * fy
        S, k, q = self._share, self.scale, self.squeeze
        f0 = k * (S[0, 0] * bx + S[0, 1] * by + S[0, 2] * tz) + q * self._squeeze[0]
        f1 = k * (S[1, 0] * bx + S[1, 1] * by + S[1, 2] * tz) + q * self._squeeze[1]
        return (c * f0 - s * f1, s * f0 + c * f1)

    def internal_setpoint(self, t):
        return self.squeeze if self.squeeze else None
'''

SCENARIO = f"""
extends: {BEAM_TOW}
name: my-scenario
plugins: [my_share.py]
set:
  robots.*.strategy: {{kind: my_share}}
"""


procs = test_distributed.procs  # its processes, each in its own session, none left behind


@pytest.fixture(autouse=True)
def registries():
    """Each test's plugins are its own: the registries and the loader's caches as they were."""
    with kept_registries():
        yield


@pytest.fixture
def project(tmp_path):
    """``my_share.py`` beside ``my_scenario.yaml``, in a folder of the user's."""
    (tmp_path / "my_share.py").write_text(MY_SHARE)
    (tmp_path / "my_scenario.yaml").write_text(SCENARIO)
    return tmp_path


def fleet(*args: str, cwd: Path = ROOT, env: dict | None = None, timeout: float = 180
          ) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fleet.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


def sets(*more: str) -> list[str]:
    return [a for s in (*SHORT, *more) for a in ("--set", s)]


def no_traceback(r: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr


# ------------------------------------------------------------------- registries read late
def test_a_kind_registered_after_the_schema_is_imported_validates():
    """The schema reads the registry when a scenario is read: a strategy registered now, long
    after fleet.scenario was imported, is a kind like the built-in ones."""
    from dataclasses import dataclass

    from fleet.plugins import param, register_strategy

    text = f"extends: {BEAM_TOW}\nname: late\nset:\n  robots.*.strategy: {{kind: late_share}}\n"
    with pytest.raises(ScenarioError, match="unknown strategy kind 'late_share'"):
        loads(text, source=str(ROOT / "x.yaml"))

    @register_strategy("late_share")
    @dataclass
    class Late(Strategy):
        gain: float = param(2.0, gt=0, doc="A gain (1).")

    sc = loads(text, source=str(ROOT / "x.yaml"))
    assert [r.strategy.build() for r in sc.robots] == [Late(), Late()]
    assert "LateShareStrategy" in json_schema()["$defs"]
    with pytest.raises(ScenarioError, match=r"strategy\.gain: must be > 0"):
        loads(text + "  robots.0.strategy.gain: -1\n", source=str(ROOT / "x.yaml"))


def test_a_plugin_strategy_passes_fleet_check_and_its_parameters_are_checked(project):
    r = fleet("check", str(project / "my_scenario.yaml"))
    assert r.returncode == 0, r.stderr
    assert "ok:" in r.stdout
    r = fleet("check", str(project / "my_scenario.yaml"), "--set", "robots.0.strategy.scal=2")
    assert r.returncode == 2
    assert "robots[0].strategy.scal: unknown key (did you mean 'scale'?)" in r.stderr
    r = fleet("check", str(project / "my_scenario.yaml"), "--set", "robots.0.strategy.scale=-1")
    assert r.returncode == 2 and "robots[0].strategy.scale: must be >= 0" in r.stderr
    r = fleet("check", str(project / "my_scenario.yaml"), "--set",
              "robots.0.strategy={kind: my_shar}")
    assert r.returncode == 2
    assert "unknown strategy kind 'my_shar' (did you mean 'my_share'?)" in r.stderr
    assert "my_share (plugin my_share.py)" in r.stderr  # the listing names plugin kinds
    no_traceback(r)


def test_plugin_paths_are_relative_to_the_file_that_names_them(tmp_path):
    """A base scenario in another folder names its plugin relative to itself; the scenario
    extending it adds its own, relative to itself; the resolved scenario has both, absolute."""
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "my_share.py").write_text(MY_SHARE)
    (tmp_path / "lib" / "base.yaml").write_text(SCENARIO.replace("name: my-scenario",
                                                                 "name: base"))
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "noise.py").write_text(NOISE)
    (tmp_path / "study" / "run.yaml").write_text(
        "extends: ../lib/base.yaml\nname: run\nplugins: [noise.py]\n"
        "set:\n  robots.*.sensors: [{kind: my_offset, offset: [0.5, 0.0]}]\n")
    sc = load(tmp_path / "study" / "run.yaml")
    assert sc.plugins == (str(tmp_path / "lib" / "my_share.py"),
                          str(tmp_path / "study" / "noise.py"))
    assert sc.robots[0].strategy.kind == "my_share"
    assert sc.robots[0].sensors[0].kind == "my_offset"
    again = from_dict(sc.to_dict())  # what every other process of a run reads
    assert again.to_dict() == sc.to_dict()


# -------------------------------------------------------------------------- every mode
def test_a_plugin_strategy_records_the_same_bits_in_process_lockstep_and_grouped(project):
    runs = {}
    for mode, more in (("inprocess", []), ("lockstep", []),
                       ("grouped", ["time.controllers=grouped", "time.hosts=2"])):
        out = project / mode
        r = fleet("run", str(project / "my_scenario.yaml"), "--headless", "-q", "--mode",
                  "inprocess" if mode == "inprocess" else "lockstep", "--out", str(out),
                  *sets("robots.*.strategy.squeeze=5.0", *more))
        assert r.returncode == 0, r.stderr
        runs[mode] = load_recording(out)
    assert differences(runs["lockstep"], runs["inprocess"]) == []
    assert differences(runs["grouped"], runs["inprocess"]) == []
    # the plugin ran: it squeezes the beam with 5 N, which equal_share would not
    summary = json.loads((project / "inprocess" / "summary.json").read_text())
    assert summary["internal_force_rms_settled"] == pytest.approx(5.0, rel=0.05)


def test_fleet_compare_tabulates_a_plugin_strategy_beside_equal_share(project):
    (project / "equal.yaml").write_text(
        SCENARIO.replace("kind: my_share", "kind: equal_share").replace("my-scenario", "equal"))
    r = fleet("compare", str(project / "my_scenario.yaml"), str(project / "equal.yaml"),
              "--json", "--out", str(project / "cmp"), *sets())
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert [row["scenario"] for row in rows] == ["my-scenario", "equal"]
    # scale 1 and no squeeze: the same minimum-norm share as equal_share, so the same numbers
    a, b = rows
    assert a["load_share_mean_settled"] == pytest.approx(b["load_share_mean_settled"], rel=1e-9)
    assert a["position_error_max"] == pytest.approx(b["position_error_max"], rel=1e-9)


ray_tmp = pytest.fixture(private_ray, name="ray_tmp")


def test_a_plugin_strategy_runs_in_a_sweep_on_local_workers_and_on_ray(project, tmp_path,
                                                                      request):
    import fleet

    (project / "sweep.yaml").write_text(
        "name: mine-vs-equal\nscenarios: [my_scenario.yaml]\n"
        f"set: [{', '.join(SHORT)}]\n"
        "grid:\n  robots.*.strategy.kind: [my_share, equal_share]\n"
        "metrics: [internal_force_rms, payload.position_error_max]\n")
    local = fleet.sweep(project / "sweep.yaml", out=project / "local", jobs=2)
    rows = local.to_dict("records")
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert [r["robots.*.strategy.kind"] for r in rows] == ["my_share", "equal_share"]
    # on Ray, the plugin file reaches the workers through the runtime environment: here it is
    # gone from its folder once the sweep is read, as on a machine that never had it
    pytest.importorskip("ray")
    request.getfixturevalue("ray_tmp")  # a private Ray instance
    from fleet.study import load_sweep, run_sweep

    sw = load_sweep(project / "sweep.yaml")
    (project / "my_share.py").rename(project / "elsewhere.py")
    ray_rows = run_sweep(sw, project / "ray", jobs=2, backend="ray", progress=False)
    assert [r["status"] for r in ray_rows] == ["ok", "ok"], [r["error"] for r in ray_rows]
    for a, b in zip(rows, ray_rows):
        assert a["internal_force_rms"] == b["internal_force_rms"]  # the same bits
        assert a["digest"] == b["digest"]


# ---------------------------------------------------------------- other kinds of plugin
NOISE = '''
from dataclasses import dataclass
from typing import ClassVar

from fleet.plugins import Noise, param, register_sensor_noise


@register_sensor_noise("my_offset")
@dataclass(frozen=True)
class MyOffset(Noise):
    """A constant offset of the wrist force reading."""

    part: ClassVar[str] = "F"
    offset: tuple[float, float] = param((0.0, 0.0), doc="Offset [x, y] (N).")

    def apply(self, value, t, rng):
        return (value[0] + self.offset[0], value[1] + self.offset[1])
'''

CONTROLLER = '''
from dataclasses import dataclass

from fleet.plugins import ControllerKind, RedundancyController, param, register_controller


class Softer(RedundancyController):
    def __init__(self, params, gains, limits, factor):
        super().__init__(params, gains, limits)
        self.factor = factor

    def task_law(self, x, xd, ref, F):
        u = super().task_law(x, xd, ref, F)
        return (self.factor * u[0], self.factor * u[1])


@register_controller("softer")
@dataclass(frozen=True)
class SofterKind(ControllerKind):
    """The paper's law with the task-space acceleration scaled."""

    factor: float = param(1.0, gt=0, doc="Scale of the task-space acceleration (1).")

    def make(self, model, gains, torque_limits):
        return Softer(model, gains, torque_limits, self.factor)
'''


def test_a_plugin_controller_and_sensor_noise_run_alike_in_process_and_lockstep(tmp_path):
    (tmp_path / "noise.py").write_text(NOISE)
    (tmp_path / "ctrl.py").write_text(CONTROLLER)
    (tmp_path / "sc.yaml").write_text(
        f"extends: {BEAM_TOW}\nname: mine\nplugins: [noise.py, ctrl.py]\nset:\n"
        "  robots.*.sensors: [{kind: my_offset, offset: [0.5, -0.25]}]\n"
        "  robots.*.controller.kind: softer\n"
        "  robots.*.controller.factor: 1.0\n")
    runs = {}
    for mode in ("inprocess", "lockstep"):
        r = fleet("run", str(tmp_path / "sc.yaml"), "--headless", "-q", "--mode", mode,
                  "--out", str(tmp_path / mode), *sets())
        assert r.returncode == 0, r.stderr
        runs[mode] = load_recording(tmp_path / mode)
    assert differences(runs["lockstep"], runs["inprocess"]) == []
    # the robots read their wrist force through the plugin's model: the truth plus its offset
    from fleet.sim.sensors import SensorModel, TrueState
    from robot.plant import EEForces

    sc = load(tmp_path / "sc.yaml")
    sensors = SensorModel(["rear"], seed=0, noise=[tuple(n.build() for n in
                                                         sc.robots[0].sensors)])
    truth = TrueState(0, 0.0, [(0.0,) * 7], [(0.0,) * 4], [EEForces((3.0, -1.0), (0.0, 0.0))])
    assert sensors.measure(truth)["rear"].F == (3.5, -1.25)
    with_noise = runs["inprocess"]
    # factor 1 is the paper's law (in its Python): the same bits as the built-in controller
    r = fleet("run", str(tmp_path / "sc.yaml"), "--headless", "-q", "--mode", "inprocess",
              "--out", str(tmp_path / "paper"),
              *sets("robots.*.controller={kind: redundancy_resolution, "
                    "gains: {kv: 20, kp: 100, kf: 0.2}}"))
    assert r.returncode == 0, r.stderr
    assert differences(load_recording(tmp_path / "paper"), with_noise) == []
    # and the offset changed what the robots did
    r = fleet("run", str(tmp_path / "sc.yaml"), "--headless", "-q", "--mode", "inprocess",
              "--out", str(tmp_path / "clean"), *sets("robots.*.sensors=[]"))
    assert r.returncode == 0, r.stderr
    assert differences(load_recording(tmp_path / "clean"), with_noise) != []


# ---------------------------------------------------------------------------- the join
def test_fleet_robot_from_another_folder_joins_with_the_same_plugin_and_is_refused_with_another(
        project, tmp_path, procs):
    """Another host has its own copy of the scenario and of the plugin file: the same content
    joins and records what in-process records; another version of the file is refused, the
    message naming the file."""
    ref = project / "ref"
    assert fleet("run", str(project / "my_scenario.yaml"), "--headless", "-q", "--mode",
                 "inprocess", "--out", str(ref), *sets()).returncode == 0
    other = tmp_path / "other_host"
    other.mkdir()
    (other / "my_scenario.yaml").write_text(SCENARIO)
    for content, ok in ((MY_SHARE, True), (MY_SHARE + "\n# tuned\n", False)):
        (other / "my_share.py").write_text(content)
        port = free_tcp_port()
        run_id = f"plug{os.getpid()}{int(ok)}"
        out = tmp_path / f"run{int(ok)}"
        world = procs.start("run", str(project / "my_scenario.yaml"), "--headless", "-q",
                            "--mode", "lockstep", "--out", str(out), "--external", "rear",
                            "--run-id", run_id, "--listen", f"tcp/127.0.0.1:{port}", *sets())
        wait_line(world.stderr, "waiting for robot rear")
        robot = procs.start("robot", str(other / "my_scenario.yaml"), "--name", "rear",
                            "--run-id", run_id, "--connect", f"tcp/127.0.0.1:{port}", *sets())
        _, err = world.communicate(timeout=120)
        _, rerr = robot.communicate(timeout=60)
        if ok:
            assert world.returncode == 0, err
            assert robot.returncode == 0, rerr
            assert differences(load_recording(out), load_recording(ref)) == []
        else:
            assert world.returncode == 2, err
            assert "other plugins" in err and "my_share.py differs" in err, err
            # and the controller is told why, and says so
            assert robot.returncode == 2, rerr
            assert "the world refused this controller" in rerr and "my_share.py" in rerr
            assert "Traceback" not in err + rerr


# ----------------------------------------------------------------------- bad plugins
BAD = {
    "missing": (None, "plugins[0]: {dir}/mine.py: plugin file not found"),
    "syntax": ("from fleet.plugins import Strategy\ndef f(:\n    pass\n",
               "plugins[0]: {dir}/mine.py:2: SyntaxError: invalid syntax"),
    "import": ("import numpy\nimport no_such_module_for_fleet\n",
               "plugins[0]: {dir}/mine.py:2: ModuleNotFoundError: No module named "
               "'no_such_module_for_fleet'"),
    "raises": ("x = 1\nraise RuntimeError('not configured')\n",
               "plugins[0]: {dir}/mine.py:2: RuntimeError: not configured"),
    "builtin name": ("from dataclasses import dataclass\n"
                     "from fleet.plugins import Strategy, register_strategy\n"
                     "@register_strategy('equal_share')\n@dataclass\nclass E(Strategy):\n"
                     "    pass\n",
                     "force-sharing strategy 'equal_share' is registered twice: by fleet's "
                     "own equal_share.py and by {dir}/mine.py"),
    "not a dataclass": ("from fleet.plugins import Strategy, register_strategy\n"
                        "@register_strategy('nodc')\nclass E(Strategy):\n    pass\n",
                        "force-sharing strategy 'nodc': E must be a dataclass"),
    "not a strategy": ("from dataclasses import dataclass\n"
                       "from fleet.plugins import register_strategy\n"
                       "@register_strategy('nostrat')\n@dataclass\nclass E:\n    pass\n",
                       "'E' must be a class subclassing robot.sharing.Strategy"),
    "a field no scenario can give": (
        "from dataclasses import dataclass, field\n"
        "from fleet.plugins import Strategy, register_strategy\n"
        "@register_strategy('listy')\n@dataclass\nclass E(Strategy):\n"
        "    gains: list = field(default_factory=list)\n",
        "E's fields cannot be scenario keys"),
    "module": ("", "plugins[0]: no module named 'no.such.plugin'"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_plugin_is_exit_2_naming_the_entry_and_the_file_and_line(case, tmp_path):
    source, expected = BAD[case]
    if source is not None:
        (tmp_path / "mine.py").write_text(source)
    entry = "no.such.plugin" if case == "module" else "mine.py"
    (tmp_path / "sc.yaml").write_text(f"extends: {BEAM_TOW}\nname: bad\nplugins: [{entry}]\n")
    r = fleet("check", str(tmp_path / "sc.yaml"))
    assert r.returncode == 2
    assert expected.format(dir=tmp_path) in r.stderr, r.stderr
    assert f"{tmp_path / 'sc.yaml'}:3:" in r.stderr  # the scenario's line that names it
    no_traceback(r)
    r = fleet("run", str(tmp_path / "sc.yaml"), "--headless", "--mode", "lockstep", "--out",
              str(tmp_path / "out"))
    assert r.returncode == 2 and not (tmp_path / "out").exists()  # nothing started
    no_traceback(r)
    # and the registries are as they were: nothing of a failed plugin stays registered
    if source:
        with pytest.raises(ScenarioError):
            load(tmp_path / "sc.yaml")
        assert "nodc" not in STRATEGIES and "listy" not in STRATEGIES


def test_a_name_registered_by_two_plugin_files_names_both(tmp_path):
    (tmp_path / "a.py").write_text(MY_SHARE)
    (tmp_path / "b.py").write_text(MY_SHARE.replace("Scaled", "Another"))
    (tmp_path / "sc.yaml").write_text(f"extends: {BEAM_TOW}\nname: two\nplugins: [a.py, b.py]\n")
    r = fleet("check", str(tmp_path / "sc.yaml"))
    assert r.returncode == 2
    line = MY_SHARE.splitlines().index('@register_strategy("my_share")') + 1  # the decorator
    assert (f"plugins[1]: {tmp_path / 'b.py'}:{line}: force-sharing strategy 'my_share' is "
            f"registered twice: by {tmp_path / 'a.py'} and by {tmp_path / 'b.py'}") in r.stderr
    no_traceback(r)


RAISER = '''
from dataclasses import dataclass

from fleet.plugins import Strategy, param, register_strategy


@register_strategy("fragile")
@dataclass
class Fragile(Strategy):
    at: float = param(0.3, doc="When it fails (s).")
    nan: bool = param(False, doc="Return NaN instead of raising.")

    def desired_force(self, t):
        if t >= self.at:
            return (float("nan"), 0.0) if self.nan else (1.0 / 0.0, 0.0)
        return (0.0, 0.0)
'''


@pytest.mark.parametrize("nan", [False, True])
def test_a_strategy_that_raises_or_returns_nan_is_a_named_fault_of_its_robot(nan, tmp_path):
    (tmp_path / "fragile.py").write_text(RAISER)
    (tmp_path / "sc.yaml").write_text(
        f"extends: {BEAM_TOW}\nname: fragile\nplugins: [fragile.py]\n"
        f"set:\n  robots.rear.strategy: {{kind: fragile, nan: {str(nan).lower()}}}\n")
    runs = {}
    for mode in ("inprocess", "lockstep"):
        r = fleet("run", str(tmp_path / "sc.yaml"), "--headless", "-q", "--mode", mode, "--out",
                  str(tmp_path / mode), *sets())
        assert r.returncode == 0, r.stderr  # faults.on_fault: continue
        no_traceback(r)
        why = ("StrategyError: strategy 'fragile' (fragile.py) returned a reference that is not "
               "finite at t = 0.3 s (F_d)" if nan else
               "ZeroDivisionError: float division by zero (fragile.py:15, in desired_force)")
        assert f"controller rear failed at tick 300 (t = 0.300 s): {why}" in r.stderr, r.stderr
        summary = json.loads((tmp_path / mode / "summary.json").read_text())
        assert [(f["robot"], f["reason"]) for f in summary["faults"]] == [("rear", "error")]
        runs[mode] = load_recording(tmp_path / mode)
    assert differences(runs["lockstep"], runs["inprocess"]) == []


# ------------------------------------------------------------------------ entry points
def _wheel(folder: Path) -> Path:
    """A wheel of a tiny package that declares a fleet.plugins entry point, made here."""
    files = {
        "fleet_tiny/__init__.py": MY_SHARE.replace('"my_share"', '"tiny_share"'),
        "fleet_tiny-0.1.dist-info/METADATA": "Metadata-Version: 2.1\nName: fleet-tiny\n"
                                             "Version: 0.1\n",
        "fleet_tiny-0.1.dist-info/WHEEL": "Wheel-Version: 1.0\nGenerator: tests\n"
                                          "Root-Is-Purelib: true\nTag: py3-none-any\n",
        "fleet_tiny-0.1.dist-info/entry_points.txt": "[fleet.plugins]\ntiny = fleet_tiny\n",
    }
    record = []
    for name, text in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(text.encode()).digest()).rstrip(b"=")
        record.append(f"{name},sha256={digest.decode()},{len(text.encode())}")
    record.append("fleet_tiny-0.1.dist-info/RECORD,,")
    files["fleet_tiny-0.1.dist-info/RECORD"] = "\n".join(record) + "\n"
    path = folder / "fleet_tiny-0.1-py3-none-any.whl"
    with zipfile.ZipFile(path, "w") as z:
        for name, text in files.items():
            z.writestr(name, text)
    return path


def test_an_installed_package_with_a_fleet_plugins_entry_point_is_seen_without_plugins(tmp_path):
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                        "--no-index", "--target", str(site), str(_wheel(tmp_path))],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    (tmp_path / "sc.yaml").write_text(
        f"extends: {BEAM_TOW}\nname: tiny\nset:\n  robots.*.strategy: {{kind: tiny_share}}\n")
    env = {"PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    r = fleet("check", str(tmp_path / "sc.yaml"), env=env)
    assert r.returncode == 0, r.stderr
    r = fleet("schema", env=env)
    assert r.returncode == 0 and "TinyShareStrategy" in r.stdout
    r = fleet("check", str(tmp_path / "sc.yaml"))  # not installed here: an unknown kind
    assert r.returncode == 2 and "unknown strategy kind 'tiny_share'" in r.stderr


def test_fleet_schema_with_a_scenario_includes_its_plugin_kinds(project):
    r = fleet("schema", "--scenario", str(project / "my_scenario.yaml"))
    assert r.returncode == 0, r.stderr
    schema = json.loads(r.stdout)
    mine = schema["$defs"]["MyShareStrategy"]
    assert mine["properties"]["scale"]["description"] == "Scale of the share (1)."
    assert mine["properties"]["scale"]["minimum"] == 0
    assert "MyShareStrategy" not in fleet("schema").stdout


def test_the_report_and_the_replay_draw_a_plugin_strategy_s_setpoint(project):
    out = project / "run"
    r = fleet("run", str(project / "my_scenario.yaml"), "--headless", "-q", "--mode",
              "inprocess", "--out", str(out), "--report",
              *sets("robots.*.strategy.squeeze=5.0"))
    assert r.returncode == 0, r.stderr
    from fleet.output.report import _setpoints

    rec = load_recording(out)
    t = np.linspace(0.0, 1.0, 5)
    curves = _setpoints(rec, t)
    assert [names for names, _ in curves] == [["rear", "front"]]
    assert np.array_equal(curves[0][1], np.full(5, 5.0))
    assert (out / "report" / "payload_internal.png").is_file()
    # the plugin file gone, the recording still says what the strategy declared
    (project / "my_share.py").rename(project / "moved.py")
    assert [(n, list(y)) for n, y in _setpoints(rec, t)] == [(["rear", "front"], [5.0] * 5)]
    from web.frame import RecordingFrames

    frames = RecordingFrames(rec)
    assert frames.series_labels["internal"] == ["internal", "setpoint"]
    _, (measured, setpoint) = frames.window("internal", 1.0, 0.5)
    assert np.array_equal(setpoint, np.full(len(setpoint), 5.0))
    assert np.nanmean(measured) == pytest.approx(5.0, rel=0.05)  # the beam is squeezed so


def test_results_csv_names_the_plugin_kind(project):
    """The sweep table says which strategy each row ran (a plugin kind like any other)."""
    (project / "sweep.yaml").write_text(
        "name: one\nscenarios: [my_scenario.yaml]\n"
        f"set: [{', '.join(SHORT)}]\ngrid:\n  robots.*.strategy.scale: [0.5, 1.0]\n")
    r = fleet("sweep", str(project / "sweep.yaml"), "--out", str(project / "sw"), "--jobs", "0",
              "-q")
    assert r.returncode == 0, r.stderr
    with (project / "sw" / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["robots.*.strategy.scale"] for r in rows] == ["0.5", "1.0"]
    assert all(r["status"] == "ok" for r in rows)
    assert [r["faults"] for r in rows] == ["0", "0"]  # the table counts every run's faults


def test_a_strategy_that_cannot_start_is_the_scenarios_error(tmp_path):
    """fleet check binds every robot's strategy once: an error in start names the robot's
    strategy key and the plugin's line, before anything runs."""
    (tmp_path / "early.py").write_text(
        "from dataclasses import dataclass\n"
        "from fleet.plugins import Strategy, register_strategy\n"
        "@register_strategy('early')\n@dataclass\nclass Early(Strategy):\n"
        "    def start(self):\n        self._x = self.ctx.anchors[5]\n")
    (tmp_path / "sc.yaml").write_text(
        f"extends: {BEAM_TOW}\nname: early\nplugins: [early.py]\n"
        "set:\n  robots.front.strategy: {kind: early}\n")
    r = fleet("check", str(tmp_path / "sc.yaml"))
    assert r.returncode == 2
    assert ("robots[1].strategy: the early strategy failed to start: IndexError: tuple index "
            "out of range (early.py:7)") in r.stderr, r.stderr
    no_traceback(r)
