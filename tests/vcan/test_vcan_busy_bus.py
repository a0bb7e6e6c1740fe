"""A bus shared with other nodes (issue 9, finding 6): can-utils' cangen floods vcan0 with
thousands of foreign frames a second on a quiet machine (other standard IDs at higher and
lower priority than the board's, random extended frames, random remote frames), started once
the host has opened the bus, through the whole lockstep run, configuration included; the kernel
filters on both sides keep them out of the board's and the host's sockets, the board still
counts them (UNKNOWN_ID, from its lazily drained counter socket), and the thrust words stay
bit-identical to the in-process run. Also: lockstep over CAN recovers a lost STATE or THRUST.

Other nodes never send the board's own IDs (on a CAN bus an ID has one sender): the standard
data frames here use fixed foreign IDs; random IDs only come as extended or remote frames."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from afsmc.firmware import FixedController
from afsmc.metrics import u_sha256
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop
from support import REPO_ROOT
from support.lockstep import check_lockstep_against_reference
from afsmc.transport.vcan import VcanLink

DURATION = 2.0   # 1000 lockstep steps: seconds in the emulated VM, with the bus busy
# (arguments of one cangen each): bursts of 8 frames after 1 ms gaps (a VM's sleeps are coarse:
# in User-mode Linux a 1 ms gap lasts several), random lengths and data
FOREIGN = [
    ["-I", "000"], ["-I", "0FF"], ["-I", "17F"], ["-I", "7FF"],   # standard, both sides of ours
    ["-e"],                                                        # extended, random 29-bit IDs
    ["-R"],                                                        # remote, random standard IDs
]


class BusyBus:
    """cangen instances on the bus; the bus load from the interface's own frame count."""

    def __init__(self, channel: str) -> None:
        self.channel = channel
        self.stat = Path(f"/sys/class/net/{channel}/statistics/tx_packets")
        self.procs: list[subprocess.Popen] = []

    def start(self) -> None:
        self.n0, self.t0 = int(self.stat.read_text()), time.monotonic()
        self.procs = [subprocess.Popen(["cangen", self.channel, "-g", "1", "-c", "8", "-i", *args],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                      for args in FOREIGN]

    def stop(self) -> tuple[int, float]:
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            p.wait(10)
        return int(self.stat.read_text()) - self.n0, time.monotonic() - self.t0


@pytest.fixture
def busy_bus(vcan0):
    if shutil.which("cangen") is None:
        pytest.skip("can-utils (cangen) not installed: scripts/install-system-deps.sh")
    subprocess.run(["ip", "link", "set", vcan0, "txqueuelen", "1000"], check=False)
    bus = BusyBus(vcan0)
    yield bus
    bus.stop()


def test_lockstep_sil_on_a_bus_busy_with_cangen_traffic_is_bit_identical_to_in_process(
        busy_bus, artifacts):
    out = artifacts / "busy"
    t0 = time.monotonic()
    sil = subprocess.Popen([sys.executable, "-m", "afsmc.cli", "sil", "paper-known", "--transport",
                            "vcan", "--lockstep", "--duration", str(DURATION), "--out", str(out),
                            "--no-figures", "--no-vm"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO_ROOT)
    # the foreign traffic starts once the host has opened the bus (bus.log exists), so that
    # it covers the whole exchange, configuration included, but not Python's start-up, which
    # the emulated VM makes slow enough
    while not (out / "bus.log").exists() and sil.poll() is None and time.monotonic() - t0 < 600:
        time.sleep(0.05)
    busy_bus.start()
    stdout, stderr = sil.communicate(timeout=900)
    frames, seconds = busy_bus.stop()
    wall = time.monotonic() - t0
    assert sil.returncode == 0, stdout + stderr
    own = len((out / "bus.log").read_text().splitlines())
    foreign = frames - own
    rate = foreign / seconds
    # busy relative to the exchange itself: the VM slows cangen and the run alike (thousands
    # of frames/s on a quiet machine, fewer when others load it); most of what crosses the
    # bus must be foreign
    assert foreign >= 5 * own, f"{foreign} foreign frames against {own} of the exchange: not busy"
    m = json.loads((out / "metrics.json").read_text())
    scenario = load_scenario("paper-known", [], DURATION)
    assert m["u_sha256"] == u_sha256(run_closed_loop(scenario, FixedController(scenario)).u_raw)
    c = m["board"]["counters"]
    print(f"busy bus: {rate:.0f} foreign frames/s during the run ({foreign} foreign, {own} of the "
          f"exchange, from vcan0 tx_packets); lockstep {m['control_steps']} steps bit-identical in {wall:.1f} s "
          f"(realtime factor {m['realtime_factor']:.3f}); the board counted "
          f"{c['drop_unknown_id']} foreign frames (saturating u16 on the bus), rx overflow "
          f"{c['drop_rx_overflow']}")
    assert c["drop_unknown_id"] > 0          # filtered out, still counted
    assert all(v == 0 for k, v in c.items() if k.startswith("drop_") and k != "drop_unknown_id"), c


class LossyVcan(VcanLink):
    """Loses the first STATE of the seqs in lose_state and the first THRUST of lose_thrust."""

    def __init__(self, *a, lose_state=(), lose_thrust=(), **kw) -> None:
        super().__init__(*a, **kw)
        self.lose_state, self.lose_thrust = set(lose_state), set(lose_thrust)

    def send(self, name: str, **values: int) -> None:
        if name == "STATE" and values["seq"] in self.lose_state:
            self.lose_state.discard(values["seq"])
            return
        super().send(name, **values)

    def recv_reply(self, timeout_s: float):
        r = super().recv_reply(timeout_s)
        if r is not None and r.seq in self.lose_thrust:
            self.lose_thrust.discard(r.seq)
            return None
        return r


def test_lockstep_over_can_recovers_a_lost_state_and_a_lost_thrust(board_bin, vcan0, tmp_path):
    from afsmc.transport.base import BoardProcess

    proc = BoardProcess(board_bin, ["--can", vcan0, "--lockstep"], stderr_path=tmp_path / "b.err")
    link = LossyVcan(vcan0, lose_state={3}, lose_thrust={6})
    link.open()
    try:
        link.wait_ready(10.0)
        check_lockstep_against_reference(link, 10, 10.0)
        c = link.report().counters
        assert c["drop_repeated_seq"] >= 1  # the resent STATE of seq 6, answered again
    finally:
        link.close()
        assert proc.stop() == 0, proc.stderr_text()
