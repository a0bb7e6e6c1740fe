"""One task of a campaign: a contiguous range of runs, every (law, implementation) of each,
run by the batch engine. What a worker executes; it needs only the spec object (its base
scenario's data travels with it) and the firmware library on the worker."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

from afsmc.campaign.batch import RunResult, run_many, supports
from afsmc.campaign.spec import CampaignSpec


@dataclass(frozen=True)
class Task:
    index: int
    first: int          # run indices first .. last - 1
    last: int

    @property
    def runs(self) -> range:
        return range(self.first, self.last)


def split(total: int, per_task: int) -> list[Task]:
    return [Task(k, a, min(a + per_task, total))
            for k, a in enumerate(range(0, total, per_task))]


def row(spec: CampaignSpec, run, law: str, impl: str, result: RunResult,
        engine: str = "batch") -> dict[str, Any]:
    """One Parquet row: what identifies the run, every varied value, the kept metrics, the
    firmware's digest (fixed) and the error (a run that failed)."""
    out: dict[str, Any] = {"run": run.index, "sample": run.sample, "grid": run.grid,
                           "seed": run.seed, "law": law, "controller": impl}
    for v in spec.vary:
        out[v.key] = run.values[v.key]
    m = result.metrics
    for k in spec.metrics:
        out[k] = m.get(k) if result.error is None else None
    out["u_sha256"] = m.get("u_sha256") if impl == "fixed" else None
    out["duration_s"] = m.get("duration_s")
    out["batch_size"] = m.get("batch_size")
    out["engine"] = engine
    out["error"] = result.error
    return out


def run_task(spec: CampaignSpec, task: Task, lib_path: str | None = None) -> dict[str, Any]:
    """Runs the task's runs; never raises for a run (a refused or diverged run is a row with
    its error). Returns the rows and the task's simulated and wall seconds."""
    if lib_path and "AFSMC_LIB" not in os.environ and os.path.exists(lib_path):
        os.environ["AFSMC_LIB"] = lib_path     # the client's build, when this host sees it
    t0 = time.perf_counter()
    jobs, keys = [], []
    for i in task.runs:
        run = spec.run(i)
        for law, impl in spec.combos:
            jobs.append((spec.scenario(run, law), impl))
            keys.append((run, law, impl))
    results = run_many(jobs)
    # what the batch does not vectorise ran alone: each row says so, and why
    engines = [("batch" if why is None else f"single run: {why}")
               for why in (supports(s, impl) for s, impl in jobs)]
    rows = [row(spec, run, law, impl, r, e)
            for (run, law, impl), r, e in zip(keys, results, engines)]
    sim_s = sum(s.sim.duration_s for (s, _), r in zip(jobs, results) if r.error is None)
    return {"task": task.index, "rows": rows, "sim_s": sim_s,
            "wall_s": time.perf_counter() - t0, "pid": os.getpid()}
