"""Campaign specs (afsmc.campaign.spec): every run's scenario valid by construction or the spec
refused before the campaign starts, in one line naming the key; sampling reproducible per run."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from afsmc.campaign.spec import SpecError, load_spec

GOOD = """base = "paper-uncertain"
runs = 4
seed = 7
controllers = ["afsmc", "smc", "float", "fixed"]
[set]
"sim.duration_s" = 2.0
[vary]
"plant.mass_kg" = { dist = "uniform", low = 0.7, high = 1.3, relative = true }
"disturbance.components[0].frequency_hz" = { dist = "loguniform", low = 0.02, high = 0.3 }
"initial.depth_m" = { dist = "normal", mean = 0.0, std = 0.3, clip = [-0.5, 0.5] }
"controller.phi" = { dist = "choice", values = [0.01, 0.02] }
"controller.lambda" = { grid = [0.6, 1.2, 2.4] }
"""


def _spec(tmp_path: Path, text: str, runs: int | None = None):
    p = tmp_path / "c.toml"
    p.write_text(text)
    return load_spec(str(p), runs)


def test_a_full_grid_is_the_product_of_the_grids_times_the_samples(tmp_path):
    s = _spec(tmp_path, GOOD + '"controller.gamma" = { grid = [0.0, 150.0] }\n')
    assert s.total_runs == 4 * 3 * 2
    assert s.combos == [("afsmc", "float"), ("afsmc", "fixed"), ("smc", "float"), ("smc", "fixed")]
    # the same samples at every grid point (paired), the grid values in order
    r0, r5 = s.run(1), s.run(1 + 4 * 5)
    assert r0.sample == r5.sample == 1
    assert {k: v for k, v in r0.values.items() if "lambda" not in k and "gamma" not in k} == \
        {k: v for k, v in r5.values.items() if "lambda" not in k and "gamma" not in k}
    assert (r0.values["controller.lambda"], r0.values["controller.gamma"]) == (0.6, 0.0)
    assert (r5.values["controller.lambda"], r5.values["controller.gamma"]) == (2.4, 150.0)


def test_a_runs_values_do_not_depend_on_how_many_runs_the_campaign_has(tmp_path):
    a, b = _spec(tmp_path, GOOD, runs=3), _spec(tmp_path, GOOD, runs=50)
    assert [a.run(i).values for i in range(3)] == [b.run(i).values for i in range(3)]
    assert a.run(1).seed == b.run(1).seed


def test_each_distribution_stays_in_its_range_and_relative_scales_the_base(tmp_path):
    s = _spec(tmp_path, GOOD, runs=200)
    vals = [s.run(i).values for i in range(200)]
    mass = [v["plant.mass_kg"] for v in vals]
    assert 0.7 * 55.0 <= min(mass) and max(mass) <= 1.3 * 55.0          # base mass 55 kg
    f = [v["disturbance.components[0].frequency_hz"] for v in vals]
    assert 0.02 <= min(f) and max(f) <= 0.3
    # log-uniform: about half the samples below the geometric mean sqrt(0.02 * 0.3)
    assert 0.4 < sum(x < math.sqrt(0.006) for x in f) / len(f) < 0.6
    z = [v["initial.depth_m"] for v in vals]
    assert -0.5 <= min(z) and max(z) <= 0.5
    assert {v["controller.phi"] for v in vals} == {0.01, 0.02}


def test_the_sim_command_of_a_run_reproduces_its_scenario(tmp_path):
    import shlex

    from afsmc.scenario import load_scenario

    s = _spec(tmp_path, GOOD)
    run = s.run(6)
    cmd = s.sim_command(run, "smc", "fixed")
    assert cmd.startswith("afsmc sim paper-uncertain --set sim.duration_s=2.0 ")
    assert cmd.endswith("--set controller.law=smc --controller fixed")
    words = shlex.split(cmd)
    sets = [words[i + 1] for i, w in enumerate(words) if w == "--set"]
    from dataclasses import replace

    want = s.scenario(run, "smc")
    assert replace(load_scenario("paper-uncertain", sets), source=want.source) == want


@pytest.mark.parametrize("change, problem", [
    ('bogus = 1\n', "bogus: unknown key"),
    ('[vary]\n"plant.mass_kg" = { dist = "uniform", low = 60, high = 40 }\n',
     'vary.plant.mass_kg: impossible uniform: low = 60 must be < high = 40'),
    ('[vary]\n"plant.mass_kg" = { dist = "loguniform", low = 0, high = 40 }\n',
     'vary.plant.mass_kg.low: impossible loguniform: low must be > 0, got 0'),
    ('[vary]\n"plant.mass_kg" = { dist = "normal", mean = 50, std = -1, clip = [40, 60] }\n',
     'vary.plant.mass_kg.std: impossible normal: std must be > 0, got -1'),
    ('[vary]\n"plant.mass_kg" = { dist = "normal", mean = 50, std = 1 }\n',
     'vary.plant.mass_kg.clip: missing required key for normal'),
    ('[vary]\n"plant.mass_kg" = { dist = "choice", values = [] }\n',
     'vary.plant.mass_kg.values: impossible choice: give a non-empty list of values'),
    ('[vary]\n"controller.gamma" = { grid = [] }\n', 'vary.controller.gamma.grid: empty grid'),
    ('[vary]\n"plant.mass_kg" = { dist = "beta", a = 1 }\n', "vary.plant.mass_kg.dist: unknown distribution 'beta'"),
    ('[vary]\n"plant.mass_kg" = { dist = "uniform", low = -10, high = 40 }\n',
     'vary.plant.mass_kg: low = -10.0 gives an invalid scenario: plant.mass_kg: must be > 0, got -10'),
    ('[vary]\n"plant.colour" = { dist = "uniform", low = 1, high = 2 }\n',
     'vary.plant.colour: low = 1.0 gives an invalid scenario: plant.colour: unknown key'),
    ('[vary]\n"disturbance.components[3].amplitude_N" = { dist = "uniform", low = 1, high = 2 }\n',
     'disturbance.components[3] does not exist'),
    ('metrics = ["speed"]\n', "metrics: unknown metric 'speed'"),
])
def test_a_bad_spec_is_refused_with_one_line_naming_the_problem(tmp_path, change, problem):
    text = 'base = "paper-known"\nruns = 2\nseed = 1\n'
    text = (change + text) if not change.startswith("[") else (text + change)
    with pytest.raises(SpecError) as exc:
        _spec(tmp_path, text)
    assert problem in str(exc.value)
    assert "\n" not in str(exc.value)


def test_a_combination_that_breaks_the_scenario_is_refused_with_the_run_and_key(tmp_path):
    # each key alone is fine at its ends; together amplitude * omega exceeds the speed bound
    text = ('base = "paper-known"\nruns = 3\nseed = 1\n[vary]\n'
            '"reference.amplitude_m" = { grid = [1.0, 400.0] }\n'
            '"reference.omega_rad_s" = { grid = [0.1, 4.0] }\n')
    with pytest.raises(SpecError) as exc:
        _spec(tmp_path, text)
    assert "vary (run 9: reference.amplitude_m = 400.0, reference.omega_rad_s = 4.0)" in str(exc.value)
    assert "reference: amplitude_m * omega_rad_s = 1600" in str(exc.value)


def test_the_command_refuses_a_bad_spec_with_one_error_line_and_status_2(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('base = "paper-known"\nruns = 2\nseed = 1\n[vary]\n"controller.gamma" = { grid = [] }\n')
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "campaign", str(p), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"afsmc: error: {p}: vary.controller.gamma.grid: empty grid: give at least one value"]
    assert not (tmp_path / "out").exists()


def test_the_bundled_paper_robustness_spec_loads_with_its_thousand_runs():
    s = load_spec("paper-robustness")
    assert (s.total_runs, s.combos) == (1000, [("afsmc", "float"), ("afsmc", "fixed"),
                                               ("smc", "float"), ("smc", "fixed")])
    assert [v.key for v in s.vary] == ["plant.mass_kg", "plant.drag_coeff",
                                       "disturbance.components[0].amplitude_N",
                                       "disturbance.components[0].frequency_hz", "initial.depth_m"]
