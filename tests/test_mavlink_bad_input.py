"""Bad input on the MAVLink link: garbage datagrams, truncated frames, bad CRC, unknown
message IDs, messages for another system ID, a flood. Each is dropped and counted under its
own reason, the board never crashes, and control is unaffected: a lockstep sequence with bad
input interleaved gives the same thrust words as the in-process fixed-point controller."""

from __future__ import annotations

import random
import socket
import struct
import time
from pathlib import Path

import pytest

from afsmc.controller import ControlInput
from afsmc.firmware import convert
from afsmc.firmware.controller import FixedController
from afsmc.scenario import load_scenario
from afsmc.transport import mavlink_dialect as md
from afsmc.transport.base import BoardProcess, LinkError, Sample, arm, configure_board
from afsmc.transport.mavlink_udp import MavlinkUdpLink, crc_mcrf4xx
from afsmc.params import board_params_from_raw

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def board(board_bin, tmp_path):
    link = MavlinkUdpLink(board_bin=board_bin)
    proc = BoardProcess(board_bin, [*link.firmware_args(), "--lockstep"],
                        stderr_path=tmp_path / "board.stderr")
    link.open()
    link.wait_ready(5.0)
    link.proc = proc
    yield link
    link.close()
    assert proc.stop() == 0, proc.stderr_text()
    assert "mavlink: rx" in proc.stderr_text()  # clean shutdown summary, no crash


@pytest.fixture
def attacker(board):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.connect(("127.0.0.1", board.port))
    yield s
    s.close()


def _frame(msgid: int, payload: bytes, crc_extra: int, sysid: int = 250, compid: int = 190,
           seq: int = 0) -> bytes:
    hdr = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, sysid, compid,
                      msgid & 0xFFFF, msgid >> 16)
    return hdr + payload + struct.pack("<H", crc_mcrf4xx(hdr[1:] + payload + bytes((crc_extra,))))


def _param_set(d, target_system: int, value: float = 60.0) -> bytes:
    mav = d.MAVLink(None, srcSystem=250, srcComponent=190)
    return d.MAVLink_param_set_message(target_system, 1, b"CTL_MASS_HAT", value,
                                       d.MAV_PARAM_TYPE_REAL32).pack(mav)


def _counts(board) -> dict[str, int]:
    return board.link_status()


def _delta(before: dict, after: dict) -> dict:
    return {k: after[k] - before[k] for k in after if after[k] != before[k]}


def test_garbage_datagrams_are_counted_as_garbage(board, attacker):
    before = _counts(board)
    rng = random.Random(1)
    n_bytes = 0
    for _ in range(50):
        junk = bytes(rng.choice([b for b in range(256) if b not in (0xFD, 0xFE)])
                     for _ in range(rng.randint(1, 60)))
        attacker.send(junk)
        n_bytes += len(junk)
    d = _delta(before, _counts(board))
    assert d.pop("rx_garbage") == n_bytes
    assert d.pop("rx_datagrams") == 50 + 1  # + the status request itself
    assert set(d) <= {"rx_ok", "tx_datagrams"}


def test_truncated_frames_are_counted_and_do_not_swallow_the_next_datagram(board, attacker):
    d_ = md.load()
    good = _param_set(d_, 1)
    before = _counts(board)
    for cut in (1, 5, 10, len(good) - 1):
        attacker.send(good[:cut])
    d = _delta(before, _counts(board))
    assert d["rx_garbage"] == 4
    assert "rx_ok" in d and d.get("rx_bad_crc", 0) == 0  # the request right after still parsed


def test_bad_crc_is_counted_and_not_applied(board, attacker):
    d_ = md.load()
    bad = bytearray(_param_set(d_, 1, 70.0))
    bad[-1] ^= 0xFF
    before = _counts(board)
    attacker.send(bytes(bad))
    after = _counts(board)
    assert after["rx_bad_crc"] - before["rx_bad_crc"] == 1
    assert board.param_read("CTL_MASS_HAT").value == 50 * 65536


def test_unknown_message_ids_are_counted(board, attacker):
    before = _counts(board)
    attacker.send(_frame(54999, b"\x01\x02\x03", 0))     # not in the dialect: CRC unknowable
    d_ = md.load()
    mav = d_.MAVLink(None, srcSystem=250, srcComponent=190)
    attacker.send(d_.MAVLink_system_time_message(0, 0).pack(mav))  # known, not handled
    after = _counts(board)
    assert after["rx_unknown_id"] - before["rx_unknown_id"] == 2


def test_messages_for_another_system_are_counted_and_ignored(board, attacker):
    d_ = md.load()
    before = _counts(board)
    attacker.send(_param_set(d_, 42, 70.0))
    mav = d_.MAVLink(None, srcSystem=250, srcComponent=190)
    attacker.send(d_.MAVLink_command_long_message(42, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav))
    attacker.send(d_.MAVLink_afsmc_state_sample_message(0, 0, 1, 2, 3, 4, 5, 42, 1).pack(mav))
    after = _counts(board)
    assert after["rx_other_target"] - before["rx_other_target"] == 3
    assert board.param_read("CTL_MASS_HAT").value == 50 * 65536
    assert board.report().mode == "DISARMED"


def test_a_flood_is_survived_and_counted(board, attacker):
    rng = random.Random(2)
    before = _counts(board)
    tx_before = board.datagrams_tx
    sent = 0
    for i in range(20000):
        try:
            attacker.send(bytes(rng.getrandbits(8) for _ in range(8)) if i % 2 else b"\xfd\x05")
            sent += 1
        except (BlockingIOError, ConnectionRefusedError):
            pass
    # On a loaded machine the board may still be draining the flood when we ask, and a request
    # can be dropped with it (then counted as lost like any flood datagram): ask until it
    # answers, and count every request we sent.
    deadline = time.monotonic() + 30.0
    while True:
        try:
            rep = board.report(2.0)
            break
        except LinkError:
            assert time.monotonic() < deadline, "the board stopped answering after the flood"
    after = _counts(board)
    got = after["rx_datagrams"] - before["rx_datagrams"]
    lost = rep.counters["drop_rx_overflow"]
    requests = board.datagrams_tx - tx_before
    assert got + lost == sent + requests  # every datagram seen by the board or counted as lost
    assert board.proc.alive()


def test_bad_input_interleaved_with_lockstep_does_not_change_the_thrust(board, attacker):
    sc = load_scenario("paper-known", [])
    raw = convert.to_raw_params(sc.controller, sc.sim.control_rate_hz)
    configure_board(board, board_params_from_raw(raw))
    arm(board)
    ref = FixedController(sc)
    d_ = md.load()
    mav = d_.MAVLink(None, srcSystem=250, srcComponent=190)
    rng = random.Random(3)
    bad = [b"\x00garbage", _param_set(d_, 1, 99.0)[:-3], _frame(54999, b"\x01", 0),
           d_.MAVLink_afsmc_state_sample_message(0, 7, 9, 9, 9, 9, 9, 42, 1).pack(mav),
           bytes(bytearray(_param_set(d_, 1, 1.0))[:-1] + b"\x00")]
    for i in range(2000):
        inp = ControlInput(i * 0.002, rng.uniform(0.29, 0.31), rng.uniform(-0.01, 0.01), 0.3,
                           rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01))
        if i % 7 == 0:
            attacker.send(rng.choice(bad))
        r = board.exchange(Sample(seq=i, time_us=2000 * i, raw=convert.quantise_input(inp)), 1.0)
        assert r.thrust_uN == ref.step(inp).u_raw, i
    c = board.link_status()
    assert c["rx_garbage"] > 0 and c["rx_unknown_id"] > 0 and c["rx_other_target"] > 0
    assert c["rx_bad_crc"] > 0


def test_a_configuration_request_never_answered_names_the_tries_and_a_flooded_or_gone_board():
    """A port that takes datagrams and never answers (a board gone, or one whose kernel queue
    a flood keeps full): the request is sent CONTROL_TRIES times, then one line says so."""
    from afsmc.transport.mavlink_udp import CONTROL_TRIES

    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    link = MavlinkUdpLink(endpoint=f"udp:127.0.0.1:{sink.getsockname()[1]}")
    link.open()
    try:
        with pytest.raises(LinkError) as e:
            link.param_read("CTL_GAMMA", timeout_s=0.05)
        assert str(e.value) == (f"no PARAM_VALUE for CTL_GAMMA within 0.05 s ({CONTROL_TRIES} tries): "
                                "the board is gone or its receive queue is flooded")
        with pytest.raises(LinkError, match=r"^no COMMAND_ACK for command 400 within 0.05 s "
                                            rf"\({CONTROL_TRIES} tries\): the board is gone"):
            link.command_long(400, 1.0, timeout_s=0.05)
        sink.settimeout(1.0)
        got = [sink.recv(4096) for _ in range(2 * CONTROL_TRIES)]   # every try was sent
        assert len(got) == 2 * CONTROL_TRIES
    finally:
        link.close()
        sink.close()
