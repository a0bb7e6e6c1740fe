"""`afsmc compare SCENARIO`: the fixed-point firmware (in process) against the float64
reference, open loop and closed loop; writes compare.json and overlay figures.

Open loop: one closed-loop run of the float reference gives the state sequence; it is
quantised once with the boundary quantisation (afsmc.firmware.convert.quantise_input) and
both controllers, fresh, are fed that same quantised sequence (the float one gets the exact
SI values of the quantised words), so the differences are the firmware's arithmetic alone.
Closed loop: each controller in its own loop with the same plant and disturbance."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from afsmc.commands.common import add_scenario_args, scenario_from_args
from afsmc.controller import ControlInput
from afsmc.firmware import FixedController, quantise_input
from afsmc.firmware.convert import dequantise_input
from afsmc.reference import FloatController
from afsmc.scenario import Scenario
from afsmc.sim import Trace, run_closed_loop

GOALS = {"max_abs_du_N": 1e-3, "rms_error_rel_diff": 0.01, "saturation_events": 0}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="fixed-point firmware against the float reference "
                                       "(open and closed loop)")
    add_scenario_args(p, "results/compare")
    p.add_argument("--no-figures", action="store_true", help="write compare.json only")
    p.set_defaults(func=run)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


def _open_loop_result(trace: Trace, fix, u, s, d, extra: dict[str, float] | None = None) -> dict[str, Any]:
    """The open-loop figures of (float, fixed) series of u, s and d^ on the trace's times;
    `extra` adds mode-specific metrics after the shared ones."""
    (u_f, u_x), (s_f, s_x), (d_f, d_x) = u, s, d
    du = u_x - u_f
    sig, noise = float(np.sum(np.square(u_f))), float(np.sum(np.square(du)))
    snr = math.inf if noise == 0.0 else 10.0 * math.log10(sig / noise) if sig > 0 else -math.inf
    metrics = {
        "max_abs_du_N": float(np.max(np.abs(du))),
        "rms_du_N": _rms(du),
        "snr_u_dB": snr,
        "max_abs_ds": float(np.max(np.abs(s_x - s_f))),
        "max_abs_ddhat_N": float(np.max(np.abs(d_x - d_f))),
        **(extra or {}),
        "worst_du_t_s": float(trace.t[int(np.argmax(np.abs(du)))]),
    }
    return {
        "metrics": metrics,
        "sat_events": fix.sat_events(),
        "series": {"t": trace.t, "u_float": u_f, "u_fixed": u_x, "d_float": d_f, "d_fixed": d_x},
    }


def open_loop_sensor(scenario: Scenario, trace: Trace) -> dict[str, Any]:
    """Sensor mode: both controllers (the board's modules in process, their float64
    references) on the same raw sensor words, those of the float run. The differences are the
    firmware's arithmetic, including the compensation's integer rounding (up to 0.1 mbar, about
    1 mm of depth, which the AFSMC's boundary layer turns into tenths of a newton)."""
    from afsmc.sensor_mode import SensorFixedController, SensorFloatController, sensor_inputs

    flt, fix = SensorFloatController(scenario), SensorFixedController(scenario)
    words = sensor_inputs(trace)
    n = len(words)
    u_f, u_x, s_f, s_x, d_f, d_x, e_f, e_x = (np.empty(n) for _ in range(8))
    for k, w in enumerate(words):
        a, b = flt.step_sensor(w), fix.step_sensor(w)
        u_f[k], u_x[k], s_f[k], s_x[k], d_f[k], d_x[k] = (a.u_N, b.u_N, a.s_m_s, b.s_m_s,
                                                          a.d_hat_N, b.d_hat_N)
        e_f[k], e_x[k] = a.esc_us, b.esc_us
    return _open_loop_result(trace, fix, (u_f, u_x), (s_f, s_x), (d_f, d_x),
                             {"max_abs_desc_us": float(np.max(np.abs(e_x - e_f)))})


def open_loop(scenario: Scenario, trace: Trace) -> dict[str, Any]:
    """Both controllers on the same quantised state sequence taken from `trace`."""
    if scenario.sensor_mode:
        return open_loop_sensor(scenario, trace)
    flt = FloatController(scenario)
    fix = FixedController(scenario)
    n = trace.t.size
    u_f, u_x, s_f, s_x, d_f, d_x = (np.empty(n) for _ in range(6))
    for k in range(n):
        inp = ControlInput(t_s=float(trace.t[k]), z_m=float(trace.z[k]),
                           z_dot_m_s=float(trace.velocity[k]), z_d_m=float(trace.z_d[k]),
                           z_d_dot_m_s=float(trace.z_d_dot[k]), z_d_ddot_m_s2=float(trace.z_d_ddot[k]))
        q = dequantise_input(quantise_input(inp), inp.t_s)
        a = flt.step(q)
        b = fix.step(q)
        u_f[k], u_x[k], s_f[k], s_x[k], d_f[k], d_x[k] = (a.u_N, b.u_N, a.s_m_s, b.s_m_s,
                                                          a.d_hat_N, b.d_hat_N)
    return _open_loop_result(trace, fix, (u_f, u_x), (s_f, s_x), (d_f, d_x))


def closed_loop(scenario: Scenario, float_trace: Trace) -> dict[str, Any]:
    from afsmc.commands.common import make_controller

    fix = make_controller("fixed", scenario)   # the sensor mode's in sensor mode
    try:
        tx = run_closed_loop(scenario, fix, progress=True, label=f"{scenario.name} fixed")
    finally:
        fix.close()
    late = float_trace.t >= 0.5 * scenario.sim.duration_s
    rf, rx = _rms(float_trace.error), _rms(tx.error)
    lf = float(np.max(np.abs(float_trace.error[late]))) if late.any() else 0.0
    lx = float(np.max(np.abs(tx.error[late]))) if late.any() else 0.0
    return {
        "metrics": {
            "rms_error_float_m": rf,
            "rms_error_fixed_m": rx,
            "rms_error_rel_diff": abs(rx - rf) / rf if rf > 0 else 0.0,
            "max_error_late_float_m": lf,
            "max_error_late_fixed_m": lx,
            "max_error_late_rel_diff": abs(lx - lf) / lf if lf > 0 else 0.0,
        },
        "sat_events": fix.sat_events(),
        "trace": tx,
    }


def compare(scenario: Scenario) -> tuple[dict[str, Any], dict[str, Any]]:
    """(compare.json content, data for the figures)."""
    from afsmc.commands.common import make_controller

    flt = make_controller("float", scenario)
    tf = run_closed_loop(scenario, flt, progress=True, label=f"{scenario.name} float")
    ol = open_loop(scenario, tf)
    cl = closed_loop(scenario, tf)
    total = sum(ol["sat_events"].values()) + sum(cl["sat_events"].values())
    result = {
        "scenario": scenario.name,
        "duration_s": scenario.sim.duration_s,
        "control_steps": int(tf.t.size),
        "open_loop": ol["metrics"],
        "closed_loop": cl["metrics"],
        "saturation_events": total,
        "saturation_events_by_variable": {"open_loop": ol["sat_events"],
                                          "closed_loop": cl["sat_events"]},
    }
    values = {"max_abs_du_N": ol["metrics"]["max_abs_du_N"],
              "rms_error_rel_diff": cl["metrics"]["rms_error_rel_diff"],
              "saturation_events": total}
    # sensor mode: the open-loop thrust differs by the compensation's 0.1 mbar rounding, by
    # design (see open_loop_sensor); its goal is the closed loop's
    goals = {k: g for k, g in GOALS.items() if not (scenario.sensor_mode and k == "max_abs_du_N")}
    result["mode"] = "sensor" if scenario.sensor_mode else "state"
    result["goals"] = {k: {"value": values[k], "goal": g, "met": values[k] <= g}
                       for k, g in goals.items()}
    return result, {"float": tf, "fixed": cl["trace"], "open": ol["series"]}


def write_figures(out: Path, data: dict[str, Any], name: str) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    o = data["open"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(o["t"], o["u_float"], lw=1.0, label="float64")
    a1.plot(o["t"], o["u_fixed"], "--", lw=0.8, label="fixed")
    a1.set(ylabel="u [N]", title=f"{name}: open loop, same quantised states")
    a1.legend(loc="upper right")
    a1.grid(alpha=0.3)
    a2.plot(o["t"], (o["u_fixed"] - o["u_float"]) * 1e3, lw=0.6)
    a2.set(xlabel="time [s]", ylabel="u fixed - float [mN]")
    a2.grid(alpha=0.3)
    paths.append(out / "compare_open_loop_u.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    tf, tx = data["float"], data["fixed"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(tf.t, tf.error * 1e3, lw=1.0, label="float64")
    a1.plot(tx.t, tx.error * 1e3, "--", lw=0.8, label="fixed")
    a1.set(ylabel="tracking error [mm]", title=f"{name}: closed loop")
    a1.legend(loc="upper right")
    a1.grid(alpha=0.3)
    a2.plot(tf.t, tf.d, "k", lw=0.8, label="d")
    a2.plot(tf.t, tf.d_hat, lw=1.0, label="d^ float64")
    a2.plot(tx.t, tx.d_hat, "--", lw=0.8, label="d^ fixed")
    a2.set(xlabel="time [s]", ylabel="force [N]")
    a2.legend(loc="upper right")
    a2.grid(alpha=0.3)
    paths.append(out / "compare_closed_loop.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def _json_safe(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    return v


def run(args: argparse.Namespace) -> int:
    scenario = scenario_from_args(args)
    result, data = compare(scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(_json_safe(result), indent=2) + "\n")
    if not args.no_figures:
        write_figures(out, data, scenario.name)
    summary = {"scenario": result["scenario"], **{k: v["value"] for k, v in result["goals"].items()},
               "goals_met": all(v["met"] for v in result["goals"].values())}
    print(json.dumps(_json_safe(summary)))
    print(f"wrote {out}/compare.json" + ("" if args.no_figures else " and figures"))
    return 0
