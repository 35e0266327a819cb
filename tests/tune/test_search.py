"""The search: a small tune runs on 2 cores, resumes from its storage without redoing trials, draws
the same trials for the same seed with one worker (and with two, or on Ray: the outcome does not
depend on the pool), a resumed search equals an uninterrupted one, a diverged case prunes its
trial, and the report's nominal figures match direct runs."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

optuna = pytest.importorskip("optuna", reason="hydroarm tune needs Optuna (the tune/test extras)")

from hydroarm.tune import load_tune, run_tune  # noqa: E402
from hydroarm.tune.search import open_study  # noqa: E402
from hydroarm.tune.spec import with_trials  # noqa: E402

STUDY = """
name = "tiny"
scenarios = ["paper-sim-sine"]
controllers = ["afbsmc"]
seed = 3
[set]
duration = 0.5
"initial.start" = "reference"
"payload.times" = [0.0, 0.25]
"payload.masses" = [5.0, 30.0]
"metrics.window" = [0.1]
[[design]]
grid = { "plant.flow_gain_scale" = [0.6, 1.45], "plant.bulk_modulus_scale" = [1.3] }
[[design]]
grid = { "plant.flow_gain_scale" = [1.2], "plant.bulk_modulus_scale" = [0.55], "payload.masses" = [[0.0, 0.0]] }
"""

TUNE = """
name = "tiny"
controller = "afbsmc"
study = "study.toml"
trials = {trials}
seed = {seed}
startup_trials = 3
[objective]
saturation = 5.0
chattering = 0.001
[gains.K2]
low = 100.0
high = 1500.0
log = true
per_joint = true
joints = [1, 3]
[gains.lambda]
low = 0.5
high = 1.5
scale = true
[gains.eta2]
low = 0.3
high = 3.0
log = true
scale = true
"""


def write_tune(folder: Path, trials: int = 4, seed: int = 5) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "study.toml").write_text(STUDY)
    p = folder / "tune.toml"
    p.write_text(TUNE.format(trials=trials, seed=seed))
    return p


def trials_of(out: Path, tune):
    st = open_study(tune, out, create=False)
    return [(t.number, t.state.name, dict(t.params), t.value, t.datetime_start) for t in st.trials]


def quiet(_line: str) -> None:
    pass


def test_small_tune_on_two_cores_resumes_to_2n_without_redoing(tmp_path):
    n = 4
    tune = load_tune(write_tune(tmp_path / "t", trials=n))
    assert len(tune.study.cases) == 3
    out = tmp_path / "out"
    first = run_tune(tune, out, jobs=2, log=quiet)
    assert (first.ran, first.before) == (n, 0)
    before = trials_of(out, tune)
    assert len(before) == n
    again = run_tune(with_trials(tune, 2 * n), out, jobs=2, log=quiet)
    assert (again.ran, again.before) == (n, n)
    after = trials_of(out, tune)
    assert len(after) == 2 * n
    assert after[:n] == before  # the first n trials untouched: same params, values, start times
    rows = (out / "history.csv").read_text().splitlines()
    assert len(rows) == 2 * n + 1
    assert (out / "best.toml").is_file()
    # nothing left to do: a third run runs no trial
    assert run_tune(with_trials(tune, 2 * n), out, jobs=2, log=quiet).ran == 0


@pytest.mark.wallclock
def test_small_tune_on_two_cores_within_a_minute(tmp_path):
    # 8 trials x 3 cases of 0.5 s, a 2-worker pool started and stopped: the budget of a CI search
    tune = load_tune(write_tune(tmp_path / "t", trials=8))
    t0 = time.perf_counter()
    outcome = run_tune(tune, tmp_path / "out", jobs=2, log=quiet)
    assert outcome.ran == 8
    assert time.perf_counter() - t0 < 60.0


def test_same_seed_same_trials_and_best_with_one_worker(tmp_path):
    n = 6
    a = load_tune(write_tune(tmp_path / "a", trials=n, seed=7))
    b = load_tune(write_tune(tmp_path / "b", trials=n, seed=7))
    c = load_tune(write_tune(tmp_path / "c", trials=n, seed=8))
    ra = run_tune(a, tmp_path / "out-a", jobs=1, log=quiet)
    rb = run_tune(b, tmp_path / "out-b", jobs=1, log=quiet)
    rc = run_tune(c, tmp_path / "out-c", jobs=1, log=quiet)
    ta = [t[:4] for t in trials_of(tmp_path / "out-a", a)]
    tb = [t[:4] for t in trials_of(tmp_path / "out-b", b)]
    tc = [t[:4] for t in trials_of(tmp_path / "out-c", c)]
    assert ta == tb
    assert ra.best == rb.best and ra.best is not None
    assert [t[2] for t in tc[1:]] != [t[2] for t in ta[1:]]  # the seed matters (trial 0 is the base preset)
    assert rc.best is not None


def test_resumed_search_equals_uninterrupted_and_pool_size_does_not_matter(tmp_path):
    # stopped inside the random start (3 trials): a sampler seeded once per process would draw
    # trial 2 as it drew trial 1
    n, total = 2, 5
    straight = load_tune(write_tune(tmp_path / "s", trials=total, seed=11))
    run_tune(straight, tmp_path / "out-s", jobs=1, log=quiet)
    split = load_tune(write_tune(tmp_path / "r", trials=n, seed=11))
    run_tune(split, tmp_path / "out-r", jobs=2, log=quiet)
    run_tune(with_trials(split, total), tmp_path / "out-r", jobs=2, log=quiet)
    s = [t[:4] for t in trials_of(tmp_path / "out-s", straight)]
    r = [t[:4] for t in trials_of(tmp_path / "out-r", split)]
    assert s == r


VERIFY = """
[verify]
nominal = "paper-sim-sine"
nominal_set = { duration = 0.6, "initial.start" = "reference", "payload.times" = [0.0], "payload.masses" = [20.0], \
"metrics.window" = [0.2] }
"""


def test_report_puts_the_best_preset_against_the_base_as_direct_runs_do(tmp_path):
    import math

    from hydroarm.sim import load_scenario, simulate
    from hydroarm.tune import verify, write_report

    p = write_tune(tmp_path / "v", trials=4, seed=2)
    p.write_text(p.read_text() + VERIFY)
    tune = load_tune(p)
    out = tmp_path / "out"
    run_tune(tune, out, jobs=1, log=quiet)
    res = verify(tune, out, out / "best.toml", jobs=1)
    # the nominal figures, recomputed by plain simulate() with each preset
    nominal = {"duration": 0.6, "initial.start": "reference", "payload.times": [0.0], "payload.masses": [20.0],
               "metrics.window": [0.2], "controller.name": "afbsmc"}
    direct = {}
    for label, preset in (("base", "hydroarm"), ("tuned", str(out / "best.toml"))):
        m = simulate(load_scenario("paper-sim-sine", overrides={**nominal, "controller.preset": preset}),
                     progress=False).metrics()
        direct[label] = math.degrees(m["window"]["rmse_overall_rad"])
        assert res["nominal"][label]["window_rmse_overall_deg"] == pytest.approx(direct[label], rel=1e-9)
    assert res["nominal"]["ratio"] == pytest.approx(direct["tuned"] / direct["base"], rel=1e-9)
    assert res["presets"]["tuned"]["runs"] == len(tune.study.cases)
    text = write_report(tune, out).read_text()
    for part in ("Best: trial", "objective against trials", "Base against tuned", "Nominal case"):
        assert part in text
    assert (out / "figures" / "history.png").is_file()


DIVERGING_STUDY = STUDY + """
[[design]]
name = "absurd"
grid = { "integrator.method" = ["rk4"], "plant.bulk_modulus_scale" = [40.0] }  # a stiff oil column past RK4's limit
"""


def test_a_diverged_case_prunes_the_trial_and_runs_first_afterwards(tmp_path):
    folder = tmp_path / "d"
    write_tune(folder, trials=3, seed=4)
    (folder / "study.toml").write_text(DIVERGING_STUDY)
    tune = load_tune(folder / "tune.toml")
    absurd = [c.case_id for c in tune.study.cases if c.design == "absurd"]
    assert len(absurd) == 1 and tune.study.cases[-1].case_id == absurd[0]  # last in the study's order
    run_tune(tune, tmp_path / "out", jobs=1, log=quiet)
    st = open_study(tune, tmp_path / "out", create=False)
    first, *later = st.trials
    # trial 0 meets the diverging case last (no history yet): pruned there, after every case
    assert first.state.name == "PRUNED" and first.user_attrs["reason"].startswith("diverged: case " + absurd[0])
    assert first.user_attrs["cases_run"] == len(tune.study.cases)
    for t in later:  # afterwards it runs first and stops the trial at once
        assert t.state.name == "PRUNED" and t.user_attrs["cases_run"] == 1
        assert list(t.user_attrs["cases"]) == absurd
    assert (tmp_path / "out" / "best.toml").exists() is False  # no trial completed: no preset


@pytest.mark.long
def test_ray_pool_gives_the_local_history(tmp_path):
    ray = pytest.importorskip("ray", reason="Ray is in the test extra; this test needs it installed")
    ray.init(address="local", num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1",
             object_store_memory=80 * 1024 * 1024, log_to_driver=False)
    try:
        tune = load_tune(write_tune(tmp_path / "t", trials=3, seed=9))
        run_tune(tune, tmp_path / "ray", jobs=2, engine="ray", log=quiet)
    finally:
        ray.shutdown()
    run_tune(tune, tmp_path / "local", jobs=1, log=quiet)
    assert [t[:4] for t in trials_of(tmp_path / "ray", tune)] == [t[:4] for t in trials_of(tmp_path / "local", tune)]
