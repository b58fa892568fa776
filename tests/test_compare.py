"""``fleet compare``: the same task under two strategies, tabulated."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fleet.cli import main
from fleet.output.compare import compare, format_table

ROOT = Path(__file__).resolve().parents[1]
STRAT = ROOT / "scenarios" / "transport" / "strategies"


def test_compare_tabulates_strategies(tmp_path):
    files = [STRAT / "motion.yaml", STRAT / "equal_share.yaml"]
    short = ["duration=2.5", "metrics.settle_time=1.5",
             "robots.0.anchor=[-0.71,0.0]", "robots.0.anchor_belief=[-0.70,0.0]"]
    rows = compare(files, tmp_path, short)
    assert [r["scenario"] for r in rows] == ["strategy-motion", "strategy-equal_share"]
    motion, equal = rows
    assert motion["internal_force_rms_settled"] > 20 * equal["internal_force_rms_settled"] > 0
    assert sum(equal["load_share_mean_settled"]) == pytest.approx(1.0)
    # the table's numbers are the summary's, by the same names
    summary = json.loads((Path(equal["run"]) / "summary.json").read_text())
    assert equal["internal_force_rms_settled"] == summary["internal_force_rms_settled"]
    assert equal["position_error_max"] == summary["payload"]["position_error_max"]
    table = format_table(rows)
    assert table.count("\n") == 3 and "strategy-motion (rear / front)" in table


def test_compare_refuses_single_robot_scenarios(tmp_path, capsys):
    with pytest.raises(ValueError, match="transport scenarios"):
        compare([ROOT / "scenarios" / "paper" / "test1.yaml"], tmp_path)
    assert main(["compare", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml" in capsys.readouterr().err
