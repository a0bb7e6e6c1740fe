"""The campaign on dask.distributed: a LocalCluster of worker processes (one thread each:
numpy's loop holds the GIL) by default, or an existing scheduler (`--scheduler
tcp://HOST:PORT`, workers started with `dask worker`, dask_jobqueue, ...): the same tasks,
the same results.

Submission is bounded: at most `in_flight` tasks are on the cluster at a time (2 per worker),
the next is submitted as one completes (as_completed), so the scheduler never holds the
whole campaign and results are written as they arrive."""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from typing import Any

from afsmc.campaign.engine import OnResult
from afsmc.campaign.spec import CampaignSpec
from afsmc.campaign.task import Task, run_task
from afsmc.errors import UserError

log = logging.getLogger("afsmc")


def _preload() -> None:
    import afsmc.campaign.kernel  # noqa: F401
    import afsmc.campaign.task  # noqa: F401


class DaskEngine:
    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 in_flight_per_worker: int = 2) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:   # pragma: no cover - a dependency of the package
            raise UserError(f"dask.distributed is not installed ({exc})") from None
        self._cluster = None
        if scheduler is not None:
            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserError(f"--scheduler {scheduler}: cannot connect "
                                f"({' '.join(str(exc).split())[:200]})") from None
            info = self.client.scheduler_info()
            self.workers = max(1, len(info.get("workers", {})))
            if not info.get("workers"):
                log.warning("afsmc: scheduler %s has no workers yet; tasks wait for one",
                            scheduler)
        else:
            n = workers or os.cpu_count() or 1
            # workers = cores, one thread each; no dashboard (no port to collide with)
            self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                         dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self._cluster)
            self.workers = n
        self.address = str(self.client.scheduler.address)
        # the workers import the package now, with the cluster, not on the campaign's first
        # task (about 0.7 s of CPU a worker: numpy, pyarrow, the batch engine), as Dask's
        # worker preload would; a worker that joins later imports on its first task
        try:
            self.client.run(_preload)
        except Exception as exc:  # noqa: BLE001 - only an optimisation
            log.debug("afsmc: preloading the workers failed (%s)", exc)
        self.in_flight = max(1, in_flight_per_worker * self.workers)

    def run(self, spec: CampaignSpec, tasks: Iterable[Task], lib_path: str | None,
            on_result: OnResult) -> None:
        from distributed import as_completed

        pending = iter(tasks)
        spec_f = self.client.scatter(spec, broadcast=True)
        by_key: dict[str, Task] = {}

        def submit() -> Any:
            t = next(pending, None)
            if t is None:
                return None
            f = self.client.submit(run_task, spec_f, t, lib_path, pure=False,
                                   key=f"afsmc-campaign-{spec.sha256[:12]}-task-{t.index}")
            by_key[f.key] = t
            return f

        first = [f for f in (submit() for _ in range(self.in_flight)) if f is not None]
        queue = as_completed(first)
        for fut in queue:
            t = by_key.pop(fut.key)
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost task is rows with its error
                on_result(t, None, exc)
            else:
                on_result(t, res, None)
            fut.release()
            nxt = submit()
            if nxt is not None:
                queue.add(nxt)

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()
