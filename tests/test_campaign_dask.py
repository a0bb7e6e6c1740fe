"""The campaign on a real Dask cluster: a scheduler and two workers started here on
127.0.0.1 as separate processes (`dask scheduler`, `dask worker`), the campaign submitted
with --scheduler; its rows equal those of the default local cluster run, row for row."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from afsmc.campaign import store

SPEC = """name = "dask-small"
base = "paper-known"
runs = 4
seed = 3
controllers = ["afsmc", "smc", "float", "fixed"]
[set]
"sim.duration_s" = 1.0
[vary]
"plant.mass_kg" = { dist = "uniform", low = 40.0, high = 60.0 }
"initial.depth_m" = { dist = "uniform", low = -0.2, high = 0.2 }
"""

DASK = Path(sys.executable).with_name("dask")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster(tmp_path):
    if not DASK.exists():
        pytest.skip(f"{DASK} not found: the dask command comes with the package's dask[distributed]")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ)
    logs = [open(tmp_path / f"{n}.log", "w") for n in ("scheduler", "worker0", "worker1")]
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=logs[0], stderr=subprocess.STDOUT, env=env)]
    try:
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1):
                    break
            except OSError:
                if time.monotonic() > deadline or procs[0].poll() is not None:
                    pytest.fail(f"the scheduler did not start: {(tmp_path / 'scheduler.log').read_text()}")
                time.sleep(0.2)
        for k in (1, 2):
            # --no-nanny: one process per worker, so terminating it ends the worker
            procs.append(subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1",
                                           "--host", "127.0.0.1", "--no-dashboard", "--no-nanny",
                                           "--name", f"w{k}"],
                                          stdout=logs[k], stderr=subprocess.STDOUT, env=env))
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        for f in logs:
            f.close()


def _campaign(spec: Path, out: Path, *extra: str) -> dict:
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "campaign", str(spec), "--out", str(out),
                        "--task-runs", "2", "--no-report", *extra],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads((out / "campaign.json").read_text())


def test_a_campaign_on_an_existing_scheduler_gives_the_local_runs_rows(cluster, tmp_path):
    spec = tmp_path / "small.toml"
    spec.write_text(SPEC)
    remote = _campaign(spec, tmp_path / "remote", "--scheduler", cluster)
    local = _campaign(spec, tmp_path / "local", "--workers", "2")
    assert remote["scheduler"] == cluster and remote["workers"] == 2
    assert local["scheduler"] != cluster and local["workers"] == 2
    assert (remote["rows_done"], remote["rows_failed"], remote["tasks"]) == (16, 0, 2)
    a, b = store.read_all(tmp_path / "remote"), store.read_all(tmp_path / "local")
    assert a.num_rows == 16 and a.to_pylist() == b.to_pylist()
    assert sum(r["u_sha256"] is not None for r in a.to_pylist()) == 8
