"""Study files: validation errors name the field and the bad value; designs draw what they say."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from hydroarm.cli import main
from hydroarm.errors import ScenarioError
from hydroarm.study import load_study
from hydroarm.study.spec import Distribution

BASE = """
name = "v"
scenarios = ["paper-sim-sine"]
controllers = ["bsmc"]
[set]
duration = 0.2
"""


@pytest.mark.parametrize("extra, words", [
    ('colour = "red"\n', ["unknown field colour"]),
    ('keep = "some"\n', ["keep", "'some'"]),
    ('[[design]]\ngrid = { "plant.flow_gain_scale" = [1.0, -2.0] }\n', ["plant.flow_gain_scale", "-2"]),
    ('[[design]]\ngrid = { "plant.supply_bar" = [0.0] }\n', ["plant.supply_bar", "[bar]", "got 0"]),
    ('[[design]]\ngrid = { "plant.no_such_key" = [1.0] }\n', ["no_such_key"]),
    ('[[design]]\ngrid = { "duration" = 3.0 }\n', ["design[0].grid.duration", "list"]),
    ('[[design]]\nsamples = 3\nrandom.x = { dist = "uniform", low = 2.0, high = 1.0 }\n',
     ["design[0].random.x", "low = 2", "high = 1"]),
    ('[[design]]\nsamples = 3\nrandom.x = { dist = "gamma", low = 2.0 }\n', ["design[0].random.x.dist", "'gamma'"]),
    ('[[design]]\nsamples = 3\nrandom.x = { dist = "normal", mean = 1.0, std = -1.0 }\n',
     ["design[0].random.x.std", ">= 0", "-1"]),
    ('[[design]]\nrandom."plant.flow_gain_scale" = { dist = "uniform", low = 0.5, high = 1.0 }\n',
     ["samples"]),
    ('[[design]]\ngrid = { "controller.gains.nonsense" = [1.0] }\n', ["bsmc", "unknown gain", "nonsense"]),
])
def test_errors_name_field_and_value(tmp_path, extra, words, capsys):
    p = tmp_path / "s.toml"
    p.write_text(BASE.replace("[set]", extra + "[set]"))
    with pytest.raises(ScenarioError) as exc:
        load_study(p)
    for w in words:
        assert w in str(exc.value), (w, str(exc.value))
    # the CLI: one line on stderr, exit code 2
    assert main(["study", "run", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hydroarm study: error:")


def test_unknown_controller_and_scenario(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(BASE.replace('["bsmc"]', '["bsmc", "lqr"]'))
    with pytest.raises(ScenarioError, match="unknown controller 'lqr'"):
        load_study(p)
    p.write_text(BASE.replace('"paper-sim-sine"', '"nope"'))
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'"):
        load_study(p)


def test_distributions_transform_against_scipy(rng):
    """The inverse-CDF maps of each distribution against scipy's own CDFs (KS test at many draws)."""
    u = rng.random((4000, 1))
    cases = [
        (Distribution(dist="uniform", low=-1.5, high=3.0), stats.uniform(-1.5, 4.5).cdf),
        (Distribution(dist="log-uniform", low=0.2, high=7.0), stats.loguniform(0.2, 7.0).cdf),
        (Distribution(dist="normal", mean=3.0, std=0.4), stats.norm(3.0, 0.4).cdf),
    ]
    for d, cdf in cases:
        x = np.array([d.transform(r) for r in u])
        assert stats.kstest(x, cdf).pvalue > 1e-3, d
    ints = Distribution(dist="integers", low=3, high=7)
    x = np.array([ints.transform(r) for r in u])
    counts = np.bincount(x - 3, minlength=5)
    assert set(x.tolist()) == {3, 4, 5, 6, 7}
    assert stats.chisquare(counts).pvalue > 1e-3
    clipped = Distribution(dist="normal", mean=0.0, std=1.0, low=-0.5, high=0.8)
    x = np.array([clipped.transform(r) for r in u])
    assert x.min() == -0.5 and x.max() == 0.8
    vec = Distribution(dist="uniform", low=0.0, high=1.0, size=3)
    assert vec.transform(np.array([0.1, 0.5, 0.9])) == pytest.approx([0.1, 0.5, 0.9])


def test_same_file_same_cases_and_grid_product(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(BASE + """
"payload.times" = [0.0]
"payload.masses" = [0.0]
[[design]]
grid = { "plant.flow_gain_scale" = [0.8, 1.2], "payload.masses" = [[0.0], [10.0], [30.0]] }
[[design]]
samples = 5
random."plant.bulk_modulus_scale" = { dist = "uniform", low = 0.5, high = 1.5 }
""")
    s1, s2 = load_study(p), load_study(p)
    grid = [c.params for c in s1.cases if c.design == "design1"]
    assert grid == [{"plant.flow_gain_scale": f, "payload.masses": m}
                    for f in (0.8, 1.2) for m in ([0.0], [10.0], [30.0])]
    assert [c.case_id for c in s1.cases] == [c.case_id for c in s2.cases]
    assert len({c.case_id for c in s1.cases}) == 11
    # another study seed: other random cases, the same grid cases
    p.write_text(p.read_text().replace('name = "v"', 'name = "v"\nseed = 9'))
    s3 = load_study(p)
    assert [c.case_id for c in s3.cases[:6]] == [c.case_id for c in s1.cases[:6]]
    assert not {c.case_id for c in s3.cases[6:]} & {c.case_id for c in s1.cases[6:]}
