"""A campaign from spec to results: split into tasks, run them on an engine, write each
task's Parquet part as it arrives, then campaign.json and the report."""

from __future__ import annotations

import hashlib
import json
import logging
import platform
import threading
import time
from pathlib import Path
from typing import Any

from afsmc.campaign import store
from afsmc.campaign.engine import Engine
from afsmc.campaign.progress import CampaignProgress
from afsmc.campaign.spec import CampaignSpec
from afsmc.campaign.task import Task, split
from afsmc.errors import UserError

MIN_TASK_RUNS, MAX_TASK_RUNS = 100, 1000
log = logging.getLogger("afsmc")


def task_size(total: int, workers: int) -> int:
    """Runs per task: one task per worker where that stays within 100..1000 runs, else tasks
    of 1000. Each batch pays a fixed cost per control step (the Python around the kernel, or
    numpy's per-call cost without it), the same for 10 runs as for 1000, so bigger batches
    are faster; above 1000 runs a worker's arrays outgrow its caches and progress would come
    too rarely."""
    per = -(-total // max(1, workers))
    return max(1, min(total, max(MIN_TASK_RUNS, min(MAX_TASK_RUNS, per))))


def versions() -> dict[str, str]:
    import numpy
    import pyarrow

    import afsmc

    out = {"afsmc": afsmc.__version__, "python": platform.python_version(),
           "numpy": numpy.__version__, "pyarrow": pyarrow.__version__,
           "platform": platform.platform()}
    try:
        import dask
        import distributed

        out.update(dask=dask.__version__, distributed=distributed.__version__)
    except ImportError:  # pragma: no cover
        pass
    try:
        from afsmc import paths

        lib = paths.build_path(paths.CORE_LIB)
        out["libafsmc_sha256"] = hashlib.sha256(lib.read_bytes()).hexdigest()
    except OSError:
        pass
    return out


def run_campaign(spec: CampaignSpec, out: Path, engine: Engine, resume: bool = False,
                 task_runs: int | None = None, progress: bool = True) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    meta_path = out / "campaign.json"
    previous: dict[str, Any] = {}
    if meta_path.exists() or store.done_tasks(out):
        if not resume:
            raise UserError(f"{out} already holds a campaign: add --resume to finish it, or "
                            f"choose another --out")
        if meta_path.exists():
            previous = json.loads(meta_path.read_text())
            if previous.get("spec_sha256") != spec.sha256 or previous.get("total_runs") != spec.total_runs:
                raise UserError(f"--resume: {meta_path} was written for another spec or "
                                f"number of runs ({previous.get('total_runs')} runs)")
    total = spec.total_runs
    per = int(previous.get("task_runs") or task_runs or task_size(total, engine.workers))
    tasks = split(total, per)
    done = store.done_tasks(out) if resume else set()
    todo = [t for t in tasks if t.index not in done]
    from afsmc import paths

    lib = paths.build_path(paths.CORE_LIB)
    combos = len(spec.combos)
    bar = CampaignProgress(f"campaign {spec.name}", sum(len(t.runs) for t in todo) * combos, progress)
    state: dict[str, Any] = {"rows": 0, "failed": 0, "sim_s": 0.0, "lost": []}
    lock = threading.Lock()
    t0 = time.perf_counter()

    def on_result(t: Task, res: dict[str, Any] | None, exc: BaseException | None) -> None:
        if res is None:
            # the task itself was lost (a worker died): no part, so --resume runs it again
            state["lost"].append({"task": t.index, "runs": [t.first, t.last],
                                  "error": " ".join(f"{type(exc).__name__}: {exc}".split())})
            state["failed"] += len(t.runs) * combos
            state["rows"] += len(t.runs) * combos
        else:
            store.write_part(out, t.index, res["rows"], spec)
            state["rows"] += len(res["rows"])
            state["failed"] += sum(1 for r in res["rows"] if r["error"] is not None)
            state["sim_s"] += res["sim_s"]
        with lock:
            bar.update(state["rows"], state["failed"], state["sim_s"])

    # tasks end seconds or minutes apart: a ticker keeps the wall time and the last counts on
    # the screen (on a terminal the bar, elsewhere a line at least every 10 s)
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(1.0):
            with lock:
                bar.update(state["rows"], state["failed"], state["sim_s"])

    ticker = threading.Thread(target=tick, daemon=True)
    if progress:
        ticker.start()
    try:
        engine.run(spec, todo, str(lib) if lib.exists() else None, on_result)
    finally:
        stop.set()
    wall = time.perf_counter() - t0
    rows = failed = 0
    sim_s = 0.0
    single: list[str] = []
    if store.done_tasks(out):
        table = store.read_all(out)
        rows = table.num_rows
        errors = table.column("error").to_pylist()
        failed = sum(1 for e in errors if e is not None)
        single = [e for e in table.column("engine").to_pylist() if e != "batch"]
        for why in sorted(set(single)):
            log.warning("afsmc: %d rows not vectorised (%s): they ran one by one",
                        single.count(why), why[len("single run: "):])
        durs = table.column("duration_s").to_pylist()
        sim_s = float(sum(d for d, e in zip(durs, errors) if e is None and d is not None))
    wall_total = wall + float(previous.get("wall_s", 0.0))
    meta = {
        "name": spec.name, "spec_source": spec.source, "spec_sha256": spec.sha256,
        "spec": spec.text, "base": spec.base, "total_runs": total,
        "controllers": [f"{law}-{impl}" for law, impl in spec.combos],
        "rows_expected": total * combos,
        "rows_done": rows - failed, "rows_failed": failed,
        # rows the batch engine does not vectorise, by reason (they ran one by one)
        "rows_single_run": {w[len("single run: "):]: single.count(w) for w in sorted(set(single))},
        "runs_done": (rows - failed) // max(1, combos), "tasks": len(tasks), "task_runs": per,
        "tasks_lost": state["lost"], "workers": engine.workers, "scheduler": engine.address,
        "wall_s": wall_total, "wall_s_this_invocation": wall, "simulated_s": sim_s,
        "aggregate_realtime_factor": sim_s / wall_total if wall_total > 0 else None,
        "versions": versions(),
    }
    store.write_json(meta_path, meta)
    return meta
