"""Where a campaign's tasks run: afsmc.campaign.engine.dask (a LocalCluster of processes, or
an existing scheduler), or inline in this process (tests, debugging)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, Protocol

from afsmc.campaign.spec import CampaignSpec
from afsmc.campaign.task import Task

OnResult = Callable[[Task, dict[str, Any] | None, BaseException | None], None]


class Engine(Protocol):
    workers: int
    address: str

    def run(self, spec: CampaignSpec, tasks: Iterable[Task], lib_path: str | None,
            on_result: OnResult) -> None: ...

    def close(self) -> None: ...


class InlineEngine:
    """Every task in this process, one after the other."""

    workers = 1
    address = "inline"

    def run(self, spec: CampaignSpec, tasks: Iterable[Task], lib_path: str | None,
            on_result: OnResult) -> None:
        from afsmc.campaign.task import run_task

        for t in tasks:
            try:
                res = run_task(spec, t, lib_path)
            except Exception as exc:  # noqa: BLE001 - a lost task is rows with its error
                on_result(t, None, exc)
            else:
                on_result(t, res, None)

    def close(self) -> None:
        pass
