"""What a run leaves on disk: metrics.json, trace.csv and its figures."""

from __future__ import annotations

import json
import os
import math
from pathlib import Path
from typing import Any

import numpy as np

from afsmc.sim import TRACE_COLUMNS, Trace


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_metrics(path: Path, metrics: dict[str, Any]) -> None:
    """Whole or not at all (a temporary file renamed): a reader that sees metrics.json reads
    all of it."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({k: _json_safe(v) for k, v in metrics.items()}, indent=2) + "\n")
    os.replace(tmp, path)


def write_trace(path: Path, trace: Trace) -> None:
    data = np.column_stack([getattr(trace, c) for c in TRACE_COLUMNS])
    np.savetxt(path, data, delimiter=",", header=",".join(TRACE_COLUMNS), comments="", fmt="%.9g")


def read_trace(path: Path) -> Trace:
    """A trace.csv written by write_trace, back as a Trace: what the figures draw (trace.csv
    holds neither the raw thrust words nor the reference's derivatives: those stay empty)."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    if header != list(TRACE_COLUMNS):
        raise ValueError(f"{path}: not a trace (columns {header[:4]}...)")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    empty = np.zeros(0)
    return Trace(**{c: data[:, i] for i, c in enumerate(TRACE_COLUMNS)},
                 z_d_dot=empty, z_d_ddot=empty)


def draw_figures(out: Path, trace: Trace, metrics: dict[str, Any],
                 phi_over_lambda: float | None) -> list[Path]:
    from afsmc import figures  # matplotlib is slow to import: only when drawing

    label = f"{metrics.get('controller', '?')}, {metrics.get('transport', '?')}"
    paths = figures.run_figures(trace, out, label, phi_over_lambda)
    if metrics.get("faults"):
        paths.append(figures.fault_error(trace, out / "error_faults.png", metrics["faults"],
                                         f"Tracking error with faults ({label})", phi_over_lambda))
    return paths


def write_run(out_dir: Path | str, trace: Trace, metrics: dict[str, Any],
              phi_over_lambda: float | None = None, with_figures: bool = True) -> Path:
    """metrics.json is written after trace.csv: once it exists, the run's results are whole
    (afsmc sil draws a VM case's figures as soon as it appears)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_trace(out / "trace.csv", trace)
    write_metrics(out / "metrics.json", metrics)
    if with_figures:
        draw_figures(out, trace, metrics, phi_over_lambda)
    return out
