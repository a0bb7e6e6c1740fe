"""`make bench-campaign`: the batch engine's throughput, as campaigns on this machine.

For each implementation (fixed, then float): the paper-robustness samples with the AFSMC law
only, N runs of the base's 100 s, on a local Dask cluster of one worker per core (the same
path as `afsmc campaign`); prints the wall time, the aggregate real-time factor (simulated
seconds / wall seconds) and the time per run, then one batch of the same runs in this
process alone (no Dask, up to 500 runs), which gives the figure per core, also per second of
CPU the process got (on a shared machine the wall-clock figures scale with what is free). The goal of issue 14 is 10^4x for
the fixed controller: 1000 runs of 100 s in 10 s."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path


def _spec_text(impl: str, runs: int, duration_s: float | None) -> str:
    from afsmc.campaign.spec import _read_spec

    _, text, _ = _read_spec("paper-robustness")
    lines = []
    for line in text.splitlines():
        if line.startswith("controllers"):
            line = f'controllers = ["afsmc", "{impl}"]'
        elif line.startswith("runs"):
            line = f"runs = {runs}"
        elif line.startswith("name"):
            line = f'name = "bench-{impl}"'
        lines.append(line)
    text = "\n".join(lines) + "\n"
    if duration_s is not None:
        text = text.replace("[vary]", f'[set]\n"sim.duration_s" = {duration_s!r}\n\n[vary]')
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=None, help="override the base's 100 s")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--impl", choices=("fixed", "float"), action="append")
    args = ap.parse_args(argv)
    from afsmc.campaign.batch import run_batch
    from afsmc.campaign.engine.dask import DaskEngine
    from afsmc.campaign.run import run_campaign
    from afsmc.campaign.spec import load_spec

    report: dict[str, dict] = {}
    tmp = Path(tempfile.mkdtemp(prefix="afsmc-bench-campaign-"))
    try:
        engine = DaskEngine(args.workers)
        try:
            for impl in args.impl or ["fixed", "float"]:
                p = tmp / f"{impl}.toml"
                p.write_text(_spec_text(impl, args.runs, args.duration))
                spec = load_spec(str(p))
                per = -(-spec.total_runs // engine.workers)    # one task per worker
                t0 = time.perf_counter()
                meta = run_campaign(spec, tmp / impl, engine, task_runs=per, progress=False)
                wall = time.perf_counter() - t0
                n_one = min(spec.total_runs, 500)
                scs = [spec.scenario(spec.run(i), "afsmc") for i in range(n_one)]
                t1, c1 = time.perf_counter(), time.process_time()
                run_batch(scs, impl)
                one, cpu = time.perf_counter() - t1, time.process_time() - c1
                sim_one = sum(s.sim.duration_s for s in scs)
                report[impl] = {
                    "runs": spec.total_runs, "duration_s": scs[0].sim.duration_s,
                    "workers": engine.workers, "tasks": meta["tasks"],
                    "wall_s": round(wall, 3),
                    "aggregate_realtime_factor": round(meta["simulated_s"] / wall, 1),
                    "ms_per_run": round(1e3 * wall / spec.total_runs, 3),
                    "rows_failed": meta["rows_failed"],
                    "one_process_batch_runs": n_one,
                    "one_process_realtime_factor": round(sim_one / one, 1),
                    # per second of CPU this process got: what an idle core would give
                    "one_process_realtime_factor_per_cpu_s": round(sim_one / cpu, 1),
                    "one_process_cpu_share": round(cpu / one, 2),
                }
                print(f"{impl:5s}: {spec.total_runs} runs x {scs[0].sim.duration_s:g} s on "
                      f"{engine.workers} workers: wall {wall:.2f} s, aggregate real-time factor "
                      f"{meta['simulated_s'] / wall:.0f}x ({1e3 * wall / spec.total_runs:.2f} ms a "
                      f"run); one batch of {n_one} in one process: {sim_one / one:.0f}x "
                      f"({sim_one / cpu:.0f}x per CPU second; it got {cpu / one:.0%} of a core)",
                      flush=True)
        finally:
            engine.close()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    try:
        load = os.getloadavg()[0]
        report["load_average_1min"] = {"value": load}
        print(f"load average (1 min) at the end: {load:.2f} on {os.cpu_count()} cores "
              "(other processes share the cores: the figures scale with what is free)")
    except OSError:
        pass
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
