"""The ``fleet`` command's conventions: ``--version``, no abbreviated options, ``-q`` on every
command, shell completion that bash itself runs, a JSON Schema of sweep files that a reference
validator applies, ``fleet sweep report`` told apart from a sweep file named ``report``, one
progress display, a clear line when another package shadows ``robot``, and a sweep from a
script without a main guard that says what to do."""

from __future__ import annotations

import argparse
import io
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

import fleet
from fleet.cli import build_parser, main
from fleet.scenario import ScenarioError, load

ROOT = Path(__file__).resolve().parents[1]
GRASP = ROOT / "docs" / "studies" / "grasp.yaml"
BEAM = ROOT / "scenarios" / "transport" / "beam_line.yaml"
EQUAL = ROOT / "scenarios" / "transport" / "strategies" / "equal_share.yaml"


def run_fleet(*args: str, cwd: Path = ROOT, env: dict[str, str] | None = None,
              timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fleet", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, start_new_session=True, env=env)


def commands() -> dict[str, argparse.ArgumentParser]:
    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_version_prints_the_package_version():
    r = run_fleet("--version")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"fleet {fleet.__version__}"
    # a version pip accepts (PEP 440), the one pyproject.toml gives the distribution
    assert re.fullmatch(r"\d+(\.\d+)*((a|b|rc)\d+)?(\.post\d+)?(\.dev\d+)?", fleet.__version__)
    toml = (ROOT / "pyproject.toml").read_text()
    assert 'version = { attr = "fleet.__version__" }' in toml and '"version"' in toml


def _matches(parser: argparse.ArgumentParser, text: str) -> bool:
    """Whether ``parser`` takes ``text`` for one of its options (argparse's own lookup)."""
    found = parser._parse_optional(text)
    if isinstance(found, list):  # Python 3.12: a list of candidates
        found = found[0] if len(found) == 1 else None
    return found is not None and found[0] is not None


def test_an_abbreviated_option_is_refused_on_every_command(capsys):
    top = build_parser()
    assert _matches(top, "--version") and not _matches(top, "--vers")
    for name, parser in commands().items():
        longs = [s for a in parser._actions for s in a.option_strings
                 if s.startswith("--") and len(s) > 4]
        assert longs, name
        for opt in longs:
            assert _matches(parser, opt), (name, opt)
            assert not _matches(parser, opt[:-1]), (name, opt)
    # --headles is not --headless: exit 2 before anything runs
    assert main(["run", str(BEAM), "--headles", "--out", "/nonexistent/never"]) == 2
    assert "unrecognized arguments: --headles" in capsys.readouterr().err


def test_every_command_takes_q():
    for name, parser in commands().items():
        assert any(a.option_strings == ["-q", "--quiet"] for a in parser._actions), name


def test_check_q_prints_nothing_for_a_valid_file_and_the_error_for_a_bad_one(tmp_path,
                                                                            capsys):
    assert main(["check", str(BEAM)]) == 0
    assert capsys.readouterr().out.startswith(f"ok: {BEAM}")
    assert main(["check", "-q", str(BEAM)]) == 0
    assert capsys.readouterr().out == ""
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"extends: {BEAM}\nduration: -1\n")
    assert main(["check", "-q", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "duration" in err


def test_scenario_error_is_a_value_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"extends: {BEAM}\nduration: -1\n")
    with pytest.raises(ValueError) as e:
        load(bad)
    assert isinstance(e.value, ScenarioError) and "duration" in str(e.value)


def complete(script: str, words: list[str], tmp_path: Path) -> list[str]:
    """What bash offers for the last of ``words`` with the completion ``script`` loaded."""
    words_sh = " ".join(f"'{w}'" for w in words)
    prog = (f"{script}\nCOMP_WORDS=({words_sh}); COMP_CWORD={len(words) - 1}\n"
            "_fleet_complete\nprintf '%s\\n' \"${COMPREPLY[@]}\"\n")
    r = subprocess.run(["bash", "--norc", "--noprofile", "-c", prog], cwd=tmp_path,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return [w for w in r.stdout.splitlines() if w]


@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_bash_completion_offers_commands_options_and_choices(tmp_path, capsys):
    assert main(["completion", "bash"]) == 0
    script = capsys.readouterr().out
    cmds = set(commands())
    assert set(complete(script, ["fleet", ""], tmp_path)) == cmds
    assert complete(script, ["fleet", "sw"], tmp_path) == ["sweep"]
    assert set(complete(script, ["fleet", "run", "--he"], tmp_path)) == {"--headless",
                                                                         "--help"}
    assert set(complete(script, ["fleet", "run", "x.yaml", "--mode", ""], tmp_path)) == {
        "inprocess", "lockstep", "realtime"}
    assert complete(script, ["fleet", "completion", "z"], tmp_path) == ["zsh"]
    assert complete(script, ["fleet", "--ver"], tmp_path) == ["--version"]
    (tmp_path / "beam.yaml").write_text("")
    assert complete(script, ["fleet", "check", "be"], tmp_path) == ["beam.yaml"]
    # every option of every command is offered after it
    for name, parser in commands().items():
        opts = {s for a in parser._actions for s in a.option_strings}
        assert set(complete(script, ["fleet", name, "-"], tmp_path)) == opts, name


def test_zsh_completion_runs_the_same_function_through_bashcompinit(capsys):
    assert main(["completion", "zsh"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("#compdef fleet\nautoload -U +X bashcompinit && bashcompinit\n")
    if shutil.which("zsh"):
        r = subprocess.run(["zsh", "-f", "-c", text + "\nwhence -w _fleet_complete"],
                           capture_output=True, text=True, timeout=60)
        assert "function" in r.stdout, r.stderr


def test_the_sweep_schema_accepts_the_documented_study_and_refuses_unknown_keys(tmp_path,
                                                                                 capsys):
    jsonschema = pytest.importorskip("jsonschema")
    out = tmp_path / "sweep.schema.json"
    assert main(["schema", "--sweep", "--out", str(out)]) == 0
    import json

    schema = json.loads(out.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    from fleet.study.spec import SweepSpec

    assert set(schema["properties"]) == set(SweepSpec.model_fields)
    assert all(p.get("description") for p in schema["properties"].values())
    for f in (GRASP, ROOT / "docs" / "studies" / "decentralized.yaml"):
        jsonschema.validate(yaml.safe_load(f.read_text()), schema)
    data = yaml.safe_load(GRASP.read_text())
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**data, "seedz": 3}, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**data, "seeds": 0}, schema)
    # not the scenario schema
    assert main(["schema"]) == 0
    assert "robots" in json.loads(capsys.readouterr().out)["properties"]


def test_sweep_report_is_the_report_and_a_sweep_file_named_report_is_dot_slash_report(
        tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "report").write_text("name: [not, a, name]\n")
    assert main(["sweep", "report"]) == 2
    assert "give it as ./report" in capsys.readouterr().err
    assert main(["sweep", "./report", "--out", str(tmp_path / "o")]) == 2  # the file, read
    err = capsys.readouterr().err
    assert "report" in err and "name" in err and "sweep folder" not in err


def test_a_piped_run_progress_is_a_line_per_tenth_and_a_terminal_gets_a_bar():
    from fleet.sim.progress import RunProgress

    pipe = io.StringIO()
    bar = RunProgress(2.0, "beam", stream=pipe)
    for k in range(1, 2001):
        bar.update(k * 1e-3)
    bar.close(2.0)
    lines = pipe.getvalue().splitlines()
    assert len(lines) == 10
    assert [int(re.search(r"(\d+)%", line).group(1)) for line in lines] == list(
        range(10, 101, 10))
    assert lines[-1].startswith("beam: 100%") and "2.000/2.000 s sim" in lines[-1]
    assert all("x real time" in line for line in lines)

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty = Tty()
    bar = RunProgress(1.0, "beam", stream=tty, rate=1e9)
    for k in range(1, 11):
        bar.update(k / 10)
    bar.close(1.0)
    text = tty.getvalue()
    assert text.count("\r") >= 10 and text.endswith("\n")
    assert "beam: 100%" in text.split("\r")[-1]


def test_a_sweep_progress_is_a_line_per_run_when_piped():
    from fleet.study.sweep import SweepProgress

    pipe = io.StringIO()
    bar = SweepProgress("grasp", 5, 2, stream=pipe)
    bar.add({"status": "ok"})
    bar.add({"status": "error"})
    bar.add({"status": "ok"})
    bar.close()
    lines = pipe.getvalue().splitlines()
    assert [re.search(r"(\d+)/5", line).group(1) for line in lines] == ["3", "4", "5"]
    assert "2 done before, 1 failed" in lines[-1]


def test_another_package_named_robot_is_one_line_not_a_traceback(tmp_path):
    fake = tmp_path / "site" / "robot"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("# another project's package named robot\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path / "site"), str(ROOT)])}
    r = run_fleet("check", str(BEAM), cwd=tmp_path, env=env)
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: the package 'robot'")
    assert str(fake) in lines[0] and "virtual environment" in lines[0]
    env["PYTHONPATH"] = str(ROOT)  # without it: fleet's own
    r = run_fleet("check", str(BEAM), cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr


def test_a_sweep_from_a_script_without_a_main_guard_says_how_to_guard_it(tmp_path):
    (tmp_path / "s.yaml").write_text(textwrap.dedent(f"""\
        name: unguarded
        scenarios: [{EQUAL}]
        set: [duration=0.3, metrics.settle_time=0.1]
        grid: {{robots.*.strategy.kind: [equal_share, motion]}}
        """))
    call = 'table = fleet.sweep("s.yaml", out="out", jobs=1)\nprint(len(table), "rows")\n'
    (tmp_path / "unguarded.py").write_text("import fleet\n" + call)
    (tmp_path / "guarded.py").write_text("import fleet\n\nif __name__ == '__main__':\n"
                                         + textwrap.indent(call, "    "))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "unguarded.py"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300, env=env, start_new_session=True)
    assert r.returncode != 0
    assert "if __name__ == \"__main__\":" in r.stderr.splitlines()[-1]
    assert "BrokenProcessPool" not in r.stderr
    r = subprocess.run([sys.executable, "guarded.py"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300, env=env, start_new_session=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "2 rows"
