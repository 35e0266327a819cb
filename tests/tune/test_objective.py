"""The objective and the case order, against computations written out here: the statistic over
cases with its penalties, the lower bound that justifies stopping a worst-case trial early, the
mapping of search parameters to gains, and the hardest-first order of the cases."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from hydroarm.tune.search import case_order, case_score, objective_value
from hydroarm.tune.spec import GainParam, Objective


def random_scores(rng, n):
    return [{"metric": float(rng.uniform(0.05, 5.0)), "diverged": bool(rng.random() < 0.2),
             "saturation": float(rng.uniform(0.0, 0.3)), "chattering": float(rng.uniform(0.0, 800.0))}
            for _ in range(n)]


def quantile_by_hand(values, q):
    # numpy's default ("linear"): position q (n - 1) between the sorted values
    v = sorted(values)
    pos = q * (len(v) - 1)
    lo, hi = math.floor(pos), math.ceil(pos)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


@pytest.mark.parametrize("stat", ["max", "mean", "quantile"])
def test_objective_is_statistic_plus_weighted_penalties(rng, stat):
    for _ in range(50):
        n = int(rng.integers(1, 12))
        scores = random_scores(rng, n)
        obj = Objective(statistic=stat, quantile=float(rng.uniform(0.5, 1.0)), divergence=float(rng.uniform(0, 200)),
                        saturation=float(rng.uniform(0, 20)), chattering=float(rng.uniform(0, 0.01)))
        metrics = [s["metric"] for s in scores]
        expect = {"max": max(metrics), "mean": sum(metrics) / n,
                  "quantile": quantile_by_hand(metrics, obj.quantile)}[stat]
        expect += obj.divergence * sum(s["diverged"] for s in scores) / n
        expect += obj.saturation * sum(s["saturation"] for s in scores) / n
        expect += obj.chattering * sum(s["chattering"] for s in scores) / n
        got = objective_value(scores, obj)
        assert got["value"] == pytest.approx(expect, rel=1e-12)
        assert got["value"] == pytest.approx(got["stat"] + got["diverged_pen"] + got["saturation_pen"]
                                             + got["chattering_pen"], rel=1e-12)


def test_worst_case_of_the_cases_run_bounds_the_final_objective(rng):
    # why a worst-case trial may stop once its worst case so far exceeds the best objective
    obj = Objective(statistic="max", divergence=100.0, saturation=10.0, chattering=0.001)
    for _ in range(200):
        scores = random_scores(rng, int(rng.integers(2, 12)))
        final = objective_value(scores, obj)["value"]
        for k in range(1, len(scores)):
            assert objective_value(scores[:k], obj)["stat"] <= final


def test_case_score_reads_the_study_row():
    obj = Objective(diverged_value=77.0)
    row = {"status": "completed", "window_rmse_overall_deg": 0.42, "saturation_fraction_1": 0.1,
           "saturation_fraction_2": 0.3, "saturation_fraction_3": 0.0, "chattering_V_per_s_1": 10.0,
           "chattering_V_per_s_2": 40.0, "chattering_V_per_s_3": 100.0}
    s = case_score(row, obj)
    assert s == {"metric": 0.42, "diverged": False, "saturation": 0.3, "chattering": 50.0}
    s = case_score({**row, "status": "diverged"}, obj)
    assert s["metric"] == 77.0 and s["diverged"]


def fake_tune(params: dict, base="hydroarm"):
    from hydroarm.tune.spec import Tune, TuneFile

    tf = TuneFile(name="x", controller="afbsmc", study="s", base=base)
    return Tune(tf, None, "", params, None, 1e-3)


def test_parameters_map_to_gains_by_joint_and_scale(rng):
    from hydroarm.control import Gains

    base = Gains.preset("hydroarm").to_dict()
    tune = fake_tune({"K2": GainParam(low=10, high=1e4, log=True, per_joint=True, joints=(1, 3)),
                      "eta2": GainParam(low=0.1, high=10, log=True, scale=True),
                      "phi2": GainParam(low=0.1, high=10, scale=True, per_joint=True, joints=(2, 3)),
                      "lambda": GainParam(low=10, high=90, joints=(1, 2)),
                      "alpha": GainParam(low=1, high=100)})
    for _ in range(20):
        v = {"K2_1": rng.uniform(10, 1e4), "K2_3": rng.uniform(10, 1e4), "eta2": rng.uniform(0.1, 10),
             "phi2_2": rng.uniform(0.1, 10), "phi2_3": rng.uniform(0.1, 10), "lambda": rng.uniform(10, 90),
             "alpha": rng.uniform(1, 100)}
        g = tune.gains_of(v)
        assert g["K2"] == pytest.approx([v["K2_1"], base["K2"][1], v["K2_3"]])
        assert g["eta2"] == pytest.approx([b * v["eta2"] for b in base["eta2"]])
        phi2 = base["phi2"]
        assert g["phi2"] == pytest.approx([phi2[0], phi2[1] * v["phi2_2"], phi2[2] * v["phi2_3"]])
        assert g["lambda"] == pytest.approx([v["lambda"], v["lambda"], base["lambda"][2]])
        assert g["alpha"] == pytest.approx(v["alpha"])
        Gains.preset("hydroarm", g)  # valid gains
    # trial 0: the base preset's own values
    g0 = tune.gains_of(tune.base_values())
    for k, val in g0.items():
        assert val == pytest.approx(base[k])


def test_cases_run_hardest_first_by_past_trials():
    cases = [SimpleNamespace(case_id=c, index=i) for i, c in enumerate("abcd")]
    tune = SimpleNamespace(study=SimpleNamespace(cases=cases))
    s = lambda m, d=False: {"metric": m, "diverged": d}  # noqa: E731
    past = [SimpleNamespace(user_attrs={"cases": {"a": s(1.0), "b": s(4.0), "c": s(2.0), "d": s(90.0, True)}}),
            SimpleNamespace(user_attrs={"cases": {"a": s(3.0), "b": s(1.0)}}),  # stopped after two cases
            SimpleNamespace(user_attrs={})]                                       # pruned before any run
    # d: one divergence; then the mean of metric / the trial's worst: a (1/90 + 3/3)/2, b (4/90 + 1/3)/2, c 2/90
    rel = {"a": np.mean([1 / 90, 1.0]), "b": np.mean([4 / 90, 1 / 3]), "c": 2 / 90}
    expect = ["d"] + sorted("abc", key=lambda c: -rel[c])
    assert [c.case_id for c in case_order(tune, past)] == expect
    assert [c.case_id for c in case_order(tune, [])] == list("abcd")  # no history: the study's order
