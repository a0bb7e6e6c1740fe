"""The batch engine: N closed loops side by side, one RK4 over arrays of runs.

Run i of a batch is, operation for operation, the single run of afsmc.sim.run_closed_loop
with the same scenario: the same float64 operations in the same order (plant: Eq. 16 and
the RK4 of afsmc.plant; float reference: afsmc.reference; disturbance: afsmc.disturbance;
the firmware's inputs: afsmc.firmware.convert.quantise), only on arrays. So the fixed-point
run's thrust words are bit-identical to the single run's (same u_sha256), and the float run
agrees to rounding of the metrics' sums (their order is not np.mean's).
tests/test_campaign_batch.py checks batch = single on random scenarios.

The loop runs in one of two forms with the same results, row for row:
- the C kernel (afsmc.campaign.kernel, host/afsmc/campaign/kernel.c), the default: one call
  per chunk of 500 control steps does the controllers (for the fixed runs the firmware's
  afsmc_step, compiled into the kernel from firmware/core and inlined into its loop), d(t)
  with libm's sin, the plant's RK4, the streamed metrics and the divergence check. Issue 14 asks for numpy; the kernel exists because numpy's per-call cost
  (about 100 calls per control step at 2-3 us each, whatever the batch size) capped the
  engine at about 1000x real time on two cores, a tenth of the goal;
- the numpy arrays (afsmc.campaign.arrays), the kernel's reference and its fallback when the
  library is not built (AFSMC_CAMPAIGN_KERNEL=numpy selects them). They rely on numpy's
  float64 sin being libm's, bit for bit, as it is here (numpy 2.x).

What is vectorised: the state mode (the paper's loop), laws afsmc and smc, sat smoothing,
disturbances made of sine, step and constant components, per-run plant, controller, initial
state and disturbance values; a batch shares the sim rates, duration, reference and the
kinds of its disturbance components (`signature`). Anything else (sensor mode, the PID law,
tanh smoothing, filtered noise) is not: `supports` says why, and the campaign runs it with
the single-run loop instead, so nothing silently differs.

The metrics are those of afsmc.metrics.compute_metrics, accumulated chunk by chunk (a full
trace of 1000 runs would take gigabytes)."""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from afsmc.campaign import kernel
from afsmc.campaign.arrays import DisturbanceBatch, FixedBatch, FloatBatch, Plant
from afsmc.campaign.kernel import KernelLoop
from afsmc.campaign.streamed import StreamedMetrics
from afsmc.metrics import law_of
from afsmc.scenario import (
    MAX_LENGTH_M,
    MAX_SPEED_M_S,
    ConstantDisturbance,
    Scenario,
    SineDisturbance,
    StepDisturbance,
    reference_at,
)

CHUNK_STEPS = 500          # control steps per metrics chunk: (500, N) buffers of float64
IMPLS = ("float", "fixed")


@dataclass
class RunResult:
    """One closed loop's outcome: metrics (compute_metrics' keys), or the error that ended
    it (then metrics holds only what identifies the run)."""

    metrics: dict[str, Any]
    error: str | None = None


def supports(scenario: Scenario, impl: str) -> str | None:
    """None if the batch engine runs this scenario with `impl`, else why not."""
    if impl not in IMPLS:
        return f"controller {impl!r} is not one of {', '.join(IMPLS)}"
    if scenario.sensor_mode:
        return "sensor mode is not vectorised"
    if law_of(scenario) == "pid":
        return "the PID law is not vectorised"
    if scenario.controller.smoothing != "sat":
        return "tanh smoothing is not vectorised"
    for c in scenario.disturbance:
        if not isinstance(c, (SineDisturbance, StepDisturbance, ConstantDisturbance)):
            return f"a {c.kind} disturbance is not vectorised"
    return None


def signature(scenario: Scenario) -> tuple:
    """Runs with equal signatures can share a batch: same time grid, same reference, the same
    kinds of disturbance components in the same order (their values may differ)."""
    s = scenario.sim
    return ((s.duration_s, s.plant_rate_hz, s.control_rate_hz), scenario.reference,
            tuple(type(c).__name__ for c in scenario.disturbance))


def _effective(scenario: Scenario) -> Scenario:
    """The controller that runs: law smc is the AFSMC with gamma = 0 (commands.common)."""
    if scenario.controller.law == "smc":
        return scenario.with_controller(gamma=0.0)
    return scenario


def run_batch(scenarios: Sequence[Scenario], impl: str | Sequence[str],
              on_chunk: Callable[[float], None] | None = None) -> list[RunResult]:
    """Runs every scenario (all of one signature, all supported) side by side, each with its
    controller (`impl`: one for all, or one per scenario: "float" or "fixed"), and returns
    the results in order. One plant for all; the float and the fixed controllers each step
    their runs as one array. `on_chunk(fraction_done)` is called after each chunk."""
    if not scenarios:
        return []
    impls = [impl] * len(scenarios) if isinstance(impl, str) else list(impl)
    sig = signature(scenarios[0])
    for s, im in zip(scenarios, impls):
        why = supports(s, im)
        if why is not None:
            raise ValueError(f"{s.source}: {why}")
        if signature(s) != sig:
            raise ValueError("a batch needs one time grid, reference and disturbance layout")
    # float runs first, then fixed: each controller steps a contiguous slice (views, no copies)
    order = [i for i, im in enumerate(impls) if im == "float"] + \
            [i for i, im in enumerate(impls) if im == "fixed"]
    ordered = [scenarios[i] for i in order]
    nf = sum(1 for im in impls if im == "float")
    res = _run_ordered(ordered, nf, on_chunk)
    out: list[RunResult | None] = [None] * len(scenarios)
    for pos, i in enumerate(order):
        out[i] = res[pos]
    return [r for r in out if r is not None]


def _run_ordered(scenarios: Sequence[Scenario], nf: int,
                 on_chunk: Callable[[float], None] | None) -> list[RunResult]:
    runs = [_effective(s) for s in scenarios]
    n = len(runs)
    sim = runs[0].sim
    h = sim.plant_dt_s
    sub = sim.substeps
    steps = sim.control_steps
    fl = FloatBatch(runs[:nf]) if nf else None
    fx = FixedBatch(runs[nf:]) if nf < n else None
    # one d(t) per distinct disturbance (a sample's controllers share theirs): sin is the
    # costliest call of the loop
    keys: dict[tuple, int] = {}
    col = np.array([keys.setdefault(tuple(s.disturbance), len(keys)) for s in runs])
    first = {k: i for i, k in reversed(list(enumerate(col.tolist())))}
    dist = DisturbanceBatch([runs[first[k]] for k in range(len(keys))])
    plant = Plant(np.array([s.plant.mass_kg for s in runs]),
                   np.array([s.plant.drag_coeff for s in runs]),
                   np.array([s.initial.depth_m for s in runs]),
                   np.array([s.initial.velocity_m_s for s in runs]), h)
    X = plant.X
    acc = StreamedMetrics(n, sim.duration_s,
                       np.array([s.controller.phi / s.controller.lambda_ for s in scenarios]),
                       np.array([2.0 * s.controller.phi for s in scenarios]))
    hashes = [hashlib.sha256() for _ in range(n - nf)]
    failed: dict[int, str] = {nf + i: e for i, e in (fx.refused.items() if fx else ())}
    alive = np.ones(n, dtype=bool)
    for i in failed:
        alive[i] = False
    t_start = time.perf_counter()
    ref = runs[0].reference
    plant_steps = 0
    u = np.empty(n)
    klib = kernel.load()
    kern = KernelLoop(klib, n, nf, sub, h, plant, fl, fx, dist, col) if klib is not None else None
    cdt = sim.control_dt_s
    with np.errstate(all="ignore"):
        for k0 in range(0, steps, CHUNK_STEPS):
            rows = min(CHUNK_STEPS, steps - k0)
            tcl = [k * cdt for k in range(k0, k0 + rows)]
            tc = np.array(tcl)
            refs = [reference_at(ref, t) for t in tcl]
            if kern is not None:
                # the kernel: the loop, d(t) at the plant's stage times (formed as below),
                # the metrics and the divergence check in C
                raw, bad_row, bad_e, bad_v, bad_u = kern.chunk(
                    rows, plant_steps, refs, tc, k0, acc, (MAX_LENGTH_M, MAX_SPEED_M_S))
                plant_steps += rows * sub
                bad = alive & (bad_row >= 0)
                for i in np.flatnonzero(bad):
                    r = int(bad_row[i])
                    failed[int(i)] = _diverged(scenarios[i], tc[r], bad_e[i], bad_v[i], bad_u[i])
                    alive[i] = False
                if bad.any():
                    X[:, ~alive] = 0.0
                for i, hsh in enumerate(hashes):
                    hsh.update(raw[i].tobytes())
                if on_chunk is not None:
                    on_chunk((k0 + rows) / steps)
                continue
            # the numpy arrays (AFSMC_CAMPAIGN_KERNEL=numpy): the kernel's reference.
            # The plant's stage times, as HeavePlant computes them: t = steps h, t + h/2, t + h
            tp = np.array([(plant_steps + j) * h for j in range(rows * sub)])
            times = np.concatenate([tc, tp, tp + 0.5 * h, tp + h])
            uniq, inv = np.unique(times, return_inverse=True)
            m = rows * sub
            d_u = dist.at(uniq)
            # C-ordered (steps, runs): each step reads one contiguous row (a[:, idx]
            # would give a strided layout, several times slower to read row by row)
            dc = np.ascontiguousarray(d_u[inv[:rows]].take(col, axis=1))
            d0, dm, d1 = (np.ascontiguousarray(
                d_u[inv[rows + j * m: rows + (j + 1) * m]].take(col, axis=1))
                for j in range(3))
            zbuf = np.empty((rows + 1, n))
            vbuf = np.empty((rows + 1, n))
            zbuf[0], vbuf[0] = X[0], X[1]
            ubuf = np.empty((rows, n))
            dhbuf = np.empty((rows, n))
            rawbuf = np.empty((rows, n - nf), dtype="<i4")
            zf, vf, zx, vx = X[0, :nf], X[1, :nf], X[0, nf:], X[1, nf:]
            rw = fx.reference_words(refs) if fx is not None else None
            for j in range(rows):
                zd, zd_dot, zd_ddot = refs[j]
                if fl is not None:
                    u[:nf], dhbuf[j, :nf] = fl.step(zf, vf, zd, zd_dot, zd_ddot)
                if fx is not None:
                    u[nf:], dhbuf[j, nf:], rawbuf[j] = fx.step(zx, vx, rw[j])
                ubuf[j] = u
                for q in range(sub):
                    p = j * sub + q
                    plant.step(u, d0[p], dm[p], d1[p])
                zbuf[j + 1] = X[0]
                vbuf[j + 1] = X[1]
            plant_steps += rows * sub
            zd_c = np.array([r[0] for r in refs])[:, None]
            zdd_c = np.array([r[1] for r in refs])[:, None]
            err = zbuf[:rows] - zd_c
            edot = vbuf[:rows] - zdd_c
            # run_closed_loop's divergence check: after each control period's plant steps,
            # the new state against that step's z_d, and the thrust
            post_e = zbuf[1:] - zd_c
            post_v = vbuf[1:]
            ok = (np.isfinite(post_e) & np.isfinite(post_v) & np.isfinite(ubuf)
                  & (np.abs(post_v) <= MAX_SPEED_M_S) & (np.abs(post_e) <= MAX_LENGTH_M))
            bad = alive & ~ok.all(axis=0)
            for i in np.flatnonzero(bad):
                r = int(np.argmin(ok[:, i]))
                failed[int(i)] = _diverged(scenarios[i], tc[r], post_e[r, i], post_v[r, i],
                                           ubuf[r, i])
                alive[i] = False
            if bad.any():
                # a diverged run goes on from a harmless state; its rows are never reported
                X[:, ~alive] = 0.0
            acc.add(k0, tc, err, edot, ubuf, dhbuf, dc)
            if hashes:
                cols = np.ascontiguousarray(rawbuf.T)
                for i, hsh in enumerate(hashes):
                    hsh.update(cols[i].tobytes())
            if on_chunk is not None:
                on_chunk((k0 + rows) / steps)
    wall = time.perf_counter() - t_start
    out: list[RunResult] = []
    for i, s in enumerate(scenarios):
        impl = "float" if i < nf else "fixed"
        base = {"scenario": s.name, "controller": impl, "law": law_of(s),
                "gamma": s.controller.gamma, "duration_s": sim.duration_s,
                "batch_size": n, "batch_wall_s": wall}
        if i in failed:
            out.append(RunResult(base, failed[i]))
            continue
        m = dict(base)
        m.update(acc.metrics(i, sim.control_dt_s))
        if i >= nf:
            m["u_sha256"] = hashes[i - nf].hexdigest()
        out.append(RunResult(m))
    return out


def _diverged(scenario: Scenario, t: float, e: float, v: float, u: float) -> str:
    """run_closed_loop's message for a run that failed the divergence check at t."""
    return (f"{scenario.source}: the plant diverged at t = {t:.3f} s "
            f"(error {e:.3g} m, z' = {v:.3g} m/s, u = "
            f"{u:.3g} N; bounds {MAX_LENGTH_M:g} m, {MAX_SPEED_M_S:g} m/s): "
            f"check plant.mass_kg, the gains and the rates")


def run_single(scenario: Scenario, impl: str) -> RunResult:
    """The single-run loop (afsmc.sim) for what the batch does not vectorise; any refusal or
    divergence is the run's error."""
    from afsmc.commands.common import make_controller
    from afsmc.errors import UserError
    from afsmc.metrics import compute_metrics
    from afsmc.sim import run_closed_loop

    base = {"scenario": scenario.name, "controller": impl, "law": law_of(scenario),
            "gamma": scenario.controller.gamma, "duration_s": scenario.sim.duration_s,
            "batch_size": 1}
    try:
        controller = make_controller(impl, scenario)
        try:
            with np.errstate(all="ignore"):
                trace = run_closed_loop(scenario, controller)
        finally:
            controller.close()
    except UserError as exc:
        return RunResult(base, " ".join(str(exc).split()))
    except (ArithmeticError, ValueError, RuntimeWarning) as exc:
        # a numerical failure of the run itself (the CLI's loop says "the run diverged")
        return RunResult(base, f"{scenario.source}: numerical failure "
                               f"({' '.join(str(exc).split())}): the run diverged")
    m = compute_metrics(trace, scenario, impl, "inprocess")
    for k in ("transport", "wall_s", "realtime_factor"):
        m.pop(k, None)
    m.update({"batch_size": 1, "batch_wall_s": trace.wall_s})
    return RunResult(m)


def run_many(jobs: Sequence[tuple[Scenario, str]],
             on_chunk: Callable[[float], None] | None = None) -> list[RunResult]:
    """Every (scenario, controller) job, results in order: the vectorised ones in one batch
    per signature, the others one by one with the single-run loop (supports() says which)."""
    results: list[RunResult | None] = [None] * len(jobs)
    groups: dict[tuple, list[int]] = {}
    for i, (s, impl) in enumerate(jobs):
        if supports(s, impl) is None:
            groups.setdefault(signature(s), []).append(i)
        else:
            results[i] = run_single(s, impl)
    for idx in groups.values():
        batch = run_batch([jobs[i][0] for i in idx], [jobs[i][1] for i in idx], on_chunk)
        for i, r in zip(idx, batch):
            results[i] = r
    return [r for r in results if r is not None]
