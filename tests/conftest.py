"""Shared test configuration: the `vcan` group and its VM.

Tests that need SocketCAN carry the marker `vcan` (everything under tests/vcan/ gets it
automatically). Where the kernel has SocketCAN (vcan0 exists, or root can create it) they run
in this session like any other test. Where it has none (these machines: see afsmc.vm), this
session replaces each selected vcan test by a proxy item; the first proxy to run boots ONE VM
that runs `pytest -m vcan <exactly those tests>`; the guest records every test's outcome in a
JSON file inside a folder it may write (--rwdir), and each proxy then reports its test's
outcome here: passed, failed (with the guest's traceback), or skipped (with the guest's
reason). One pytest run, one summary line, one exit status for everything.

    pytest tests                 all tests, the vcan group in the VM
    pytest tests -m "not vcan"   without the vcan group (no VM)
    pytest tests -m vcan         only the vcan group
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# the tests know the repository's layout (the package does not): the build is REPO/build
os.environ.setdefault("AFSMC_BUILD", str(REPO / "build"))
RESULTS_ENV = "AFSMC_VM_RESULTS"
VCAN_DIR = Path(__file__).resolve().parent / "vcan"


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "vcan: needs SocketCAN (vcan0); runs inside the vcan VM where the kernel has none")
    if os.environ.get(RESULTS_ENV):
        config.pluginmanager.register(_GuestRecorder(Path(os.environ[RESULTS_ENV])), "afsmc-vm-recorder")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config,
                                  items: list[pytest.Item]) -> None:
    """Mark tests/vcan/* as vcan before -m selection runs."""
    for item in items:
        try:
            item.path.resolve().relative_to(VCAN_DIR)
        except ValueError:
            continue
        item.add_marker(pytest.mark.vcan)


def _proxy_needed() -> bool:
    from afsmc import vm

    return not vm.in_vm() and vm.needs_vm("vcan0")


def _install_proxies(session: pytest.Session, items: list[pytest.Item]) -> None:
    vcan_items = [i for i in items if i.get_closest_marker("vcan") is not None]
    if not vcan_items or not _proxy_needed():
        return
    group = _VMGroup(session.config, vcan_items)
    session.config._afsmc_vm_group = group  # type: ignore[attr-defined]
    replaced = {id(i) for i in vcan_items}
    out: list[pytest.Item] = []
    for it in items:
        if id(it) in replaced:
            proxy = _VMProxy.from_parent(it.parent, name=it.name, group=group, original=it)
            out.append(proxy)
        else:
            out.append(it)
    items[:] = out


class _ProxyInstaller:
    """Runs after every other collection_modifyitems hook (so -m/-k deselection is done)."""

    @pytest.hookimpl(trylast=True)
    def pytest_collection_modifyitems(self, session, config, items):
        _install_proxies(session, items)


def pytest_sessionstart(session: pytest.Session) -> None:
    session.config.pluginmanager.register(_ProxyInstaller(), "afsmc-vm-proxies")


class _VMGroup:
    """The vcan tests of this session, run together in one VM boot."""

    def __init__(self, config: pytest.Config, items: list[pytest.Item]) -> None:
        self.config = config
        self.items = items
        self.results: dict[str, dict] | None = None
        self.rc: int | None = None
        self.error: str | None = None
        self.elapsed = 0.0
        self.dir = REPO / "build" / "vm-tests" / time.strftime("%Y%m%d-%H%M%S")
        self.log = self.dir / "guest.log"

    def _arg(self, item: pytest.Item) -> str:
        rest = item.nodeid.split("::", 1)[1] if "::" in item.nodeid else ""
        return f"{item.path}::{rest}" if rest else str(item.path)

    def run(self) -> None:
        if self.results is not None or self.error is not None:
            return
        from afsmc import vm

        reason = vm.vm_unavailable_reason()
        if reason:
            self.error = f"no SocketCAN in this kernel and the vcan VM cannot start: {reason}"
            self.results = {}
            return
        _build_board()
        self.dir.mkdir(parents=True, exist_ok=True)
        results_file = self.dir / "results.json"
        argv = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", "-rs",
                f"--rootdir={self.config.rootpath}", "-m", "vcan",
                *[self._arg(i) for i in self.items]]
        tr = self.config.pluginmanager.get_plugin("terminalreporter")
        capman = self.config.pluginmanager.get_plugin("capturemanager")
        if tr is not None and capman is not None:
            with capman.global_and_fixture_disabled():
                tr.write_line("")
                tr.write_line(f"[vcan] no SocketCAN in this kernel: running {len(self.items)} vcan "
                              f"tests in one VM boot (log: {self.log.relative_to(REPO)})")
        t0 = time.monotonic()
        with open(self.log, "w") as log:
            try:
                # build/ is writable in the guest too: a library that rebuilds itself on load
                # (the core's ctypes binding) does not fail on a read-only file system
                self.rc = vm.run_in_vm(argv, rwdirs=[REPO / "build", self.dir],
                                       cwd=self.config.invocation_params.dir,
                                       env={RESULTS_ENV: str(results_file)}, stdout=log,
                                       timeout_s=3600, quiet=True)
            except Exception as exc:  # VMError and friends: reported by every proxy
                self.error = f"the vcan VM failed to run: {exc}"
        self.elapsed = time.monotonic() - t0
        try:
            self.results = json.loads(results_file.read_text())
        except (OSError, ValueError):
            self.results = {}
            if self.error is None:
                self.error = (f"the VM run wrote no results (exit status {self.rc}); last lines "
                              f"of {self.log}:\n{_tail(self.log, 40)}")

    def result(self, nodeid: str) -> dict | None:
        assert self.results is not None
        return self.results.get(nodeid)


def _tail(path: Path, n: int) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return "(no log)"


def _build_board() -> None:
    """The vcan tests need the board binary; build it on the host (the guest cannot write)."""
    import subprocess

    # check=True: a failed build must fail here, not boot the VM on a stale or missing binary
    subprocess.run(["make", "-s", "-C", str(REPO), "board", "build/host/libafsmc.so"],
                   check=True, stdout=subprocess.DEVNULL)


class VMTestFailure(Exception):
    pass


class _VMProxy(pytest.Item):
    """Stands for one vcan test; reports the outcome the guest recorded for it."""

    def __init__(self, *, group: _VMGroup, original: pytest.Item, **kw) -> None:
        super().__init__(**kw)
        self.group = group
        self.original = original
        for m in original.iter_markers():
            self.own_markers.append(m)
            self.keywords[m.name] = m

    def runtest(self) -> None:
        self.group.run()
        if self.group.error and not self.group.results:
            raise VMTestFailure(self.group.error)
        res = self.group.result(self.nodeid)
        if res is None:
            raise VMTestFailure(f"{self.nodeid} did not report from the VM (exit status "
                                f"{self.group.rc}); see {self.group.log}")
        if res["outcome"] == "skipped":
            pytest.skip(f"[in VM] {res.get('reason', '')}")
        if res["outcome"] == "failed":
            raise VMTestFailure(f"[in VM] {res.get('longrepr', '')}")

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, VMTestFailure):
            return str(excinfo.value)
        return super().repr_failure(excinfo)

    def reportinfo(self):
        return self.original.reportinfo()


class _GuestRecorder:
    """Inside the VM: each test's outcome, written to the results file at the end."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.results: dict[str, dict] = {}

    def pytest_runtest_logreport(self, report) -> None:
        cur = self.results.get(report.nodeid)
        if report.failed:
            text = str(report.longrepr)
            if cur and cur["outcome"] == "failed":
                text = cur["longrepr"] + "\n" + text
            self.results[report.nodeid] = {"outcome": "failed", "longrepr": text,
                                           "when": report.when}
        elif report.skipped and (cur is None or cur["outcome"] != "failed"):
            reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
            self.results[report.nodeid] = {"outcome": "skipped", "reason": reason}
        elif report.when == "call" and report.passed and cur is None:
            self.results[report.nodeid] = {"outcome": "passed", "duration": report.duration}

    def pytest_sessionfinish(self, session) -> None:
        self.path.write_text(json.dumps(self.results, indent=1))


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    group = getattr(config, "_afsmc_vm_group", None)
    if group is None or group.results is None:
        return
    terminalreporter.section("vcan group (in the VM)")
    n = len(group.results)
    outcomes = [r["outcome"] for r in group.results.values()]
    terminalreporter.write_line(
        f"one VM boot, {group.elapsed:.0f} s, guest exit status {group.rc}: "
        f"{outcomes.count('passed')} passed, {outcomes.count('failed')} failed, "
        f"{outcomes.count('skipped')} skipped of {n} reported; log {group.log}")
    if group.error:
        terminalreporter.write_line(group.error)
    for mpath in sorted((group.dir / "artifacts").glob("*/*/metrics.json")):
        try:
            m = json.loads(mpath.read_text())
        except (OSError, ValueError):
            continue
        line = (f"  {mpath.parent.relative_to(group.dir)}: {m.get('transport')} {m.get('sil_mode')}, "
                f"{m.get('control_steps')} steps, realtime factor {m.get('realtime_factor', 0):.3f}")
        t = (m.get("board") or {}).get("timing") or {}
        if m.get("sil_mode") == "realtime":
            line += (f", timer lateness max {t.get('jitter_max_s', 0) * 1e6:.0f} us mean "
                     f"{t.get('jitter_mean_s', 0) * 1e6:.0f} us, step max {t.get('exec_max_s', 0) * 1e6:.0f} us")
        terminalreporter.write_line(line)


@pytest.fixture(scope="session")
def board_bin() -> Path:
    """The Linux board process (CAN and MAVLink links), built once per session."""
    import subprocess

    from afsmc.transport.base import find_board_binary

    subprocess.run(["make", "-s", "build/host/thruster-board"], cwd=REPO, check=True)
    return find_board_binary(REPO / "build" / "host" / "thruster-board")
