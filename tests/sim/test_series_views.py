"""A run's series are views of its log rows (hydroarm.sim.step.Layout.series), not copies: each
must hold exactly the columns of its name, no two may share an element, and everything that
reads a result (metrics, the npz / csv / mat files, pickling as a study's workers do) must see
the same values as from contiguous copies."""

from __future__ import annotations

import json
import pickle

import numpy as np

from hydroarm.sim import load_scenario, simulate
from hydroarm.sim.result import load_result
from hydroarm.sim.step import SIM_COLUMNS, Layout


def test_views_hold_their_columns_and_share_no_element(rng):
    lay = Layout(SIM_COLUMNS)
    rows = rng.normal(size=(37, lay.width))
    views = lay.series(rows, 29)
    copies = lay.series(rows, 29, copy=True)
    assert views.keys() == copies.keys()
    for name, v in views.items():
        assert np.shares_memory(v, rows) and not np.shares_memory(copies[name], rows)
        np.testing.assert_array_equal(v, rows[:29, lay[name]])
        np.testing.assert_array_equal(v, copies[name])
    for name, v in views.items():  # writing one series leaves every other unchanged
        v[...] = -1.0
        for other, w in views.items():
            if other != name:
                assert not np.shares_memory(v, w)
        v[...] = copies[name]
    for name, v in views.items():
        np.testing.assert_array_equal(v, copies[name])


def test_a_result_over_views_reads_saves_and_pickles_like_copies(tmp_path):
    res = simulate(load_scenario("paper-sim-sine", {"duration": 0.2, "controller.name": "afbsmc"}),
                   progress=False)
    assert res.series["q"].base is not None and np.shares_memory(res.series["q"].base, res.series["p"])
    copied = type(res)({k: np.array(v) for k, v in res.series.items()}, res.scenario_toml, res.status,
                       res.message, res.meta)
    got, want = res.metrics(window=[0.02]), copied.metrics(window=[0.02])
    assert got["window"]["samples"] > 100
    assert json.dumps(got, sort_keys=True) == json.dumps(want, sort_keys=True)
    back = pickle.loads(pickle.dumps(res))
    res.save(tmp_path / "r", csv=True, mat=True)
    loaded = load_result(tmp_path / "r")
    for name, v in copied.series.items():
        np.testing.assert_array_equal(back.series[name], v)
        np.testing.assert_array_equal(loaded.series[name], v)
    assert (tmp_path / "r" / "result.csv").read_text().count("\n") == len(res) + 1
    assert (tmp_path / "r" / "result.mat").stat().st_size > 0
