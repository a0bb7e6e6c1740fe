"""The batch engine (afsmc.campaign.batch): run i of a batch is the same closed loop as the
scenario run alone (afsmc.sim.run_closed_loop with the float reference or the firmware
library), bit for bit in the thrust words, and its streamed metrics are compute_metrics'.
Every batch test runs twice: with the C kernel (afsmc.campaign.kernel, the default) and with
the numpy arrays it replaces (AFSMC_CAMPAIGN_KERNEL=numpy)."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from afsmc.campaign import kernel
from afsmc.campaign.arrays import DisturbanceBatch
from afsmc.campaign.batch import run_batch, run_many, run_single, supports
from afsmc.campaign.streamed import StreamedMetrics
from afsmc.disturbance import Disturbance
from afsmc.firmware import FixedController
from afsmc.firmware.convert import UM, quantise
from afsmc.metrics import compute_metrics, u_sha256
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop

FLOAT_METRICS = ("rms_error_m", "max_error_m", "max_error_late_m", "rms_u_N", "max_abs_u_N",
                 "u_total_variation_N_per_s", "rms_dhat_error_N", "rms_d_N", "remark1_entry_s")


@pytest.fixture(params=["kernel", "numpy"], autouse=True)
def engine(request, monkeypatch):
    """The batch's inner loop: the C kernel (which must be built: `make firmware`) or numpy."""
    if request.param == "numpy":
        monkeypatch.setenv(kernel.ENV_VAR, "numpy")
    else:
        monkeypatch.delenv(kernel.ENV_VAR, raising=False)
    kernel.reset()
    if request.param == "kernel":
        assert kernel.load() is not None, "build/host/libafsmc_campaign.so: run `make firmware`"
    yield request.param
    kernel.reset()


def _random_scenarios(n: int, duration_s: float, seed: int) -> list:
    """Random plants, disturbances, initial states and gains of both laws around the paper's
    case 2 (a step and a second sine in some, so every vectorised component kind is used)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        sets = [f"plant.mass_kg={rng.uniform(35, 72)!r}", f"plant.drag_coeff={rng.uniform(190, 360)!r}",
                f"initial.depth_m={rng.uniform(-0.5, 0.5)!r}",
                f"initial.velocity_m_s={rng.uniform(-0.1, 0.1)!r}",
                f"controller.lambda={rng.uniform(0.4, 3.0)!r}", f"controller.phi={rng.uniform(0.005, 0.05)!r}",
                f"controller.gamma={rng.uniform(10, 200)!r}",
                f"controller.law={'smc' if i % 3 == 2 else 'afsmc'}"]
        if i % 4 == 3:
            # other fuzzy sets than their neighbours': the batch's per-run partition
            sets.append("controller.centers=[-7.5e-3, -1.5e-3, -0.75e-3, 0.0, 0.75e-3, 1.5e-3, 7.5e-3]")
        comps = [f"{{ kind = \"sine\", amplitude_N = {rng.uniform(1, 10)!r}, frequency_hz = "
                 f"{rng.uniform(0.02, 0.3)!r}, phase_rad = {rng.uniform(0, 6.28)!r} }}"]
        if i % 2:
            comps.append(f"{{ kind = \"step\", time_s = {rng.uniform(0, duration_s)!r}, "
                         f"amplitude_N = {rng.uniform(-3, 3)!r} }}")
            comps.append("{ kind = \"constant\", value_N = 0.75 }")
        sets.append(f"disturbance.components=[{', '.join(comps)}]")
        out.append(load_scenario("paper-uncertain", sets, duration_s=duration_s))
    return out


def _single(scenario, impl: str) -> dict:
    from afsmc.commands.common import make_controller

    trace = run_closed_loop(scenario, make_controller(impl, scenario))
    return compute_metrics(trace, scenario, impl, "inprocess")


def test_random_scenarios_in_one_batch_give_the_single_runs_thrust_words_and_float_metrics():
    # step and constant components only in odd runs: a batch needs one layout, so two batches
    # (the even ones share their fuzzy sets, two odd ones have their own)
    scs = _random_scenarios(8, 3.0, seed=14)
    for layout in (scs[0::2], scs[1::2]):
        jobs = [(s, "float") for s in layout] + [(s, "fixed") for s in layout]
        got = run_batch([s for s, _ in jobs], [i for _, i in jobs])
        assert {r.metrics["batch_size"] for r in got} == {len(jobs)}
        for (s, impl), r in zip(jobs, got):
            assert r.error is None
            want = _single(s, impl)
            if impl == "fixed":
                assert r.metrics["u_sha256"] == want["u_sha256"]
            for k in FLOAT_METRICS:
                if want[k] is None:                  # remark1_entry_s: never entered
                    assert r.metrics[k] is None
                else:
                    assert r.metrics[k] == pytest.approx(want[k], rel=1e-12, abs=0), (impl, k)
            assert r.metrics["remark1_exits"] == want["remark1_exits"]
            assert r.metrics["law"] == want["law"]


def test_runs_each_with_its_own_disturbance_give_the_single_runs_results():
    # every run its own sine, as in a campaign of one controller: the kernel steps such a
    # batch in blocks of 32 runs; 45 runs, 21 float then 24 fixed, so that one block holds
    # both kinds and the last one is short
    rng = np.random.default_rng(2026)
    scs = [load_scenario("paper-uncertain", [
        f"initial.depth_m={rng.uniform(-0.5, 0.5)!r}", f"plant.mass_kg={rng.uniform(40, 70)!r}",
        f"controller.law={'smc' if i % 5 == 4 else 'afsmc'}",
        f"disturbance.components=[{{ kind = \"sine\", amplitude_N = {rng.uniform(1, 10)!r}, "
        f"frequency_hz = {rng.uniform(0.02, 0.3)!r}, phase_rad = {rng.uniform(0, 6.28)!r} }}]"],
        duration_s=1.5) for i in range(45)]
    impls = ["float"] * 21 + ["fixed"] * 24
    got = run_batch(scs, impls)
    for s, impl, r in zip(scs, impls, got):
        assert r.error is None
        want = _single(s, impl)
        if impl == "fixed":
            assert r.metrics["u_sha256"] == want["u_sha256"]
        for k in FLOAT_METRICS:
            if want[k] is None:
                assert r.metrics[k] is None
            else:
                assert r.metrics[k] == pytest.approx(want[k], rel=1e-12, abs=0), (impl, k)
        assert r.metrics["remark1_exits"] == want["remark1_exits"]


def test_a_batch_at_rest_on_its_reference_commands_exactly_zero_thrust():
    # z = z_d = 0, z' = 0, no disturbance: s = 0, d^ = 0, a_r = 0, so u = -K sat(0) = 0 every
    # step and nothing moves: every error metric is 0, the thrust words are n zeros
    s = load_scenario("paper-known", ["reference={ kind = \"constant\", depth_m = 0.0 }",
                                      "disturbance.components=[]"], duration_s=1.0)
    for r in run_batch([s, s], ["float", "fixed"]):
        m = r.metrics
        assert (m["rms_error_m"], m["max_error_m"], m["rms_u_N"], m["u_total_variation_N_per_s"],
                m["rms_dhat_error_N"], m["remark1_entry_s"], m["remark1_exits"]) == (0, 0, 0, 0, 0, 0.0, 0)
    assert m["u_sha256"] == hashlib.sha256(bytes(4 * 500)).hexdigest()


def test_smc_has_no_estimate_so_its_estimate_error_is_the_disturbances_rms():
    # SMC: d^ = 0, so rms(d^ - d) over the second half is rms(d); a 5 N sine at 0.1 Hz over
    # exactly one period (10 s) of evenly spaced samples has rms 5 / sqrt(2)
    s = load_scenario("paper-known", ["controller.law=smc"], duration_s=20.0)
    (r,) = run_batch([s], "float")
    assert r.metrics["rms_d_N"] == pytest.approx(5.0 / math.sqrt(2.0), rel=1e-12)
    assert r.metrics["rms_dhat_error_N"] == r.metrics["rms_d_N"]


def test_metrics_accumulated_over_chunks_equal_the_hand_computed_values():
    # one run, five steps in two chunks (3 + 2), duration 5 s: the late window is t >= 2.5
    acc = StreamedMetrics(1, 5.0, np.array([1.0]), np.array([1.0]))
    t = np.arange(5.0)
    err = np.array([3.0, -4.0, 0.5, 2.0, 0.0])[:, None]
    edot = np.array([0.0, 0.0, 0.5, 0.0, 0.0])[:, None]
    u = np.array([1.0, -1.0, 2.0, 2.0, 0.0])[:, None]
    dhat = np.zeros((5, 1))
    d = np.array([0.0, 0.0, 0.0, 3.0, 4.0])[:, None]
    for a, b in ((0, 3), (3, 5)):
        acc.add(a, t[a:b], err[a:b], edot[a:b], u[a:b], dhat[a:b], d[a:b])
    m = acc.metrics(0, 1.0)
    assert m["rms_error_m"] == pytest.approx(math.sqrt((9 + 16 + 0.25 + 4) / 5))
    assert (m["max_error_m"], m["max_error_late_m"]) == (4.0, 2.0)
    assert m["u_total_variation_N_per_s"] == pytest.approx((2 + 3 + 0 + 2) / 5)   # across the chunk edge
    assert m["rms_d_N"] == pytest.approx(math.sqrt((9 + 16) / 2))
    # |e| <= 1 and |e'| <= 1 first at step 2, left at step 3 (|e| = 2), back at step 4
    assert (m["remark1_entered"], m["remark1_entry_s"], m["remark1_exits"]) == (True, 2.0, 1)


def test_a_refused_configuration_is_that_runs_error_and_its_neighbours_are_unchanged():
    good = load_scenario("paper-known", [], duration_s=1.0)
    bad = load_scenario("paper-known", ["controller.phi=9.0"], duration_s=1.0)   # > 8.39 m/s
    r_good, r_bad = run_batch([good, bad], "fixed")
    assert r_bad.error is not None and "AFSMC_ERR_RANGE" in r_bad.error
    assert r_good.metrics["u_sha256"] == u_sha256(run_closed_loop(good, FixedController(good)).u_raw)


def test_a_diverging_run_is_an_error_row_with_the_single_runs_message():
    good = load_scenario("paper-uncertain", [], duration_s=1.0)
    bad = load_scenario("paper-uncertain", ["plant.mass_kg=0.01"], duration_s=1.0)
    r_good, r_bad = run_batch([good, bad], "float")
    single = run_single(bad, "float")
    assert r_bad.error == single.error and "the plant diverged at t = 0.000 s" in r_bad.error
    assert r_good.error is None
    assert r_good.metrics["rms_error_m"] == pytest.approx(_single(good, "float")["rms_error_m"], rel=1e-12)


def test_what_the_batch_does_not_vectorise_runs_alone_with_the_single_loop():
    assert supports(load_scenario("t200-bar30"), "fixed") == "sensor mode is not vectorised"
    tanh = load_scenario("paper-known", ["controller.smoothing=tanh"], duration_s=1.0)
    assert supports(tanh, "float") == "tanh smoothing is not vectorised"
    plain = load_scenario("paper-known", [], duration_s=1.0)
    r_tanh, r_plain = run_many([(tanh, "float"), (plain, "float")])
    assert r_tanh.metrics["batch_size"] == 1 and r_plain.metrics["batch_size"] == 1
    assert r_tanh.metrics["rms_error_m"] == _single(tanh, "float")["rms_error_m"]


def _kernel_lib():
    lib = kernel.load()
    assert lib is not None
    return lib


@pytest.mark.parametrize("engine", ["kernel"], indirect=True)
def test_the_kernels_words_are_convert_quantise():
    lib = _kernel_lib()
    rng = np.random.default_rng(3)
    edges = [0.0, -0.0, 0.5e-6, -0.5e-6, 1.5e-6, -1.5e-6, 2.5e-6, -2.5e-6, 0.4999999e-6,
             2147.483647, 2147.4836475, 2147.48365, -2147.483648, -2147.4836485, -2147.48365,
             1e30, -1e30, math.inf, -math.inf, 5e-324, -5e-324]
    xs = np.array(edges + list(rng.normal(0, 2.0, 2000)) + list(rng.normal(0, 3e3, 500))
                  + list(np.round(rng.normal(0, 1e3, 500), 6) + 0.5e-6))
    out = np.empty(xs.size, dtype=np.int32)
    lib.afsmc_campaign_quantise(xs.ctypes.data, out.ctypes.data, xs.size)
    assert [int(w) for w in out] == [quantise(float(x), UM) for x in xs]


@pytest.mark.parametrize("engine", ["kernel"], indirect=True)
def test_the_kernels_disturbance_is_the_single_runs_bit_for_bit():
    lib = _kernel_lib()
    scs = _random_scenarios(6, 20.0, seed=7)
    for layout in (scs[0::2], scs[1::2]):
        kd = kernel.KernelDisturbance(lib, DisturbanceBatch(layout))
        t = np.concatenate([np.arange(0, 20000) * 1e-3, np.arange(0, 20000) * 1e-3 + 0.5e-3,
                            np.random.default_rng(1).uniform(0, 20, 500)])
        got = kd.at(t)
        for b, s in enumerate(layout):
            d = Disturbance(s.disturbance, s.sim.duration_s, s.sim.plant_dt_s)
            assert got[:, b].tolist() == [d(float(x)) for x in t]


@pytest.mark.parametrize("engine", ["kernel"], indirect=True)
def test_the_kernel_and_the_numpy_arrays_give_the_same_results_exactly(monkeypatch):
    _kernel_lib()
    scs = _random_scenarios(8, 2.0, seed=41)
    results = {}
    for mode in ("kernel", "numpy"):
        monkeypatch.setenv(kernel.ENV_VAR, "numpy") if mode == "numpy" else \
            monkeypatch.delenv(kernel.ENV_VAR, raising=False)
        kernel.reset()
        got = []
        for layout in (scs[0::2], scs[1::2]):
            jobs = [(s, "float") for s in layout] + [(s, "fixed") for s in layout]
            got += run_batch([s for s, _ in jobs], [i for _, i in jobs])
        results[mode] = [(r.error, {k: v for k, v in r.metrics.items() if k != "batch_wall_s"})
                         for r in got]
    assert results["kernel"] == results["numpy"]
