"""Figures of merit of one run, computed from its trace alone."""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from afsmc.scenario import Scenario
from afsmc.sim import Trace


def u_sha256(u_raw: Sequence[int]) -> str:
    """SHA-256 over the raw thrust words, int32 little-endian, in order: two runs with the
    same digest commanded the same thrust bit for bit."""
    return hashlib.sha256(struct.pack(f"<{len(u_raw)}i", *u_raw)).hexdigest()


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


def late_window(trace: Trace, duration_s: float) -> np.ndarray:
    """Mask of the second half of the run, where transients are over."""
    return trace.t >= 0.5 * duration_s


def remark1_region(trace: Trace, scenario: Scenario) -> dict[str, Any]:
    """Remark 1: with the smooth law the error enters |s| <= phi, |z~| <= phi/lambda,
    |z~'| <= 2 phi and stays there. Reports when it first entered the error region and how
    many later samples left it (zero for a correct controller)."""
    c = scenario.controller
    inside = (np.abs(trace.error) <= c.phi / c.lambda_) & (np.abs(trace.error_dot) <= 2.0 * c.phi)
    if not inside.any():
        return {"remark1_entered": False, "remark1_entry_s": None, "remark1_exits": 0}
    first = int(np.argmax(inside))
    return {"remark1_entered": True, "remark1_entry_s": float(trace.t[first]),
            "remark1_exits": int(np.count_nonzero(~inside[first:]))}


def compute_metrics(trace: Trace, scenario: Scenario, controller_name: str, transport: str,
                    wall_s: float | None = None) -> dict[str, Any]:
    duration = scenario.sim.duration_s
    wall = trace.wall_s if wall_s is None else wall_s
    late = late_window(trace, duration)
    err = np.abs(trace.error)
    du = np.abs(np.diff(trace.u))
    metrics: dict[str, Any] = {
        "scenario": scenario.name,
        "controller": controller_name,
        "transport": transport,
        "gamma": scenario.controller.gamma,
        "law": law_of(scenario),
        "duration_s": duration,
        "control_steps": int(trace.t.size),
        "rms_error_m": _rms(trace.error),
        "max_error_m": float(err.max()) if err.size else 0.0,
        "max_error_late_m": float(err[late].max()) if late.any() else 0.0,
        "rms_u_N": _rms(trace.u),
        "max_abs_u_N": float(np.abs(trace.u).max()) if trace.u.size else 0.0,
        "u_total_variation_N_per_s": float(du.sum() / duration),
        "rms_dhat_error_N": _rms((trace.d_hat - trace.d)[late]),
        "rms_d_N": _rms(trace.d[late]),
        "wall_s": wall,
        "realtime_factor": duration / wall if wall > 0 else float("inf"),
    }
    metrics.update(remark1_region(trace, scenario))
    if trace.u_raw:
        metrics["u_sha256"] = u_sha256(trace.u_raw)
    if getattr(trace, "sensor", None) is not None:
        metrics.update(sensor_metrics(trace, scenario))
    return metrics


def law_of(scenario: Scenario) -> str:
    """The control law that ran: pid, smc (law "smc" or gamma = 0) or afsmc."""
    law = scenario.controller.law
    if law == "pid":
        return "pid"
    return "smc" if law == "smc" or scenario.controller.gamma == 0 else "afsmc"


def sensor_metrics(trace: Trace, scenario: Scenario) -> dict[str, Any]:
    """Sensor mode (issue 11): the board's estimate against the truth (second half), the ESC
    command's chattering, the time the command left the thrusters without thrust (inside the
    curve's dead band, neutral included), the delivered force against the commanded u."""
    from afsmc.sensor_mode import curve_of

    x = trace.sensor
    duration = scenario.sim.duration_s
    late = late_window(trace, duration)
    curve = curve_of(scenario)
    esc = x["esc_us"]
    dead = np.array([curve.thrust(float(w)) == 0.0 for w in esc])
    out: dict[str, Any] = {
        "mode": "sensor",
        "rms_depth_estimate_error_m": _rms((x["depth_est"] - trace.z)[late]),
        "rms_velocity_estimate_error_m_s": _rms((x["velocity_est"] - trace.velocity)[late]),
        "esc_us_total_variation_per_s": float(np.abs(np.diff(esc)).sum() / duration),
        "time_in_deadband_s": float(np.count_nonzero(dead) * scenario.sim.control_dt_s),
        "rms_thrust_tracking_error_N": _rms(x["u_delivered"] - trace.u),
    }
    if trace.esc_raw:
        out["esc_sha256"] = hashlib.sha256(struct.pack(f"<{len(trace.esc_raw)}H", *trace.esc_raw)).hexdigest()
    return out
