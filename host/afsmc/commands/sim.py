"""`afsmc sim`: one scenario, one in-process controller, metrics + trace + figures."""

from __future__ import annotations

import argparse
import json
import sys

from afsmc.commands.common import CONTROLLERS, add_scenario_args, make_controller, scenario_from_args
from afsmc.metrics import compute_metrics
from afsmc.output import write_run
from afsmc.sim import run_closed_loop


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="run a scenario in process (float reference or fixed-point firmware)")
    add_scenario_args(p, "results/sim")
    p.add_argument("--controller", choices=CONTROLLERS, default="float")
    p.add_argument("--no-figures", action="store_true", help="write metrics and trace only")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    scenario = scenario_from_args(args)
    if scenario.faults.active:
        print(f"afsmc sim: {scenario.name}: its [faults] ({', '.join(scenario.faults.given)}) are "
              f"not injected in process: they act on the link and on the board's sensor "
              f"(afsmc sil)", file=sys.stderr)
    args.out.mkdir(parents=True, exist_ok=True)  # fail on an unwritable --out before the run
    controller = make_controller(args.controller, scenario)
    try:
        trace = run_closed_loop(scenario, controller, progress=True,
                                label=f"{scenario.name} {args.controller}")
    finally:
        controller.close()
    metrics = compute_metrics(trace, scenario, args.controller, "inprocess")
    c = scenario.controller
    write_run(args.out, trace, metrics, c.phi / c.lambda_, with_figures=not args.no_figures)
    print(json.dumps({k: metrics[k] for k in ("scenario", "controller", "rms_error_m",
                                              "max_error_late_m", "realtime_factor")}))
    print(f"wrote {args.out}/metrics.json, trace.csv and figures")
    return 0
