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


def run_figures(trace: Trace, out_dir: Path, label: str,
                phi_over_lambda: float | None = None) -> list[Path]:
    """The four figures of one run."""
    runs = [(label, trace)]
    return [
        depth_tracking(runs, out_dir / "depth.png", f"Depth tracking ({label})"),
        control_action(runs, out_dir / "control.png", f"Control action ({label})"),
        tracking_error(runs, out_dir / "error.png", f"Tracking error ({label})", phi_over_lambda),
        disturbance_estimate(runs, out_dir / "disturbance.png", f"Disturbance estimate ({label})"),
    ]
