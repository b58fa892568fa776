"""Ctrl-C at any moment of a ``fleet run``: while the command imports its modules, while it
loads the scenario, while the world and the controllers start, while it runs: it ends with
``interrupted``, exit 130 and no traceback, and leaves no process behind. The command is
started with SIGINT at its default disposition (whatever the test runner inherited: under a
background job of a non-interactive shell it is ignored) and the signal goes to its whole
process group, as a terminal's Ctrl-C does. A signal that comes after the interpreter has taken
its handler down at the very end ends the process by the signal itself (the shell's exit status
130 too), never with a traceback either; one in the interpreter's own first 50 ms or so (its
site module, before any of fleet runs) is Python's, and not tried here."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.test_distributed import session_pids

ROOT = Path(__file__).resolve().parents[1]
TEST1 = str(ROOT / "scenarios" / "paper" / "test1.yaml")
ENTRY = "import sys; from fleet._entry import main; sys.exit(main())"


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("mode", ["inprocess", "lockstep"])
@pytest.mark.parametrize("after", [0.2, 0.5, 1.0, 2.5])
def test_ctrl_c_at_any_moment_is_a_clean_exit_130(tmp_path, mode, after):
    p = subprocess.Popen(
        [sys.executable, "-c", ENTRY, "run", TEST1, "--headless", "-q", "--mode", mode,
         "--out", str(tmp_path / "run"), "--set", "duration=300", "--set", "time.deadline=30"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True, preexec_fn=_default_sigint)
    try:
        time.sleep(after)
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode in (130, -signal.SIGINT), err
    assert "Traceback" not in err and "internal error" not in err, err
    if p.returncode == 130:
        assert "interrupted" in err
    deadline = time.monotonic() + 20
    while session_pids(p.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert session_pids(p.pid) == []


def test_a_ctrl_c_that_pydantic_wraps_while_it_builds_the_schema_is_an_interrupt(
        monkeypatch, capsys):
    """A Ctrl-C that lands while pydantic-core builds a model's serializer comes out of the
    import as its SchemaError naming the KeyboardInterrupt (seen once in the test above, exit
    1 with a traceback): the command says ``interrupted``, exit 130. Any other error of the
    import is not taken for one."""
    import builtins

    from fleet.cli import main

    class SchemaError(Exception):  # pydantic_core's, by name (it cannot be made from Python)
        pass

    real = builtins.__import__
    said = {"message": ""}

    def importing(name, *args, **kwargs):
        if name == "fleet.scenario":
            raise SchemaError(said["message"])
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", importing)
    said["message"] = ("Error building `model` serializer:\n  SchemaError: Error building "
                       "`literal` serializer:\n  KeyboardInterrupt: ")
    assert main(["check", TEST1, "-q"]) == 130
    assert capsys.readouterr().err == "interrupted\n"
    said["message"] = "Error building `model` serializer: something else"
    with pytest.raises(SchemaError, match="something else"):
        main(["check", TEST1, "-q"])


def test_the_suite_starts_its_children_with_sigint_at_its_default():
    """Whatever disposition the test runner inherited (tests/conftest.py): a child started
    plainly has SIGINT neither ignored nor blocked (/proc/PID/status, bit 2 of SigIgn and
    SigBlk)."""
    p = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"],
                         stdin=subprocess.PIPE, text=True)
    try:
        status = Path(f"/proc/{p.pid}/status").read_text()
    finally:
        p.communicate("")
    masks = {k: int(v, 16) for k, v in (line.split(":\t") for line in status.splitlines()
                                        if line.startswith(("SigIgn", "SigBlk")))}
    bit = 1 << (signal.SIGINT - 1)
    assert not masks["SigIgn"] & bit and not masks["SigBlk"] & bit, masks
