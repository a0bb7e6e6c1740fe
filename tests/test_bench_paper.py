"""The paper's claims, reproduced by the float64 reference in the closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from afsmc.metrics import compute_metrics, late_window
from afsmc.reference import FloatController
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop

CASES = ("paper-known", "paper-uncertain")


@pytest.fixture(scope="module")
def runs():
    out = {}
    for case in CASES:
        for law, over in (("afsmc", []), ("smc", ["controller.gamma=0"])):
            sc = load_scenario(case, over)
            tr = run_closed_loop(sc, FloatController(sc))
            out[case, law] = (sc, tr, compute_metrics(tr, sc, "float", "inprocess"))
    return out


@pytest.mark.parametrize("case", CASES)
def test_afsmc_late_max_error_is_at_least_3x_smaller_than_smc(runs, case):
    af = runs[case, "afsmc"][2]["max_error_late_m"]
    smc = runs[case, "smc"][2]["max_error_late_m"]
    assert af * 3.0 <= smc, f"AFSMC {af * 1e3:.3f} mm vs SMC {smc * 1e3:.3f} mm"


@pytest.mark.parametrize("case", CASES)
def test_disturbance_estimate_converges_toward_the_disturbance(runs, case):
    sc, tr, m = runs[case, "afsmc"]
    late = late_window(tr, sc.sim.duration_s)
    # Late-window estimate error well below the disturbance itself (3.5 N RMS for a 5 N sine).
    assert m["rms_dhat_error_N"] < 0.4 * m["rms_d_N"]
    # And it improves: the last quarter is better than the second quarter.
    q = tr.t.size // 4
    e = tr.d_hat - tr.d
    assert np.sqrt(np.mean(e[3 * q:] ** 2)) < np.sqrt(np.mean(e[q:2 * q] ** 2))
    assert late.any()


@pytest.mark.parametrize("case", CASES)
def test_smc_has_no_disturbance_estimate(runs, case):
    tr = runs[case, "smc"][1]
    assert np.all(tr.d_hat == 0.0)


@pytest.mark.parametrize("law", ("afsmc", "smc"))
@pytest.mark.parametrize("case", CASES)
def test_error_stays_in_remark1_region_once_inside(runs, case, law):
    sc, tr, m = runs[case, law]
    phi, lam = sc.controller.phi, sc.controller.lambda_
    inside = (np.abs(tr.error) <= phi / lam) & (np.abs(tr.error_dot) <= 2 * phi)
    assert inside.any(), "never entered the Remark 1 region"
    first = int(np.argmax(inside))
    assert inside[first:].all(), f"left the region at t = {tr.t[first + np.argmin(inside[first:])]:.3f} s"
    assert m["remark1_exits"] == 0


def test_error_enters_remark1_region_from_a_large_initial_offset():
    # Starting 0.5 m off the trajectory, the error must converge into the region and stay.
    sc = load_scenario("paper-known", ["initial.depth_m=0.5"], duration_s=40.0)
    tr = run_closed_loop(sc, FloatController(sc))
    m = compute_metrics(tr, sc, "float", "inprocess")
    assert m["remark1_entered"] and m["remark1_entry_s"] > 0.0
    assert m["remark1_exits"] == 0
