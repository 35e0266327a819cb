"""tools/reproduce.py on short runs: every preset set in the table, each set's claim check ranked
from the table's numbers, and those numbers recomputed from the saved time series."""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CASE = "paper-exp-step"  # BSMC, FBSMC and AFBSMC; `scenario` (paper-exp) and `hydroarm` differ here
WINDOW_T0 = 0.1  # [s]


def _tool():
    spec = importlib.util.spec_from_file_location("reproduce_tool", ROOT / "tools" / "reproduce.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


tool = _tool()


@pytest.fixture(scope="module")
def doc(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    rc = tool.main(["--cases", CASE, "--presets", "scenario,tuned", "--duration", "0.3",
                    "--window", f"{WINDOW_T0}:", "--out", str(out), "--no-figures", "--jobs", "1"])
    assert rc == 0
    return out, (out / "reproduction.md").read_text()


def _table_after(text: str, heading: str) -> list[list[str]]:
    """The rows (cells) of the first Markdown table after the line ``heading``."""
    lines = text.splitlines()
    i = lines.index(heading)
    while not lines[i].startswith("|"):
        i += 1
    rows = []
    while i < len(lines) and lines[i].startswith("|"):
        rows.append([c.strip() for c in lines[i].strip("|").split("|")])
        i += 1
    return rows[2:]  # header and rule


def _comparison(text):
    """(set, controller) → (preset, window RMSE, whole-run RMSE, status) from the comparison table."""
    return {(r[1], r[0]): (r[2].strip("`"), float(r[3]), float(r[5]), r[9])
            for r in _table_after(text, "### Every preset set")}


def _rmse_deg(run: Path, t0: float = 0.0) -> float:
    """The RMSE of e = q − q_d over t ≥ t0 from the run's saved series, independently of metrics.py."""
    z = np.load(run / "result.npz")
    e = (z["q"] - z["q_d"])[z["t"] >= t0 - 1e-12]
    return math.degrees(math.sqrt(np.sum(e * e) / e.size))


def test_table_has_both_preset_sets_and_their_numbers_come_from_the_runs(doc):
    out, text = doc
    table = _comparison(text)
    assert {s for s, _ in table} == {"scenario", "tuned"}
    assert {c for _, c in table} == set(tool.CASES[CASE])
    for (set_name, ctrl), (preset, win, whole, status) in table.items():
        assert status == "completed"
        run = tool.run_dir(out, CASE, ctrl, "paper-exp" if set_name == "scenario"
                           else str(tool.TUNED / f"{ctrl}-robust.toml"))
        assert preset == ("paper-exp" if set_name == "scenario" else f"{ctrl}-robust.toml")
        from hydroarm.sim import load_result

        assert Path(load_result(run).scenario.controller.preset).name == preset
        assert win == pytest.approx(_rmse_deg(run, WINDOW_T0), abs=6e-4)
        assert whole == pytest.approx(_rmse_deg(run), abs=6e-4)
    # the tuned gains are not the scenario's: every controller's error differs between the sets
    for ctrl in tool.CASES[CASE]:
        assert table[("tuned", ctrl)][1] != table[("scenario", ctrl)][1]


def test_claim_check_rows_rank_the_tables_numbers(doc):
    _, text = doc
    table = _comparison(text)
    rows = _table_after(text, "**Claim check.**")
    seen = set()
    for set_name, basis, order_text, holds in rows:
        seen.add((set_name, basis))
        ranked = re.findall(r"(\w+) \(([-\d.]+)°\)", order_text)
        assert [c for c, _ in ranked] and len(ranked) == len(tool.CASES[CASE])
        col = {"window RMSE": 1, "whole-run RMSE": 2}[basis]
        for ctrl, value in ranked:  # the ranked values are the table's
            assert float(value) == pytest.approx(table[(set_name, ctrl)][col], abs=1e-9)
        values = [table[(set_name, c)][col] for c, _ in ranked]
        assert values == sorted(values)  # ranked smallest first
        expected = [c for c in tool.PAPER_ORDER if c in tool.CASES[CASE]]
        assert holds == ("yes" if [c for c, _ in ranked] == expected else "**no**")
    # a 0.3 s run holds no payload change, so no peak row; both RMSE bases for both sets
    assert seen == {(s, b) for s in ("scenario", "tuned") for b in ("window RMSE", "whole-run RMSE")}
    # the summary's yes/no per set is the window row's
    summary = {r[0]: r[1:] for r in _table_after(text, "## Summary")}
    win = {s: h for s, b, _, h in rows if b == "window RMSE"}
    assert [c.split(" ")[0] for c in summary[CASE]] == [win["scenario"], win["tuned"]]


def test_preset_sets_that_agree_share_their_runs():
    sim = tool.group_sets(["scenario", "hydroarm", "tuned"], "paper-sim-sine", "hydroarm")
    assert [label for label, _ in sim] == ["scenario = hydroarm", "tuned"]
    assert set(sim[0][1]) == {"bsmc", "fbsmc", "afbsmc", "pid"}
    assert set(sim[1][1]) == {"bsmc", "fbsmc", "afbsmc"}  # PID has no tuned preset
    exp = tool.group_sets(["scenario", "hydroarm", "tuned"], "paper-exp-step", "paper-exp")
    assert [label for label, _ in exp] == ["scenario", "hydroarm", "tuned"]


@pytest.mark.parametrize("argv", [["--presets", "scenario,bogus"], ["--presets", "tuned,tuned"],
                                  ["--cases", "paper-sim-nope"], ["--duration", "-1"],
                                  ["--set", "controller.preset=nope", "--cases", CASE]])
def test_bad_input_is_one_line_and_exit_2(argv, capsys, tmp_path):
    assert tool.main([*argv, "--out", str(tmp_path), "--jobs", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("reproduce: ")


def test_reuse_rewrites_the_doc_from_the_same_runs_only(doc, capsys, tmp_path):
    out, text = doc
    capsys.readouterr()
    args = ["--cases", CASE, "--presets", "scenario,tuned", "--duration", "0.3", "--out", str(out),
            "--no-figures", "--jobs", "1", "--reuse"]
    assert tool.main([*args, "--window", f"{WINDOW_T0}:"]) == 0
    printed = capsys.readouterr().out
    assert "6 of 6 runs reused" in printed and " done" not in printed
    assert _comparison((out / "reproduction.md").read_text()) == _comparison(text)
    # another window is another scenario: every run is simulated again
    assert tool.main([*args, "--window", "0.2:"]) == 0
    printed = capsys.readouterr().out
    assert "reused" not in printed and printed.count(" done") == 6
