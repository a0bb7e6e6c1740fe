"""`afsmc laws SCENARIO --out DIR`: the AFSMC (fixed point), the classical SMC (fixed point,
gamma = 0) and the PID cascade users run today (float64, [pid]) on the same loop, the same
sensors and seed: laws.md, laws.json and one overlay figure of the error and ESC command."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from afsmc.commands.common import add_scenario_args, make_controller, scenario_from_args
from afsmc.metrics import compute_metrics
from afsmc.output import _json_safe
from afsmc.sim import run_closed_loop

LAWS = (("afsmc", "fixed"), ("smc", "fixed"), ("pid", "float"))
COLUMNS = (("rms_error_m", "RMS error [mm]", 1e3), ("max_error_late_m", "late max error [mm]", 1e3),
           ("u_total_variation_N_per_s", "TV(u) [N/s]", 1.0), ("rms_u_N", "RMS u [N]", 1.0),
           ("esc_us_total_variation_per_s", "TV(ESC) [us/s]", 1.0),
           ("time_in_deadband_s", "in dead band [s]", 1.0),
           ("rms_thrust_tracking_error_N", "RMS delivered - u [N]", 1.0),
           ("rms_depth_estimate_error_m", "RMS depth estimate error [mm]", 1e3),
           ("rms_velocity_estimate_error_m_s", "RMS rate estimate error [mm/s]", 1e3))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("laws", help="AFSMC, SMC and PID on the same loop: a table and a figure")
    add_scenario_args(p, "results/laws")
    p.add_argument("--no-figures", action="store_true", help="write laws.md and laws.json only")
    p.set_defaults(func=run)


def run_laws(scenario) -> tuple[list[dict], list]:
    rows, traces = [], []
    for law, kind in LAWS:
        sc = replace(scenario, controller=replace(scenario.controller, law=law))
        ctrl = make_controller(kind, sc)
        try:
            tr = run_closed_loop(sc, ctrl, progress=True, label=f"{sc.name} {law} ({kind})")
        finally:
            ctrl.close()
        m = compute_metrics(tr, sc, kind, "inprocess")
        rows.append(m)
        traces.append((f"{law.upper()} ({kind})", tr))
    return rows, traces


def table(rows: list[dict]) -> str:
    head = ["law", "controller"] + [c[1] for c in COLUMNS if c[0] in rows[0]]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in rows:
        cells = [m["law"].upper(), m["controller"]]
        for key, _, scale in COLUMNS:
            if key in rows[0]:
                v = m.get(key)
                cells.append("n/a" if v is None else f"{v * scale:.3f}")
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def run(args: argparse.Namespace) -> int:
    scenario = scenario_from_args(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, traces = run_laws(scenario)
    keep = ("scenario", "law", "controller", "duration_s", "u_sha256", "esc_sha256") + tuple(c[0] for c in COLUMNS)
    data = {"scenario": scenario.name, "laws": [{k: m.get(k) for k in keep if k in m} for m in rows]}
    (out / "laws.json").write_text(json.dumps(_json_safe(data), indent=2) + "\n")
    md = (f"# {scenario.name}: AFSMC, SMC and PID on the same loop\n\n"
          f"{scenario.description}\n\nSame plant, sensors, seed and disturbance; AFSMC and SMC in "
          f"the board's fixed point, PID in float64 on the same estimator. Late = second half.\n\n"
          + table(rows))
    (out / "laws.md").write_text(md)
    if not args.no_figures:
        from afsmc import figures

        figures.laws_overlay(traces, out / "laws.png", f"{scenario.name}: error and ESC command by law")
    print(table(rows))
    print(f"wrote {out}/laws.md, laws.json" + ("" if args.no_figures else ", laws.png"))
    return 0
