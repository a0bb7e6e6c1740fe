"""A bus shared with other nodes (issue 9, finding 6): can-utils' cangen floods vcan0 with
thousands of foreign frames a second (other standard IDs at higher and lower priority than the
board's, random extended frames, random remote frames) during a lockstep run; the kernel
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

from afsmc.firmware import FixedController, convert
from afsmc.firmware.convert import RawInput
from afsmc.metrics import u_sha256
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop
from afsmc.transport.base import REPO_ROOT, Sample, arm, configure_board
from afsmc.transport.params import board_params_from_raw
from afsmc.transport.vcan import VcanLink

DURATION = 2.0   # 1000 lockstep steps: seconds in the emulated VM, with the bus busy
# (arguments of one cangen each): 1 ms gaps, random lengths and data
FOREIGN = [
    ["-I", "000"], ["-I", "0FF"], ["-I", "17F"], ["-I", "7FF"],   # standard, both sides of ours
    ["-e"],                                                        # extended, random 29-bit IDs
    ["-R"],                                                        # remote, random standard IDs
]


@pytest.fixture
def busy_bus(vcan0):
    if shutil.which("cangen") is None:
        pytest.skip("can-utils (cangen) not installed: scripts/install-system-deps.sh")
    subprocess.run(["ip", "link", "set", vcan0, "txqueuelen", "1000"], check=False)
    procs = [subprocess.Popen(["cangen", vcan0, "-g", "1", "-i", *args],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for args in FOREIGN]
    time.sleep(0.5)
    # the bus load: frames through vcan0 in one second, as the interface counts them
    stat = Path(f"/sys/class/net/{vcan0}/statistics/tx_packets")
    n0 = int(stat.read_text())
    time.sleep(1.0)
    rate = int(stat.read_text()) - n0
    yield rate
    for p in procs:
        p.terminate()
    for p in procs:
        p.wait(10)


def test_lockstep_sil_on_a_bus_busy_with_cangen_traffic_is_bit_identical_to_in_process(
        busy_bus, artifacts):
    rate = busy_bus
    assert rate >= 2000, f"only {rate} foreign frames/s: not a busy bus"
    out = artifacts / "busy"
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "sil", "paper-known", "--transport",
                        "vcan", "--lockstep", "--duration", str(DURATION), "--out", str(out),
                        "--no-figures", "--no-vm"],
                       capture_output=True, text=True, timeout=900, cwd=REPO_ROOT)
    wall = time.monotonic() - t0
    assert r.returncode == 0, r.stdout + r.stderr
    m = json.loads((out / "metrics.json").read_text())
    scenario = load_scenario("paper-known", [], DURATION)
    assert m["u_sha256"] == u_sha256(run_closed_loop(scenario, FixedController(scenario)).u_raw)
    c = m["board"]["counters"]
    print(f"busy bus: {rate} foreign frames/s (vcan0 tx_packets); lockstep {m['control_steps']} steps "
          f"bit-identical in {wall:.1f} s (realtime factor {m['realtime_factor']:.3f}); the board "
          f"counted {c['drop_unknown_id']} foreign frames (saturating u16 on the bus), rx "
          f"overflow {c['drop_rx_overflow']}")
    assert c["drop_unknown_id"] > 0          # filtered out, still counted
    assert c["drop_rx_overflow"] == 0
    assert all(v == 0 for k, v in c.items()
               if k.startswith("drop_") and k not in ("drop_unknown_id",)), c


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
        scenario = load_scenario("paper-known", [], 1.0)
        raw = convert.to_raw_params(scenario.controller, scenario.sim.control_rate_hz)
        configure_board(link, board_params_from_raw(raw))
        arm(link)
        ref = FixedController(scenario)
        for k in range(10):
            x = RawInput(1000 * k, 50 * k, 900 * k, 10 * k, 0)
            reply = link.exchange(Sample(seq=k, time_us=2000 * k, raw=x), 10.0)
            assert reply.seq == k and reply.step == k + 1
            assert reply.thrust_uN == ref.step_raw(x).thrust_uN
        c = link.report().counters
        assert c["drop_repeated_seq"] >= 1  # the resent STATE of seq 6, answered again
    finally:
        link.close()
        assert proc.stop() == 0, proc.stderr_text()
