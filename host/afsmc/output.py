"""What a run leaves on disk: metrics.json, trace.csv and its figures."""

from __future__ import annotations

import json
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
    path.write_text(json.dumps({k: _json_safe(v) for k, v in metrics.items()}, indent=2) + "\n")


def write_trace(path: Path, trace: Trace) -> None:
    data = np.column_stack([getattr(trace, c) for c in TRACE_COLUMNS])
    np.savetxt(path, data, delimiter=",", header=",".join(TRACE_COLUMNS), comments="", fmt="%.9g")


def write_run(out_dir: Path | str, trace: Trace, metrics: dict[str, Any],
              phi_over_lambda: float | None = None, with_figures: bool = True) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_metrics(out / "metrics.json", metrics)
    write_trace(out / "trace.csv", trace)
    if with_figures:
        from afsmc import figures  # matplotlib is slow to import: only when drawing

        label = f"{metrics.get('controller', '?')}, {metrics.get('transport', '?')}"
        figures.run_figures(trace, out, label, phi_over_lambda)
    return out
