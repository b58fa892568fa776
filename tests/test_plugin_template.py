"""``fleet new strategy``: the template it writes works as it is, from any folder, and does the
physics its docstring claims. Every run is a ``fleet`` subprocess (a plugin loaded here would
stay registered for the other tests), in its own process group, with a timeout."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from fleet.recording import load as load_recording
from payload.metrics import transport_metrics
from robot.sharing import grasp_matrix

ROOT = Path(__file__).resolve().parents[1]
BEAM_TOW = ROOT / "scenarios" / "transport" / "beam_tow.yaml"
NAME = "my_share"
KP, KF, PIN_K = 100.0, 0.2, 5.0e4  # the beam-tow task's gains and the pins' default stiffness


def fleet(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fleet.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          start_new_session=True)


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """A folder outside the repository with the template of ``my_share`` in it."""
    out = tmp_path_factory.mktemp("mine")
    r = fleet("new", "strategy", NAME, "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out / f"{NAME}.yaml"


def run(scenario: Path, out: Path, *sets: str) -> Path:
    args = ["run", str(scenario), "--headless", "--mode", "inprocess", "-q", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    r = fleet(*args)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    return out


def test_fleet_new_strategy_writes_the_plugin_and_a_scenario_that_names_it(tmp_path):
    r = fleet("new", "strategy", NAME, "--out", str(tmp_path / "sub"))
    assert r.returncode == 0, r.stderr
    plugin, scenario = tmp_path / "sub" / f"{NAME}.py", tmp_path / "sub" / f"{NAME}.yaml"
    assert plugin.is_file() and scenario.is_file()
    assert f'@register_strategy("{NAME}")' in plugin.read_text()
    assert "class MyShare(Strategy)" in plugin.read_text()
    data = yaml.safe_load(scenario.read_text())
    assert data["plugins"] == [f"{NAME}.py"]  # relative: the pair moves together
    assert {r["strategy"]["kind"] for r in data["robots"]} == {NAME}
    for line in (f"wrote {plugin}", f"wrote {scenario}", f"fleet check {scenario}",
                 f"fleet run {scenario} --headless", f"fleet compare {scenario}",
                 "equal_share.yaml", "docs/plugins.md"):
        assert line in r.stdout


def test_the_scenario_is_the_beam_tow_task_written_out():
    """The template's scenario runs anywhere, so it does not extend ``beam_tow.yaml``: it is
    that file's task with only the name, the words, the plugin and the strategies changed (so
    that comparing it with ``strategies/equal_share.yaml`` compares strategies, not tasks)."""
    from fleet.templates import render_strategy

    mine = yaml.safe_load(render_strategy(NAME)[1])
    base = yaml.safe_load(BEAM_TOW.read_text())
    for d in (mine, base):
        for k in ("name", "description", "plugins"):
            d.pop(k, None)
        for robot in d["robots"]:
            robot.pop("strategy")
    assert mine == base


def test_the_scenario_passes_fleet_check(template):
    r = fleet("check", str(template))
    assert r.returncode == 0, r.stderr
    assert f"ok: {template} ({NAME}: 2 robot(s)" in r.stdout


def test_a_short_in_process_run_exits_0_with_both_robots(template, tmp_path):
    out = run(template, tmp_path / "run", "duration=1", "metrics.settle_time=0.5")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["faults"] == []
    assert set(summary["robots"]) == {"rear", "front"}
    assert summary["mode"] == "inprocess"


@pytest.mark.parametrize("name", ["2share", "my-share", "my share", "../evil", "é", "x" * 65,
                                  "equal_share", "squeeze"])
def test_a_bad_or_taken_name_is_refused_with_exit_2(tmp_path, name):
    r = fleet("new", "strategy", name, "--out", str(tmp_path))
    assert r.returncode == 2
    assert r.stderr.startswith("error: ") and "Traceback" not in r.stderr
    assert repr(name) in r.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_an_existing_file_is_refused_unless_forced(tmp_path):
    assert fleet("new", "strategy", NAME, "--out", str(tmp_path)).returncode == 0
    plugin = tmp_path / f"{NAME}.py"
    plugin.write_text("# my edits\n")
    r = fleet("new", "strategy", NAME, "--out", str(tmp_path))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"error: {plugin} exists already" in r.stderr and "--force" in r.stderr
    assert plugin.read_text() == "# my edits\n"  # left alone
    (tmp_path / f"{NAME}.yaml").unlink()  # one of the two in the way is enough
    r = fleet("new", "strategy", NAME, "--out", str(tmp_path))
    assert r.returncode == 2 and not (tmp_path / f"{NAME}.yaml").exists()
    r = fleet("new", "strategy", NAME, "--out", str(tmp_path), "--force")
    assert r.returncode == 0, r.stderr
    assert "@register_strategy" in plugin.read_text()


def test_the_default_folder_is_the_current_one(tmp_path):
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "new", "strategy", NAME],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60,
                       start_new_session=True, env=_env_with_repo())
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{NAME}.py", f"{NAME}.yaml"]
    assert f"fleet check {NAME}.yaml" in r.stdout


def _env_with_repo() -> dict[str, str]:
    import os

    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def test_at_scale_1_without_squeeze_it_is_equal_share_bit_for_bit(template, tmp_path):
    """The template's share is ``equal_share``'s: the same references, hence the same run, on
    a plan that turns the beam (so the frames and the torque column of ``G+`` count);
    ``scale`` scales the feedforward (by a power of two: exactly)."""
    sets = ("duration=1.5", "metrics.settle_time=0.5", "plan.angular_velocity=0.2")
    mine = load_recording(run(template, tmp_path / "mine", *sets, "robots.*.strategy.squeeze=0"))
    equal = load_recording(run(template, tmp_path / "equal", *sets,
                               "robots.*.strategy.kind=equal_share"))
    half = load_recording(run(template, tmp_path / "half", *sets, "robots.*.strategy.squeeze=0",
                              "robots.*.strategy.scale=0.5"))
    for name in ("rear", "front"):
        a, b = mine.robots[name], equal.robots[name]
        assert np.abs(b.F_des).max(axis=0).min() > 0.5  # a share to feed forward, both axes
        for field in ("F_des", "ee_des", "q", "tau", "F_meas"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
        np.testing.assert_array_equal(half.robots[name].F_des, 0.5 * b.F_des)


@pytest.mark.parametrize("kf_scale", [1.0, 0.5])
def test_the_squeeze_is_its_setpoint_less_what_the_pins_compliance_takes(template, tmp_path,
                                                                        kf_scale):
    """The commanded forces' internal part is the setpoint (what ``internal_setpoint`` gives
    the report); the pins' internal force settles at it less what each end-effector yields,
    a ``k_p / k_f`` spring in series with its pin: ``S / (1 + k_p / (k_f k))`` (1 % low at
    ``kf_scale`` 1, 2 % at 0.5: so the strategy's ``gains`` acts)."""
    squeeze = 10.0
    rec = load_recording(run(template, tmp_path / "run", "duration=4", "metrics.settle_time=3",
                             f"robots.*.strategy.squeeze={squeeze}", "robots.*.strategy.ramp=2",
                             f"robots.*.strategy.kf_scale={kf_scale}"))
    tm = transport_metrics(rec)
    pay = rec.tracks["payload"]
    rel = pay.anchors.reshape(len(pay.t), 2, 2) - pay.com[:, None, :]
    G = grasp_matrix(rel)
    fd = np.stack([rec.robots[n].F_des for n in tm.names], axis=1).reshape(-1, 4)
    commanded = fd - np.einsum("nij,nj->ni", np.linalg.pinv(G) @ G, fd)
    u = np.clip(tm.t / 2.0, 0.0, 1.0)
    np.testing.assert_allclose(np.linalg.norm(commanded, axis=1),
                               squeeze * (3 * u**2 - 2 * u**3), rtol=1e-6, atol=1e-9)
    steady = tm.t > 3.0
    want = squeeze / (1 + KP / (kf_scale * KF * PIN_K))
    np.testing.assert_allclose(tm.internal_norm[steady], want, rtol=2e-3)
    # a squeeze: the rear robot pushes forward (+x) on the beam, the front one back
    assert (tm.internal[steady, 0, 0] > 0).all() and (tm.internal[steady, 1, 0] < 0).all()


def test_the_template_is_lint_clean_and_typed(tmp_path):
    """What a user starts from passes ruff and mypy --strict (where they are installed)."""
    from fleet.templates import render_strategy

    path = tmp_path / f"{NAME}.py"
    path.write_text(render_strategy(NAME)[0])
    ran = False
    if shutil.which("ruff"):
        r = subprocess.run(["ruff", "check", "--isolated", "--select", "E,F,W,I,B,UP",
                            "--line-length", "100", str(path)], capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 0, r.stdout
        ran = True
    try:
        import mypy  # noqa: F401
    except ImportError:
        pass
    else:
        r = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental",
                            "--follow-imports=silent", str(path)], cwd=ROOT,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stdout
        ran = True
    if not ran:
        pytest.skip("neither ruff nor mypy is installed")
