"""PNG figures of runs (matplotlib, no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from afsmc.sim import Trace  # noqa: E402

Series = tuple[str, Trace]


def _save(fig: "plt.Figure", path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def depth_tracking(runs: Sequence[Series], path: Path, title: str = "Depth tracking") -> Path:
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(runs[0][1].t, runs[0][1].z_d, "k--", lw=1.2, label="desired $z_d$")
    for label, tr in runs:
        ax.plot(tr.t, tr.z, lw=1.0, label=f"{label} $z$")
    ax.invert_yaxis()  # depth positive down: deeper is lower on the page
    ax.set(xlabel="time [s]", ylabel="depth [m]", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", framealpha=0.9)
    return _save(fig, path)


def control_action(runs: Sequence[Series], path: Path, title: str = "Control action") -> Path:
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, tr in runs:
        ax.plot(tr.t, tr.u, lw=0.8, label=label)
    ax.set(xlabel="time [s]", ylabel="thrust u [N]", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", framealpha=0.9)
    return _save(fig, path)


def tracking_error(runs: Sequence[Series], path: Path, title: str = "Tracking error",
                   phi_over_lambda: float | None = None) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, tr in runs:
        ax.plot(tr.t, tr.error * 1e3, lw=0.9, label=label)
    if phi_over_lambda is not None:
        for sgn in (1, -1):
            ax.axhline(sgn * phi_over_lambda * 1e3, color="grey", ls=":", lw=1,
                       label="Remark 1 bound $\\phi/\\lambda$" if sgn > 0 else None)
    ax.set(xlabel="time [s]", ylabel="error $\\tilde z$ [mm]", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", framealpha=0.9)
    return _save(fig, path)


def disturbance_estimate(runs: Sequence[Series], path: Path,
                         title: str = "Disturbance and its fuzzy estimate") -> Path:
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(runs[0][1].t, runs[0][1].d, "k--", lw=1.2, label="disturbance $d$")
    for label, tr in runs:
        ax.plot(tr.t, tr.d_hat, lw=0.9, label=f"{label} $\\hat d$")
    ax.set(xlabel="time [s]", ylabel="force [N]", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", framealpha=0.9)
    return _save(fig, path)


def estimate_vs_truth(trace: Trace, path: Path, title: str) -> Path:
    """Sensor mode: the board's depth and rate estimate against the plant's truth."""
    x = trace.sensor
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(trace.t, (x["depth_est"] - trace.z) * 1e3, lw=0.6)
    a1.set(ylabel="depth estimate - truth [mm]", title=title)
    a1.grid(alpha=0.3)
    a2.plot(trace.t, (x["velocity_est"] - trace.velocity) * 1e3, lw=0.6)
    a2.set(xlabel="time [s]", ylabel="rate estimate - truth [mm/s]")
    a2.grid(alpha=0.3)
    return _save(fig, path)


def commanded_vs_delivered(trace: Trace, path: Path, title: str) -> Path:
    """Sensor mode: the AFSMC's u, the force the thrusters delivered, the ESC command."""
    x = trace.sensor
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(trace.t, trace.u, lw=0.8, label="commanded u")
    a1.plot(trace.t, x["u_delivered"], lw=0.8, label="delivered")
    a1.set(ylabel="force [N]", title=title)
    a1.legend(loc="upper right")
    a1.grid(alpha=0.3)
    a2.plot(trace.t, x["esc_us"], lw=0.6)
    a2.axhspan(1464, 1532, color="0.85", label="T200 dead band")
    a2.set(xlabel="time [s]", ylabel="ESC command [us]")
    a2.legend(loc="upper right")
    a2.grid(alpha=0.3)
    return _save(fig, path)


def laws_overlay(runs: Sequence[Series], path: Path, title: str) -> Path:
    """`afsmc laws`: tracking error and ESC command of each law on the same loop."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for label, tr in runs:
        a1.plot(tr.t, tr.error * 1e3, lw=0.8, label=label)
        if tr.sensor is not None:
            a2.plot(tr.t, tr.sensor["esc_us"], lw=0.5, label=label)
    a1.set(ylabel="tracking error [mm]", title=title)
    a1.legend(loc="upper right")
    a1.grid(alpha=0.3)
    a2.set(xlabel="time [s]", ylabel="ESC command [us]")
    a2.legend(loc="upper right")
    a2.grid(alpha=0.3)
    return _save(fig, path)


def run_figures(trace: Trace, out_dir: Path, label: str,
                phi_over_lambda: float | None = None) -> list[Path]:
    """The four figures of one run (six in sensor mode: the estimate, the force delivered)."""
    runs = [(label, trace)]
    extra = []
    if getattr(trace, "sensor", None) is not None:
        extra = [estimate_vs_truth(trace, out_dir / "estimate.png", f"Board estimate ({label})"),
                 commanded_vs_delivered(trace, out_dir / "thrust.png",
                                        f"Commanded and delivered force ({label})")]
    return extra + [
        depth_tracking(runs, out_dir / "depth.png", f"Depth tracking ({label})"),
        control_action(runs, out_dir / "control.png", f"Control action ({label})"),
        tracking_error(runs, out_dir / "error.png", f"Tracking error ({label})", phi_over_lambda),
        disturbance_estimate(runs, out_dir / "disturbance.png", f"Disturbance estimate ({label})"),
    ]


def fault_error(trace: Trace, path: Path, faults: dict, title: str = "Tracking error with faults",
                phi_over_lambda: float | None = None) -> Path:
    """The error plot with the fault windows shaded (outage, bus-off), board resets and the
    host's events (FAILSAFE seen, re-armed) marked, and the recovery threshold (2x the
    fault-free late max error)."""
    windows = faults.get("windows", [])
    fig, axes = plt.subplots(2 if windows else 1, 1, figsize=(9, 7 if windows else 4.2),
                             squeeze=False)
    ax = axes[0][0]
    _fault_panel(ax, trace, faults, phi_over_lambda)
    ax.set_title(title)
    ax.legend(loc="upper right", framealpha=0.9, fontsize=8)
    if windows:  # the first window up close: the trip, the hold, the re-arm
        w = windows[0]
        zx = axes[1][0]
        lo, hi = w["start_s"] - 0.2, max(w["end_s"], w["start_s"]) + 1.0
        _fault_panel(zx, trace, faults, phi_over_lambda)
        zx.set_xlim(lo, hi)
        sel = (trace.t >= lo) & (trace.t <= hi)
        if sel.any():
            e = trace.error[sel] * 1e3
            pad = 0.2 * (float(e.max() - e.min()) or 1.0)
            zx.set_ylim(float(e.min()) - pad, float(e.max()) + pad)
        zx.set_title(f"{w['kind'].replace('_', ' ')} at {w['start_s']:g} s, up close")
    return _save(fig, path)


def _fault_panel(ax, trace: Trace, faults: dict, phi_over_lambda: float | None) -> None:
    ax.plot(trace.t, trace.error * 1e3, lw=0.8, color="C0", label="error with faults")
    colours = {"outage": "C3", "bus_off": "C1"}
    seen: set[str] = set()
    for w in faults.get("windows", []):
        kind = w["kind"]
        lab = None if kind in seen else kind.replace("_", " ")
        seen.add(kind)
        if w["end_s"] > w["start_s"]:
            ax.axvspan(w["start_s"], w["end_s"], color=colours.get(kind, "C4"), alpha=0.3, label=lab)
        else:
            ax.axvline(w["start_s"], color="C4", lw=1.2, ls="--", label=lab)
    marks = {"failsafe_seen": ("C3", "v", "FAILSAFE seen"), "rearmed": ("C2", "^", "re-armed")}
    for ev in faults.get("events", []):
        m = marks.get(ev["event"])
        if m is None:
            continue
        lab = None if ev["event"] in seen else m[2]
        seen.add(ev["event"])
        ax.plot([ev["t_s"]], [0.0], marker=m[1], color=m[0], ms=7, ls="none", label=lab)
    thr = faults.get("recover_threshold_m")
    if thr:
        for sgn in (1, -1):
            ax.axhline(sgn * thr * 1e3, color="grey", ls=":", lw=1,
                       label="2x fault-free late max error" if sgn > 0 else None)
    if phi_over_lambda is not None:
        for sgn in (1, -1):
            ax.axhline(sgn * phi_over_lambda * 1e3, color="k", ls="--", lw=0.6, alpha=0.5,
                       label="$\\phi/\\lambda$" if sgn > 0 else None)
    ax.set(xlabel="time [s]", ylabel="error $\\tilde z$ [mm]")
    ax.grid(alpha=0.3)
