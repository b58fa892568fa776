"""The run's processes forked from a preloaded template (``fleet.runtime.template``): the same
recording as processes started with ``python -m`` (``FLEET_FORK=0``) and as in process, every
child known to the supervisor and gone with it, the exit status of a child reported, the
scenario compiled once for the children, and no template left by a command that stops early."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fleet.recording import load as load_recording
from fleet.runtime import template
from fleet.runtime.bus import Endpoints, free_tcp_port
from fleet.runtime.robot_process import RobotConfig
from fleet.runtime.serving import EXIT_NO_WORLD
from fleet.scenario import load
from tests.test_distributed import (
    comm,
    procs,  # noqa: F401 - the fixture
    same_bits,
    session_pids,
    sets,
    wait_line,
)

ROOT = Path(__file__).resolve().parents[1]
THREE = str(ROOT / "scenarios" / "multi" / "three_lines.yaml")

pytestmark = pytest.mark.skipif(not template.available(), reason="no fork here")


def _parent(pid: int) -> int:
    with open(f"/proc/{pid}/stat") as f:
        return int(f.read().rsplit(")", 1)[1].split()[1])


def test_forked_and_started_processes_record_the_same_bits_as_in_process(procs,  # noqa: F811
                                                                       tmp_path):
    runs = {}
    for label, mode, fork in (("inprocess", "inprocess", "1"), ("forked", "lockstep", "1"),
                              ("started", "lockstep", "0")):
        procs.env["FLEET_FORK"] = fork
        r = procs.run("run", THREE, "--headless", "-q", "--mode", mode, "--out",
                      str(tmp_path / label), *sets(0.5))
        assert r.returncode == 0, r.stderr
        runs[label] = load_recording(tmp_path / label)
    assert runs["forked"].complete and runs["started"].complete
    same_bits(runs["forked"], runs["inprocess"])
    same_bits(runs["started"], runs["inprocess"])


@pytest.mark.parametrize("grouped", [False, True])
def test_the_world_and_controllers_are_the_templates_children_and_die_with_it(procs,  # noqa: F811
                                                                             tmp_path, grouped):
    more = ("time.controllers=grouped", "time.hosts=2") if grouped else ()
    p = procs.start("run", THREE, "--headless", "--mode", "lockstep", "--out", str(tmp_path),
                    *sets(30.0, *more))
    wait_line(p.stderr, "real time")  # running
    names = {pid: comm(pid) for pid in session_pids(p.pid)}
    tmpl = [pid for pid in names if _parent(pid) == p.pid]  # the supervisor's only child
    assert len(tmpl) == 1, names
    # the template forks the world and the controller template, which forks the controllers
    forked = {names[pid] for pid in names if _parent(pid) == tmpl[0]}
    assert forked == {"fleet world", template.LEAN_TITLE}, names
    lean = next(pid for pid in names if names[pid] == template.LEAN_TITLE)
    robots = {names[pid] for pid in names if _parent(pid) == lean}
    want = {"fleet host0", "fleet host1"} if grouped else {"robot r1", "robot r2", "robot r3"}
    assert robots == want, names
    # the world and the controllers share the world's process group, apart from the
    # supervisor's and the templates' (a Ctrl-C in the terminal is the supervisor's alone)
    world = next(pid for pid, n in names.items() if n == "fleet world")
    groups = {os.getpgid(pid) for pid, n in names.items() if n == "fleet world" or n in want}
    assert groups == {world} and os.getpgid(tmpl[0]) not in (world, os.getpgid(p.pid))
    assert os.getpgid(lean) == os.getpgid(tmpl[0])
    os.kill(tmpl[0], signal.SIGKILL)  # its children get SIGTERM (their parent-death signal)
    _, err = p.communicate(timeout=120)
    assert p.returncode != 0
    procs.assert_none_left()
    assert load_recording(tmp_path).events[-1]["kind"] == "interrupted"  # the world closed it


def _maps(pid: int) -> str:
    with open(f"/proc/{pid}/maps") as f:
        return f.read()


def _wait_joining(pid: int, timeout: float = 60.0) -> None:
    """Until process ``pid`` has opened its Zenoh session (its runtime's event descriptors:
    it has built its node and is waiting for the world); polled, there is no event for it."""
    end = time.monotonic() + timeout

    def session() -> bool:
        fds = f"/proc/{pid}/fd"
        links = []
        for fd in os.listdir(fds):
            try:
                links.append(os.readlink(f"{fds}/{fd}"))
            except FileNotFoundError:  # closed meanwhile
                pass
        return any(link == "anon_inode:[eventfd]" or link.endswith(".zenoh") for link in links)

    while not session():
        assert time.monotonic() < end, "the controller never opened its session"
        time.sleep(0.02)


@pytest.mark.parametrize("fork", ["1", "0"])
@pytest.mark.parametrize("kind", ["robot", "host"])
def test_a_controller_process_has_no_pydantic_and_no_schema(kind, fork, tmp_path):
    """A controller builds its node from the setup the supervisor compiled, a controller host
    its robots' nodes: neither pydantic (its compiled core is a shared library, seen in the
    process's memory map) nor the scenario schema is loaded in it, forked from the controller
    template or started with ``python -m``; the world, which validates the scenario, has
    pydantic (the check sees it where it is)."""
    from fleet.runtime.host_process import HostConfig, HostSetup
    from fleet.runtime.robot_process import ControllerSetup

    sc = load(THREE, ["duration=0.1", "metrics.settle_time=0.05"])
    where = Endpoints(connect=(f"tcp/127.0.0.1:{free_tcp_port()}",))
    cfg: RobotConfig | HostConfig
    if kind == "robot":
        module, title = "fleet.runtime.robot_process", "robot r1"
        cfg = RobotConfig(None, "r1", "nobody", where, 600.0,
                          setup=ControllerSetup.of(sc, "r1").to_dict())
    else:
        module, title = "fleet.runtime.host_process", "fleet host0"
        cfg = HostConfig(None, "host0", ["r1", "r2"], "nobody", where, 600.0,
                         setup=HostSetup.of(sc, ["r1", "r2"]).to_dict())
    env = template.template_env()
    if fork == "1":
        t = template.Template()
        try:
            t.start(env)
            t.compile(sc.to_dict())
            assert t.proc is not None and t.lean_pid is not None
            cfg.parent_pid = t.parent_of(module)
            assert cfg.parent_pid == t.lean_pid != t.proc.pid
            child = t.fork(module, cfg.to_json(), env, title=title, pgid=0)
            assert _parent(child.pid) == t.lean_pid
            _wait_joining(child.pid)
            mine = _maps(child.pid)
            theirs = _maps(t.proc.pid)  # the template validated the scenario: it has pydantic
            child.kill()
            assert child.wait(timeout=60) == -signal.SIGKILL
        finally:
            t.close()
    else:
        cfg.parent_pid = os.getpid()
        p = subprocess.Popen([sys.executable, "-m", module], cwd=ROOT,
                             stdin=subprocess.PIPE, stderr=subprocess.DEVNULL,
                             env={**env, "PYTHONPATH": str(ROOT)}, start_new_session=True)
        try:
            assert p.stdin is not None
            p.stdin.write(cfg.to_json().encode())
            p.stdin.close()
            _wait_joining(p.pid)
            mine = _maps(p.pid)
        finally:
            p.kill()
            p.wait(timeout=60)
        probe = subprocess.run([sys.executable, "-c", "import fleet.scenario.schema, sys; "
                                "print(open(f'/proc/{__import__(\"os\").getpid()}/maps')"
                                ".read())"], cwd=ROOT, capture_output=True, text=True,
                               env={**env, "PYTHONPATH": str(ROOT)}, check=True)
        theirs = probe.stdout
    assert "pydantic_core" in theirs
    assert "pydantic_core" not in mine
    assert "zenoh.abi3" in mine, mine
    assert "_kernel_c" in mine, mine  # the same process, past its imports


def test_a_forked_childs_name_parent_and_exit_status_are_reported():
    sc = load(THREE, ["duration=0.1", "metrics.settle_time=0.05"])
    t = template.Template()
    try:
        t.start(template.template_env())
        t.compile(sc.to_dict())
        assert t.proc is not None
        # no world to join: the controller gives up after its join timeout with its exit code
        cfg = RobotConfig(sc.to_dict(), "r1", "nobody", Endpoints(
            connect=(f"tcp/127.0.0.1:{free_tcp_port()}",)), 0.5,
            t.parent_of("fleet.runtime.robot_process"))
        child = t.fork("fleet.runtime.robot_process", cfg.to_json(), template.template_env(),
                       title="robot r1", pgid=0)
        # forked by the controller template, the template's child
        assert _parent(child.pid) == t.lean_pid and _parent(t.lean_pid) == t.proc.pid
        end = time.monotonic() + 60  # the child names itself once forked: no event to wait on
        while comm(child.pid) != "robot r1" and time.monotonic() < end:
            time.sleep(0.01)
        assert comm(child.pid) == "robot r1"
        assert child.wait(timeout=120) == EXIT_NO_WORLD
        assert child.poll() == EXIT_NO_WORLD
        cfg.join_timeout = 600.0
        slow = t.fork("fleet.runtime.robot_process", cfg.to_json(), template.template_env(),
                      title="robot r1", pgid=0)
        with pytest.raises(subprocess.TimeoutExpired):
            slow.wait(timeout=0.2)
        slow.kill()
        assert slow.wait(timeout=60) == -signal.SIGKILL
    finally:
        t.close()
    assert t.proc is not None and t.proc.poll() is not None


def test_compiled_returns_the_templates_scenario_only_for_the_same_data():
    sc = load(THREE, ["duration=0.1", "metrics.settle_time=0.05"])
    data = json.loads(json.dumps(sc.to_dict()))
    template._COMPILED[:] = [(data, sc)]
    try:
        assert template.compiled(json.loads(json.dumps(data))) is sc
        other = dict(data, duration=0.2)
        got = template.compiled(other)
        assert got is not sc and got.duration == 0.2
    finally:
        template._COMPILED.clear()


def test_a_run_whose_scenario_is_refused_leaves_no_template(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(Path(THREE).read_text() + "\nno_such_key: 1\n")
    p = subprocess.Popen([sys.executable, "-m", "fleet.cli", "run", str(bad), "--headless",
                          "--out", str(tmp_path / "out")], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 2 and "no_such_key" in err, err
    end = time.monotonic() + 20
    while session_pids(p.pid) and time.monotonic() < end:
        time.sleep(0.05)  # polling the process table: there is no event for "gone"
    assert session_pids(p.pid) == []


def test_a_controllers_fork_is_refused_once_the_controller_template_is_gone():
    """The supervisor named the controller template as a controller's parent: with that one
    gone, the template refuses the fork (the supervisor then starts the process with
    ``subprocess``) rather than fork it from itself with another parent; the world's still
    forks."""
    sc = load(THREE, ["duration=0.1", "metrics.settle_time=0.05"])
    t = template.Template()
    try:
        t.start(template.template_env())
        t.compile(sc.to_dict())
        assert t.lean_pid is not None
        os.kill(t.lean_pid, signal.SIGKILL)
        cfg = RobotConfig(sc.to_dict(), "r1", "nobody", Endpoints(
            connect=(f"tcp/127.0.0.1:{free_tcp_port()}",)), 0.5, t.lean_pid)
        end = time.monotonic() + 60
        with pytest.raises(OSError, match="controller template"):
            while time.monotonic() < end:  # until the template has seen it go (no event here)
                t.fork("fleet.runtime.robot_process", cfg.to_json(), template.template_env(),
                       title="robot r1", pgid=0).kill()
                time.sleep(0.05)
        other = t.fork("fleet.runtime.world_process", "{}", template.template_env(),
                       title="fleet world", pgid=0)
        assert _parent(other.pid) == t.proc.pid  # type: ignore[union-attr]
        other.wait(timeout=60)
    finally:
        t.close()


def test_a_setup_naming_a_kind_no_plugin_here_has_is_a_clear_error():
    """A controller's setup names its plugin strategy's class by the plugin's module (a file's
    content hash in its name): where that plugin is not loaded (its file changed since the
    supervisor validated the scenario), building the node says so instead of a traceback."""
    import pickle
    import types

    from fleet.runtime.robot_process import ControllerSetup

    mod = types.ModuleType("fleet_plugin_gone_000000000000")
    exec("class Gone:\n    pass\n", mod.__dict__)
    mod.Gone.__module__ = mod.__name__
    sys.modules[mod.__name__] = mod
    try:
        data = pickle.dumps(mod.Gone())
    finally:
        del sys.modules[mod.__name__]
    setup = ControllerSetup("r1", "wmm", "0" * 16, (), data)
    assert ControllerSetup.from_dict(setup.to_dict()) == setup
    with pytest.raises(RuntimeError, match="robot r1's setup names a kind that the plugins "
                       "loaded here do not have"):
        setup.build_node()
