"""The `faults` object of a SIL run's metrics.json: what was injected, what the board counted,
what the host saw and did, and what it cost the depth error, window by window."""

from __future__ import annotations

from typing import Any

import numpy as np

from afsmc.faultspec import FaultConfig

# the board's counters that faults move (CAN and MAVLink names; a link reports its own)
BOARD_COUNTERS = ("drop_stale_seq", "drop_repeated_seq", "drop_unpaired", "drop_out_of_range",
                  "drop_bad_length", "drop_unknown_id", "watchdog_trips", "setpoint_stale",
                  "bus_errors", "bus_off", "link_lost", "rx_ok", "steps",
                  "link_rx_bad_crc", "link_rx_garbage", "link_rx_replay", "link_rx_unknown_id",
                  "link_rx_bad_value")


def fault_windows(cfg: FaultConfig) -> list[dict[str, Any]]:
    """The timed faults as windows [start, end) (a board reset is an instant)."""
    out = [{"kind": "outage", "start_s": w.start_s, "end_s": w.end_s} for w in cfg.outage]
    out += [{"kind": "bus_off", "start_s": w.start_s, "end_s": w.end_s} for w in cfg.bus_off]
    out += [{"kind": "board_reset", "start_s": at, "end_s": at} for at in cfg.board_reset]
    out += [{"kind": f.kind, "start_s": f.window.start_s, "end_s": f.window.end_s}
            for f in cfg.sensor]
    return sorted(out, key=lambda w: w["start_s"])


def window_costs(t: np.ndarray, err: np.ndarray, windows: list[dict[str, Any]],
                 threshold_m: float, run_end_s: float) -> list[dict[str, Any]]:
    """For each window: the worst |error| during it and after it (until the next window or the
    end of the run), and the time from its end until |error| is within threshold_m and stays
    there up to that point (None: it never came back within the run)."""
    a = np.abs(err)
    out = []
    for i, w in enumerate(windows):
        nxt = windows[i + 1]["start_s"] if i + 1 < len(windows) else run_end_s + 1.0
        during = (t >= w["start_s"]) & (t < max(w["end_s"], w["start_s"] + 1e-12))
        after = (t >= w["end_s"]) & (t < nxt)
        row = dict(w)
        row["max_error_during_m"] = float(a[during].max()) if during.any() else None
        row["max_error_after_m"] = float(a[after].max()) if after.any() else None
        rec = None
        if after.any():
            idx = np.flatnonzero(after)
            over = idx[a[idx] > threshold_m]
            if over.size == 0:
                rec = 0.0
            elif over[-1] < idx[-1]:
                rec = float(t[over[-1] + 1] - w["end_s"])
        row["recover_s"] = rec
        out.append(row)
    return out


def faults_object(cfg: FaultConfig, ctrl, trace, fault_free: dict[str, Any],
                  report_end, dt_s: float, sensor_mode: bool = False) -> dict[str, Any]:
    """The `faults` object of a run with link faults (and, in the sensor mode, sensor faults
    too: then `injected.sensor` and the board's sensor counters as well)."""
    st = ctrl.stats
    threshold = 2.0 * fault_free["max_error_late_m"]
    windows = window_costs(trace.t, trace.error, fault_windows(cfg), threshold,
                           float(trace.t[-1]) if trace.t.size else 0.0)
    counters = report_end.counters if report_end is not None else {}
    names = BOARD_COUNTERS + (SENSOR_COUNTERS[:4] if sensor_mode else ())
    board = {k: int(counters[k]) for k in names if k in counters}
    injected = ctrl.injected()
    sensor = {k: v for k, v in (getattr(trace, "sensor_faults_injected", None) or {}).items() if v}
    if sensor:
        injected["sensor"] = sensor
    probes = [e for e in st.events if e["event"] == "failsafe_probe"]
    rms = float(np.sqrt(np.mean(np.square(trace.error)))) if trace.t.size else 0.0
    return {
        "config": cfg.describe(),
        "injected": injected,
        "board_counted": board,
        "board_counted_note": ("the board's counters at the end of the run"
                               + (" (since its last restart)" if cfg.board_reset else "")),
        "host": {
            "replies_expected": st.replies_expected,
            "replies_unexpected": st.replies_unexpected,
            "corrupt_caught_by_crc": st.corrupt_caught,
            "corrupt_undetected": st.corrupt_undetected,
            "esc_hold_steps": st.esc_hold_steps,
            "esc_neutral_steps": st.esc_neutral_steps,
            "esc_stale_ignored": st.esc_stale_ignored,
            "watchdog_probes": st.probes,
        },
        "failsafe": {
            "entries_seen": st.failsafe_entries,
            "time_s": st.failsafe_steps * dt_s,
            "time_not_armed_s": st.not_armed_steps * dt_s,
            "board_watchdog_trips": board.get("watchdog_trips"),
            "after_last_sample_s": [p["after_last_sample_s"] for p in probes],
            "board_time_s": [p["board_time_s"] for p in probes],
        },
        "rearms": st.rearms,
        "reconfigures": st.reconfigures,
        "board_resets": st.board_resets,
        "disarmed_seen": st.disarmed_seen,
        "windows": windows,
        "recover_threshold_m": threshold,
        "fault_free": {k: fault_free.get(k) for k in ("rms_error_m", "max_error_late_m", "u_sha256")},
        "rms_error_ratio": rms / fault_free["rms_error_m"] if fault_free.get("rms_error_m") else None,
        "events": st.events[:200],
    }


# the board's counters that sensor faults move (both links report them under these names)
SENSOR_COUNTERS = ("baro_rejected", "baro_stuck", "baro_implausible", "sensor_lost",
                   "watchdog_trips", "steps")


def failsafe_spans(changes: list[tuple[float, str]], run_end_s: float) -> list[tuple[float, float]]:
    """[start, end) of each stretch the board answered FAILSAFE, from the mode changes the host
    saw ((t, mode), in order); one still open at the end closes at run_end_s."""
    spans, start = [], None
    for t, mode in changes:
        if mode == "FAILSAFE" and start is None:
            start = t
        elif mode != "FAILSAFE" and start is not None:
            spans.append((start, t))
            start = None
    if start is not None:
        spans.append((start, run_end_s))
    return spans


def sensor_faults_object(cfg: FaultConfig, ctrl, trace, fault_free: dict[str, Any],
                         report_end) -> dict[str, Any]:
    """The `faults` object of a run with sensor faults only (the link is perfect): what the
    sensor was made to do, what the board refused and when it gave up (FAILSAFE)."""
    dt = float(trace.t[1] - trace.t[0]) if trace.t.size > 1 else 0.0
    end = float(trace.t[-1]) + dt if trace.t.size else 0.0
    threshold = 2.0 * fault_free["max_error_late_m"]
    counters = report_end.counters if report_end is not None else {}
    spans = failsafe_spans(ctrl.mode_changes, end)
    rms = float(np.sqrt(np.mean(np.square(trace.error)))) if trace.t.size else 0.0
    return {
        "config": cfg.describe(),
        "injected": {"sensor": {k: v for k, v in (trace.sensor_faults_injected or {}).items() if v}},
        "board_counted": {k: int(counters[k]) for k in SENSOR_COUNTERS if k in counters},
        "board_counted_note": "the board's counters at the end of the run",
        "failsafe": {
            "entries_seen": len(spans),
            "time_s": sum(b - a for a, b in spans),
            "at_s": [a for a, _ in spans],
        },
        "rearms": len(ctrl.rearms),
        "rearm_at_s": list(ctrl.rearms),
        "rearm": cfg.rearm,
        "windows": window_costs(trace.t, trace.error, fault_windows(cfg), threshold, end - dt),
        "recover_threshold_m": threshold,
        "fault_free": {k: fault_free.get(k) for k in ("rms_error_m", "max_error_late_m", "u_sha256")},
        "rms_error_ratio": rms / fault_free["rms_error_m"] if fault_free.get("rms_error_m") else None,
    }


def realtime_faults_object(cfg: FaultConfig, rt, ctrl, trace, fault_free: dict[str, Any],
                           report_end) -> dict[str, Any]:
    """The `faults` object of a realtime run with link faults (afsmc.transport.realtime_faults):
    what was injected (per kind and direction), the delays applied (ms), what the board
    counted, the host's late replies (a step that used an older reply), FAILSAFE, and the
    error's cost against the in-process fault-free run."""
    dt = float(trace.t[1] - trace.t[0]) if trace.t.size > 1 else 0.0
    end = float(trace.t[-1]) + dt if trace.t.size else 0.0
    threshold = 2.0 * fault_free["max_error_late_m"]
    counters = report_end.counters if report_end is not None else {}
    rms = float(np.sqrt(np.mean(np.square(trace.error)))) if trace.t.size else 0.0
    return {
        "config": cfg.describe(),
        "sil_mode": "realtime",
        "injected": rt.injected(),
        "delay_applied_ms": rt.delay_stats(),
        "board_counted": {k: int(counters[k]) for k in BOARD_COUNTERS if k in counters},
        "board_counted_note": "the board's counters at the end of the run",
        "host": {"samples_sent": rt.sent, "replies_seen": rt.replies_seen,
                 "late_replies": ctrl.late_replies, "esc_neutral_steps": ctrl.esc_neutral_steps},
        # a realtime board not ARMED sends no THRUST: the mode of the last one it sent
        "failsafe": {"board_watchdog_trips": int(counters.get("watchdog_trips", 0)),
                     "last_reply_mode": str(ctrl.last_mode)},
        "windows": window_costs(trace.t, trace.error, fault_windows(cfg), threshold, end - dt),
        "recover_threshold_m": threshold,
        "fault_free": {k: fault_free.get(k) for k in ("rms_error_m", "max_error_late_m", "u_sha256")},
        "rms_error_ratio": rms / fault_free["rms_error_m"] if fault_free.get("rms_error_m") else None,
    }
