"""`afsmc paper`: the paper's two cases, AFSMC against SMC (gamma = 0), its five figures and a
Markdown table of the metrics."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from afsmc.commands.common import CONTROLLERS, make_controller
from afsmc.metrics import compute_metrics
from afsmc.output import write_run
from afsmc.scenario import load_scenario
from afsmc.sim import Trace, run_closed_loop

CASES = ("paper-known", "paper-uncertain")
LAWS = {"AFSMC": None, "SMC": 0.0}  # gamma override; None keeps the scenario's gamma
TABLE_COLUMNS = (
    ("rms_error_m", "RMS error [mm]", 1e3),
    ("max_error_late_m", "max error, 2nd half [mm]", 1e3),
    ("rms_u_N", "RMS u [N]", 1.0),
    ("max_abs_u_N", "max abs u [N]", 1.0),
    ("u_total_variation_N_per_s", "TV(u) [N/s]", 1.0),
    ("rms_dhat_error_N", "RMS d^-d, 2nd half [N]", 1.0),
    ("remark1_exits", "exits from Remark 1 region", 1),
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("paper", help="reproduce the paper's two cases, AFSMC vs SMC: figures and table")
    p.add_argument("--out", type=Path, default=Path("results/paper"), metavar="DIR")
    p.add_argument("--controller", choices=CONTROLLERS, default="float")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="override sim.duration_s")
    p.set_defaults(func=run)


def run_case(case: str, law: str, controller_kind: str, duration: float | None,
             out: Path) -> tuple[Trace, dict[str, Any]]:
    gamma = LAWS[law]
    overrides = [] if gamma is None else [f"controller.gamma={gamma}"]
    scenario = load_scenario(case, overrides, duration)
    controller = make_controller(controller_kind, scenario)
    try:
        trace = run_closed_loop(scenario, controller, progress=True,
                                label=f"{case} {law} {controller_kind}")
    finally:
        controller.close()
    metrics = compute_metrics(trace, scenario, controller_kind, "inprocess")
    metrics["law"] = law
    c = scenario.controller
    write_run(out / f"{case}-{law.lower()}", trace, metrics, c.phi / c.lambda_, with_figures=False)
    return trace, metrics


def markdown_table(rows: list[dict[str, Any]]) -> str:
    head = "| case | law | " + " | ".join(t for _, t, _ in TABLE_COLUMNS) + " |"
    sep = "|" + "---|" * (2 + len(TABLE_COLUMNS))
    lines = [head, sep]
    for m in rows:
        cells = [f"{m[k] * scale:.3f}" if isinstance(scale, float) else str(m[k])
                 for k, _, scale in TABLE_COLUMNS]
        lines.append(f"| {m['scenario']} | {m['law']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    traces: dict[tuple[str, str], Trace] = {}
    rows: list[dict[str, Any]] = []
    for case in CASES:
        for law in LAWS:
            trace, metrics = run_case(case, law, args.controller, args.duration, out)
            traces[case, law] = trace
            rows.append(metrics)
    known = load_scenario(CASES[0]).controller
    bound = known.phi / known.lambda_
    k_af, k_smc = traces["paper-known", "AFSMC"], traces["paper-known", "SMC"]
    u_af, u_smc = traces["paper-uncertain", "AFSMC"], traces["paper-uncertain", "SMC"]
    from afsmc import figures  # matplotlib: imported by the commands that draw, when they draw

    figs = [
        figures.depth_tracking([("AFSMC", k_af)], out / "fig2_depth_tracking.png",
                               "Fig. 2: depth tracking, known parameters"),
        figures.control_action([("AFSMC", k_af), ("SMC", k_smc)], out / "fig3_control_action.png",
                               "Fig. 3: control action, known parameters"),
        figures.tracking_error([("SMC", k_smc), ("AFSMC", k_af)], out / "fig4_tracking_error.png",
                               "Fig. 4: tracking error, AFSMC vs SMC, known parameters", bound),
        figures.disturbance_estimate([("AFSMC", k_af)], out / "fig5_disturbance_estimate.png",
                                     "Fig. 5: disturbance d and fuzzy estimate $\\hat d$"),
        figures.tracking_error([("SMC", u_smc), ("AFSMC", u_af)], out / "fig6_error_uncertain.png",
                               "Fig. 6: tracking error with uncertain parameters", bound),
    ]
    table = markdown_table(rows)
    (out / "metrics.md").write_text(
        f"# AFSMC vs SMC, paper cases ({args.controller} controller)\n\n"
        "Disturbance: 5 N sine at 0.1 Hz (the paper's shape is unknown; an assumption).\n\n"
        + table)
    (out / "metrics.json").write_text(json.dumps(rows, indent=2) + "\n")
    print(table, end="")
    print(f"wrote {out}/metrics.md, metrics.json, {len(figs)} figures and one folder per run")
    return 0
