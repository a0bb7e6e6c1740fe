"""`afsmc campaign SPEC`: Monte Carlo and grid sweeps of closed-loop runs on dask.distributed,
results in Parquet parts, campaign.json and report.html."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("campaign", help="many runs of a scenario over varied parameters "
                       "(Monte Carlo, grids), on a local Dask cluster or an existing one")
    p.add_argument("spec", help="a bundled campaign name (paper-robustness) or a .toml path")
    p.add_argument("--runs", type=int, default=None, metavar="N", help="override the spec's runs")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: the number of cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://HOST:8786 (its workers run the tasks)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: results/campaign/<name>)")
    p.add_argument("--resume", action="store_true", help="skip the tasks already written in --out")
    p.add_argument("--task-runs", type=int, default=None, metavar="N",
                   help="runs per task (default: one task per worker, within 100..1000)")
    p.add_argument("--no-report", action="store_true", help="write the results, not report.html")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from afsmc.campaign.engine.dask import DaskEngine
    from afsmc.campaign.run import run_campaign
    from afsmc.campaign.spec import load_spec
    from afsmc.errors import UserError

    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers: must be >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler is not None:
        raise UserError("--workers starts a local cluster; with --scheduler the cluster's "
                        "workers run the tasks: give one of them")
    if args.task_runs is not None and args.task_runs < 1:
        raise UserError(f"--task-runs: must be >= 1, got {args.task_runs}")
    spec = load_spec(args.spec, args.runs)
    out = args.out or Path("results/campaign") / spec.name
    engine = DaskEngine(args.workers, args.scheduler)
    try:
        meta = run_campaign(spec, out, engine, args.resume, args.task_runs)
    finally:
        engine.close()
    from afsmc.campaign import report, store

    if store.done_tasks(out):
        # the headline always goes into campaign.json; the figures only without --no-report
        meta["headline"] = (report.headline(report.Results(out)) if args.no_report
                            else report.write_report(out, spec, meta))
        store.write_json(out / "campaign.json", meta)
    print(json.dumps({k: meta.get(k) for k in ("name", "runs_done", "rows_done", "rows_failed",
                                                "wall_s", "aggregate_realtime_factor",
                                                "headline")}))
    for impl, h in (meta.get("headline") or {}).items():
        if isinstance(h, dict) and h.get("afsmc_win_rate") is not None:
            print(f"{impl}: AFSMC beats SMC on {meta['headline']['metric']} in "
                  f"{100 * h['afsmc_win_rate']:.1f} % of {h['pairs']} paired runs, median ratio "
                  f"AFSMC/SMC {h['median_ratio_afsmc_over_smc']:.3f}")
    print(f"wrote {out}/campaign.json, part-*.parquet"
          + ("" if args.no_report else " and report.html"), file=sys.stdout)
    return 0
