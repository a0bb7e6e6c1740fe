"""What an adversarial probe found (issue 9), over MAVLink/UDP: a stranger's traffic must not
take the realtime thrust stream away from the host (signing on: nothing unsigned changes
where the board sends; signing off: the peer is fixed while armed), a flood must not starve
the board's loop (realtime rate, SIGTERM), unsigned reads are rate-limited, ARM_DISARM's
param1 is exactly 1 or 0, and lockstep recovers a lost sample or reply.

The floods come from tests/tools/udp_flood.py, a separate process sending as fast as Python
can (some 10^5 datagrams a second here)."""

from __future__ import annotations

import math
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from afsmc.firmware import FixedController
from afsmc.firmware.convert import RawInput
from afsmc.scenario import load_scenario
from afsmc.transport import mavlink_dialect as md
from afsmc.transport.base import BoardProcess, LinkError, Sample, arm
from afsmc.transport.mavlink_udp import MavlinkUdpLink, signing_now_10us
from support.lockstep import check_lockstep_against_reference

ROOT = Path(__file__).resolve().parents[1]
FLOOD = ROOT / "tests" / "tools" / "udp_flood.py"
KEY = bytes(range(32))
STRANGER_SYSID = 77
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_REQUEST_MESSAGE = 512


# ---------------------------------------------------------------- helpers


def _mav(key: bytes | None = None, sysid: int = STRANGER_SYSID):
    d = md.load()
    mav = d.MAVLink(None, srcSystem=sysid, srcComponent=190)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 2
        mav.signing.timestamp = signing_now_10us()
    return d, mav


def stranger_traffic() -> list[bytes]:
    """One of every kind a stranger without the key may send: unsigned messages of every
    sort the board handles (and one it does not), wrongly signed ones, garbage."""
    d, mav = _mav()
    _, wrong = _mav(bytes(range(1, 33)))
    msgs = [
        d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
        d.MAVLink_param_request_list_message(1, 1),
        d.MAVLink_param_request_read_message(1, 1, b"CTL_GAMMA", -1),
        d.MAVLink_param_set_message(1, 1, b"CTL_GAMMA", 1.0, 9),
        d.MAVLink_command_long_message(1, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0),
        d.MAVLink_command_long_message(1, 1, MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0),
        d.MAVLink_afsmc_state_sample_message(0, 7, 0, 0, 0, 0, 0, 1, 1),
        d.MAVLink_radio_status_message(200, 200, 100, 10, 10, 0, 0),
    ]
    out = [m.pack(mav) for m in msgs]
    out += [m.pack(wrong) for m in msgs[:4]]
    out += garbage(8)
    return out


def garbage(n: int) -> list[bytes]:
    rng = random.Random(9)
    d, mav = _mav()
    good = d.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)
    out = [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))) for _ in range(n)]
    out.append(good[:-2] + bytes([good[-2] ^ 0xFF, good[-1]]))  # bad CRC
    out.append(good[:7])                                          # truncated
    return out


# The stream tests flood at a set rate, not as fast as the flooder can: unpaced, it sent 37-46k
# datagrams/s in one run and 128k/s in another on the same 2-core machine (where the scheduler
# put it), and at 128k/s the flooder and the kernel's UDP work took the board's CPU, so the
# stream's share measured the machine, not the board. 40k/s is a flood (400 datagrams per
# control period) that a board with bounded receive work must ride out.
STREAM_FLOOD_RATE = 40_000


class Flood:
    """tests/tools/udp_flood.py in its own process, sending `grams` to the board's port."""

    def __init__(self, tmp_path: Path, port: int, grams: list[bytes], seconds: float,
                 nice: int = 0, rate: float = 0.0) -> None:
        blob = tmp_path / "flood.bin"
        blob.write_bytes(b"".join(len(g).to_bytes(2, "little") + g for g in grams))
        self.proc = subprocess.Popen([sys.executable, str(FLOOD), str(port), str(blob), str(seconds),
                                      str(rate)],
                                     stdout=subprocess.PIPE, text=True,
                                     preexec_fn=(lambda: __import__("os").nice(nice)) if nice else None)

    def finish(self) -> tuple[int, int]:
        out, _ = self.proc.communicate(timeout=60)
        sent, got = (int(x) for x in out.split())
        return sent, got

    def kill(self) -> None:
        """Stops it now; communicate() closes its pipe (left open, it would warn later, in
        whichever test the garbage collector then runs)."""
        self.proc.kill()
        self.proc.communicate(timeout=60)


def thrust_rate(link: MavlinkUdpLink, seconds: float, warm_up_s: float = 0.4) -> float:
    """AFSMC_THRUST per second that reach this host (signature checked when the link has a
    key) while it feeds the board a sample every 10 ms (its watchdog needs them), counted
    after warm_up_s (a flood started just before is under way by then).

    Counted by the board's step numbers, not by this process's clock: this Python process
    shares two loaded cores with the board and the flood, and when it falls behind, replies
    wait in its socket. Rate = distinct steps received / the span of their step numbers,
    times the span's rate over the window (steps the board made per second of the window)."""
    seq = 0
    steps: set[int] = set()
    t = time.monotonic()
    counting = t + warm_up_s
    end, next_sample = counting + seconds, t
    first_step = last_step = None
    while (now := time.monotonic()) < end:
        if now >= next_sample:
            link.send_sample(Sample(seq=seq + 1000 * int(end), time_us=0,
                                    raw=RawInput(1000, 0, 0, 0, 0)))
            seq += 1
            next_sample += 0.01
        data = link._recv_datagram(max(0.0, min(next_sample, end) - time.monotonic()))
        r = link.decode_thrust(data) if data is not None else None
        if r is not None and now >= counting:
            steps.add(r.step)
    if not steps:
        return 0.0
    first_step, last_step = min(steps), max(steps)
    span = last_step - first_step + 1
    return (len(steps) / span) * (span / seconds)


def start_board(board_bin: Path, tmp_path: Path, mode: str, key: bytes | None = None,
                nice: int = 0, extra: tuple[str, ...] = ()) -> tuple[MavlinkUdpLink, BoardProcess]:
    link = MavlinkUdpLink(signing_key=key, board_bin=board_bin)
    argv = [*link.firmware_args(), f"--{mode}", *extra]
    if nice:
        proc = BoardProcess(Path("/usr/bin/nice"), ["-n", str(nice), str(board_bin), *argv],
                            stderr_path=tmp_path / "board.stderr")
    else:
        proc = BoardProcess(board_bin, argv, stderr_path=tmp_path / "board.stderr")
    link.open()
    link.wait_ready(5.0)
    return link, proc


@pytest.fixture
def realtime_board(board_bin, tmp_path, request):
    key = getattr(request, "param", None)
    # SCHED_FIFO, as a realtime controller runs: on these shared 2-core machines a board at
    # normal priority beside a flood and the host misses periods whenever the scheduler gives
    # the others the CPU for more than 2 ms (measured: 300-485 THRUST/s, load-dependent); the
    # board's own loop is what this tests. (Not root: the board says so and goes on.)
    link, proc = start_board(board_bin, tmp_path, "realtime", key, extra=("--rt-prio", "10"))
    # the watchdog at its maximum: this host process may stall for a few hundred ms on a
    # loaded 2-core machine, and the watchdog is not what these tests are about
    assert link.param_write("BRD_WDG_US", 1_000_000).status == "OK"
    arm(link)
    yield link
    link.close()
    assert proc.stop() == 0, proc.stderr_text()


@pytest.fixture
def lockstep_board(board_bin, tmp_path):
    link, proc = start_board(board_bin, tmp_path, "lockstep")
    yield link
    link.close()
    assert proc.stop() == 0, proc.stderr_text()


# ---------------------------------------------------------------- finding 1: the peer


@pytest.mark.parametrize("realtime_board", [KEY], indirect=True)
def test_with_signing_a_strangers_unsigned_traffic_leaves_the_realtime_thrust_stream_to_the_signed_host(
        realtime_board, tmp_path):
    link = realtime_board
    normal = thrust_rate(link, 2.0)
    flood = Flood(tmp_path, link.port, stranger_traffic(), 2.6, rate=STREAM_FLOOD_RATE)
    flooded = thrust_rate(link, 2.0)
    sent, got = flood.finish()
    st = link.link_status()
    print(f"THRUST to the signed host: {normal:.0f}/s normal, {flooded:.0f}/s under the "
          f"stranger's {sent / 2.6:.0f} datagrams/s; the stranger got {got} datagrams back "
          f"(rx_unsigned {st['rx_unsigned']}, rate_limited {st['rx_rate_limited']})")
    assert normal > 400
    assert flooded >= 0.9 * normal
    assert st["rx_unsigned"] > 1000 and st["rx_bad_signature"] > 100
    # the stranger's unsigned reads are answered, at most at the read rate (100 PARAM_VALUE
    # per second, one second's worth in advance): nothing else reaches him
    assert got <= 100 * 2.6 + 100 + 10
    assert st["rx_rate_limited"] > 0


def test_without_signing_the_peer_is_fixed_while_armed_and_a_strangers_heartbeats_are_counted(
        realtime_board, tmp_path):
    link = realtime_board
    normal = thrust_rate(link, 1.5)
    d, mav = _mav()
    hb = d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3).pack(mav)
    flood = Flood(tmp_path, link.port, [hb], 2.0, rate=STREAM_FLOOD_RATE)
    flooded = thrust_rate(link, 1.5)
    sent, got = flood.finish()
    st = link.link_status()
    print(f"THRUST without signing: {normal:.0f}/s normal, {flooded:.0f}/s under "
          f"{sent / 2.0:.0f} heartbeats/s from a stranger, who got {got} datagrams")
    assert flooded >= 0.9 * normal
    assert st["rx_peer_refused"] >= sent * 0.5  # counted, not obeyed
    assert got < 50                             # no thrust stream, no telemetry to him


def test_an_unsigned_heartbeat_is_dropped_when_signing_is_on(board_bin, tmp_path):
    link, proc = start_board(board_bin, tmp_path, "lockstep", KEY)
    try:
        d, mav = _mav()
        before = link.link_status()
        link.sock.send(d.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav))  # unsigned
        after = link.link_status()
        assert after["rx_unsigned"] == before["rx_unsigned"] + 1
        assert after["rx_ok"] == before["rx_ok"] + 1  # only the signed status request itself
    finally:
        link.close()
        assert proc.stop() == 0


# ---------------------------------------------------------------- finding 3: starvation


def test_realtime_board_keeps_its_500hz_loop_and_its_thrust_stream_under_a_garbage_flood(
        realtime_board, tmp_path):
    """The board's own loop is judged by the board's own books: steps made per second of
    board time, and the periods it counted as missed. The thrust stream as this host
    receives it is judged only for starvation: this Python process runs at normal priority
    beside an unpaced flood on two cores, and when the scheduler holds it back its replies
    wait or overflow in its own socket (measured on CI: 497/s -> 385/s while the board kept
    its loop), which is the machine, not the board. A loop that drained its socket until empty
    would never reach its timer under this flood: both figures would fall near zero. A loop
    that read 64 a wake-up but without a share per period took 80-97 % of a core here, and
    as a SCHED_FIFO task the kernel throttled it (50 ms of every second) and it missed ~25
    periods a second: so the board's books must also show at most its 128 datagrams a period,
    and the excess dropped by its kernel and counted."""
    link = realtime_board
    normal = thrust_rate(link, 1.5)
    before = link.report(2.0)
    flood = Flood(tmp_path, link.port, garbage(32), 2.1)
    flooded = thrust_rate(link, 1.5)
    after = link.report(2.0)
    sent, _ = flood.finish()
    board_s = after.board_time_s - before.board_time_s
    steps = after.counters["steps"] - before.counters["steps"]
    missed = after.timing["overruns"] - before.timing["overruns"]
    read = after.counters["link_rx_datagrams"] - before.counters["link_rx_datagrams"]
    overflow = after.counters["drop_rx_overflow"] - before.counters["drop_rx_overflow"]
    period_s = 1.0 / 500
    print(f"under a garbage flood of {sent / 2.1:.0f} datagrams/s: the board made {steps} steps "
          f"in {board_s:.3f} s of its time ({steps / board_s:.0f}/s), missed {missed} periods, "
          f"read {read / board_s:.0f} datagrams/s, its kernel dropped {overflow}; "
          f"THRUST received here {normal:.0f}/s -> {flooded:.0f}/s")
    # at least 10 datagrams a control period (unloaded, it sends 60-150k/s; on a loaded
    # machine the flooder gets less CPU, and the board's 64-a-wake-up budget is what is tested)
    assert sent > 5_000 * 2.1, f"the flood sent only {sent / 2.1:.0f}/s: nothing was tested"
    assert board_s > 1.5
    assert steps / board_s >= 0.9 / period_s
    assert missed <= 0.1 * board_s / period_s
    assert flooded >= 0.5 * normal
    # the share per period (link.h: HAL_RX_PERIOD_MAX), judged on one snapshot: the link
    # status carries both the datagrams read and the steps made (a status request lost in the
    # flood is resent 250 ms later, so the board status's clock is not the link status's)
    periods = after.counters["link_steps"] - before.counters["link_steps"] + missed + 2
    assert read <= 128 * periods, f"read {read} datagrams in {periods} periods"
    if sent > read + 20_000:  # more than any socket buffer holds: the kernel dropped the rest
        assert overflow > 0


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_sigterm_ends_the_board_within_100_ms_under_a_garbage_flood_at_higher_priority(
        board_bin, tmp_path, mode):
    link, proc = start_board(board_bin, tmp_path, mode, nice=10)
    try:
        flood = Flood(tmp_path, link.port, garbage(32), 4.0)
        time.sleep(0.5)
        t0 = time.monotonic()
        proc.proc.send_signal(signal.SIGTERM)
        rc = proc.proc.wait(10)
        latency = time.monotonic() - t0
        sent, _ = flood.finish()
    finally:
        link.close()
        proc.stop()
    import re

    m = re.search(r"exit (\d+) us after the stop signal", proc.stderr_text())
    assert rc == 0 and m, proc.stderr_text()
    own = int(m.group(1)) * 1e-6
    print(f"SIGTERM under a flood of {sent / 4.0:.0f} datagrams/s ({mode}, board at nice 10): "
          f"the board exits {own * 1e3:.1f} ms after the signal; the process is reaped "
          f"{latency * 1e3:.1f} ms after it was sent")
    assert own < 0.1
    # from outside, the scheduler's share too (the board at nice 10 beside the flood and
    # other work on 2 shared cores); before the budget the board ignored SIGTERM for as
    # long as the flood lasted
    assert latency < 0.5


# ---------------------------------------------------------------- finding 7: ARM param1


@pytest.mark.parametrize("param1", [0.5, 1.49, 0.999, 1.0000001, -0.4, 2.0, -1.0, math.nan, math.inf])
def test_arm_disarm_param1_other_than_exactly_1_or_0_is_denied_and_changes_nothing(lockstep_board, param1):
    link = lockstep_board
    ack = link.command_long(MAV_CMD_COMPONENT_ARM_DISARM, param1)
    assert ack.result == 2, f"param1 {param1}: {ack.result}"  # DENIED
    assert link.report().mode == "DISARMED"
    arm(link)
    ack = link.command_long(MAV_CMD_COMPONENT_ARM_DISARM, param1)
    assert ack.result == 2 and link.report().mode == "ARMED"


def test_arm_disarm_param1_exactly_1_arms_and_0_or_minus_0_disarms(lockstep_board):
    link = lockstep_board
    assert link.command_long(MAV_CMD_COMPONENT_ARM_DISARM, 1.0).result == 0
    assert link.report().mode == "ARMED"
    assert link.command_long(MAV_CMD_COMPONENT_ARM_DISARM, -0.0).result == 0
    assert link.report().mode == "DISARMED"


@pytest.mark.parametrize("param1", [0.4, 0.5, 1.5, math.nan])
def test_request_message_id_must_be_an_exact_integer(lockstep_board, param1):
    """A sibling of ARM's param1: a message ID of 0.4 is not HEARTBEAT (0)."""
    assert lockstep_board.command_long(MAV_CMD_REQUEST_MESSAGE, param1).result == 2
    assert lockstep_board.command_long(MAV_CMD_REQUEST_MESSAGE, 0.0).result == 0


# ---------------------------------------------------------------- finding 2: lockstep loss


class LossyLink(MavlinkUdpLink):
    """Loses the first transmission of the samples in `lose_sample`, and throws away the
    first reply to the samples in `lose_reply`, as a flooded kernel would."""

    def __init__(self, *a, lose_sample=(), lose_reply=(), **kw) -> None:
        super().__init__(*a, **kw)
        self.lose_sample = set(lose_sample)
        self.lose_reply = set(lose_reply)
        self.sends: dict[int, int] = {}

    def _send_sample_frame(self, sample: Sample) -> None:
        self.sends[sample.seq] = self.sends.get(sample.seq, 0) + 1
        if sample.seq in self.lose_sample:
            self.lose_sample.discard(sample.seq)
            return
        super()._send_sample_frame(sample)

    def decode_thrust(self, data: bytes):
        r = super().decode_thrust(data)
        if r is not None and r.seq in self.lose_reply:
            self.lose_reply.discard(r.seq)
            return None
        return r


def test_lockstep_recovers_a_lost_sample_and_a_lost_reply_with_the_same_thrust_words(board_bin, tmp_path):
    link = LossyLink(board_bin=board_bin, lose_sample={3, 7}, lose_reply={5, 8})
    proc = BoardProcess(board_bin, [*link.firmware_args(), "--lockstep"],
                        stderr_path=tmp_path / "board.stderr")
    link.open()
    try:
        link.wait_ready(5.0)
        check_lockstep_against_reference(link, 12, 5.0)
        assert all(link.sends[k] == 2 for k in (3, 5, 7, 8)), link.sends
        c = link.report().counters
        assert c["drop_repeated_seq"] == 2                     # the two lost replies
    finally:
        link.close()
        assert proc.stop() == 0, proc.stderr_text()


def test_lockstep_that_cannot_recover_names_the_cause(board_bin, tmp_path):
    link = LossyLink(board_bin=board_bin)
    proc = BoardProcess(board_bin, [*link.firmware_args(), "--lockstep"],
                        stderr_path=tmp_path / "board.stderr")
    link.open()
    try:
        link.wait_ready(5.0)
        link.lose_sample = set()
        link._send_sample_frame = lambda sample: None  # every transmission lost
        with pytest.raises(LinkError) as exc:
            link.exchange(Sample(seq=0, time_us=0, raw=RawInput(0, 0, 0, 0, 0)), 0.6)
        msg = str(exc.value)
        assert "(2 tries)" in msg and "reports no receive overflow" in msg, msg
    finally:
        link.close()
        assert proc.stop() == 0


def test_lockstep_under_an_unlimited_flood_at_higher_priority_finishes_identical_or_names_the_overflow(
        board_bin, tmp_path):
    """`afsmc sil` (host and board at nice 10) while a flood at nice 0 hits the board's port."""
    from afsmc.transport.mavlink_udp import free_udp_port

    port = free_udp_port()
    flood = Flood(tmp_path, port, garbage(32), 25.0)
    t0 = time.monotonic()
    r = subprocess.run(["nice", "-n", "10", sys.executable, "-m", "afsmc.cli", "sil", "paper-known",
                        "--transport", "mavlink-udp", "--endpoint", f"udp:127.0.0.1:{port}",
                        "--duration", "1", "--no-figures", "--out", str(tmp_path / "sil")],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    wall = time.monotonic() - t0
    flood.kill()
    if r.returncode == 0:
        import json

        from afsmc.metrics import u_sha256
        from afsmc.sim import run_closed_loop

        m = json.loads((tmp_path / "sil" / "metrics.json").read_text())
        scenario = load_scenario("paper-known", [], 1.0)
        assert m["u_sha256"] == u_sha256(run_closed_loop(scenario, FixedController(scenario)).u_raw)
        c = m["board"]["counters"]
        print(f"lockstep under a flood: finished bit-identical in {wall:.1f} s (realtime factor "
              f"{m['realtime_factor']:.2f}), board rx_overflow {c.get('drop_rx_overflow')}, "
              f"repeated samples answered {c.get('drop_repeated_seq')}")
    else:
        lines = r.stderr.strip().splitlines()
        print(f"lockstep under a flood stopped after {wall:.1f} s: {lines[-1] if lines else ''}")
        # A clean stop that names the flood: the sample path reads the board's overflow
        # counter; a configuration request lost to the full queue before the run names it too.
        assert r.returncode == 2 and lines and ("overflow" in lines[-1] or "flooded" in lines[-1]), \
            r.stderr[-2000:]
