"""Bad input on the bus, sent with python-can and with can-utils (cansend, cangen: clients this
project did not write). The board drops and counts each kind, never applies a bad value,
keeps controlling, and stays up; the counters are read back over the bus."""

from __future__ import annotations

import subprocess

import pytest

from afsmc.firmware import FixedController, convert
from afsmc.scenario import load_scenario
from afsmc.transport.base import Sample, arm, configure_board
from afsmc.params import board_params_from_raw
from afsmc.transport.vcan import frame_ids

ID = frame_ids()  # message name -> CAN identifier, from the DBC


@pytest.fixture
def armed(board):
    scenario = load_scenario("paper-known", [], 1.0)
    raw = convert.to_raw_params(scenario.controller, scenario.sim.control_rate_hz)
    configure_board(board.link, board_params_from_raw(raw))
    arm(board.link)
    board.ref = FixedController(scenario)
    board.seq = 0
    return board


def good_step(b, k: int):
    """One good lockstep exchange; returns (thrust from the board, thrust the core gives)."""
    raw = convert.RawInput(1000 * k, 50 * k, 900 * k, 10 * k, 0)
    reply = b.link.exchange(Sample(seq=b.seq, time_us=2000 * b.seq, raw=raw), 5.0)
    b.seq += 1
    return reply.thrust_uN, b.ref.step_raw(raw).thrust_uN


def encode(link, name, **v) -> bytes:
    return link.msgs[name].encode(v, scaling=False, strict=False)


def counters(b) -> dict:
    rep = b.link.report(2.0)
    assert rep.mode == "ARMED"
    return rep.counters


def test_python_can_bad_frames_are_dropped_by_reason_and_control_goes_on(armed):
    b, link = armed, armed.link
    got = [good_step(b, 0), good_step(b, 1)]
    before = counters(b)
    link.send_raw(0x123, b"\x01\x02")                          # unknown id
    link.send_raw(ID["THRUST"], bytes(8))                       # the board's own id from elsewhere
    link.send_raw(ID["STATE"], bytes(8), extended=True)         # extended frame
    link.send_raw(ID["STATE"], b"", remote=True, dlc=8)         # remote frame
    link.send_raw(ID["STATE"], bytes(7))                        # wrong lengths
    link.send_raw(ID["SETPOINT_ACC"], bytes(3))
    link.send_raw(ID["PARAM_WRITE"], bytes(8))
    link.send_raw(ID["STATE"], encode(link, "STATE", depth=0, velocity=6_000_000, seq=2))  # > 5 m/s
    link.send_raw(ID["SETPOINT_POS"], encode(link, "SETPOINT_POS", z_d=-20_000_000, z_d_dot=0, seq=2))
    # repeated seq (1) and stale seq (0): setpoint halves and state
    for seq in (1, 0):
        link.send_raw(ID["SETPOINT_POS"], encode(link, "SETPOINT_POS", z_d=5, z_d_dot=0, seq=seq))
        link.send_raw(ID["SETPOINT_ACC"], encode(link, "SETPOINT_ACC", z_d_ddot=0, seq=seq, time=0))
        link.send_raw(ID["STATE"], encode(link, "STATE", depth=5, velocity=0, seq=seq))
    assert link.recv_reply(0.3) is None                         # nothing was stepped
    got += [good_step(b, 2), good_step(b, 3)]
    after = counters(b)
    d = {k: after[k] - before[k] for k in after}
    assert d["drop_unknown_id"] == 4
    assert d["drop_bad_length"] == 3
    assert d["drop_out_of_range"] == 2
    assert d["drop_repeated_seq"] == 3
    assert d["drop_stale_seq"] == 3
    assert all(board == core for board, core in got), got


def test_cansend_parameter_write_out_of_range_is_refused_and_the_old_value_reported(board):
    link = board.link
    idx = link.param_index["BRD_WDG_US"]
    cansend(f"141#{idx:02X}01000000")          # 1 us < 1000 us minimum
    ack = link.wait_for({"PARAM_ACK"}, 2.0)
    assert ack is not None and ack[1]["status"] == "OUT_OF_RANGE" and ack[1]["value"] == 20000
    cansend(f"141#{idx:02X}30750000")          # 30000 us: accepted
    ack = link.wait_for({"PARAM_ACK"}, 2.0)
    assert ack is not None and ack[1]["status"] == "OK" and ack[1]["value"] == 30000
    assert link.report().counters["param_rejected"] == 1


def cansend(frame: str) -> None:
    subprocess.run(["cansend", "vcan0", frame], check=True, timeout=10)


def test_cansend_bad_frames_are_dropped_by_reason_and_control_goes_on(armed):
    b, link = armed, armed.link
    got = [good_step(b, 0)]
    before = counters(b)
    cansend("123#DEADBEEF")                    # unknown id
    cansend("12345678#00")                     # extended id
    cansend("100#R")                           # remote frame
    cansend("100#0011")                        # STATE with 2 bytes
    cansend("141#01")                          # PARAM_WRITE with 1 byte
    cansend("100#00000000808D5B05")            # STATE velocity 6 m/s (0x5B8D80): out of range
    cansend("100#0100000000000000")            # STATE seq 0 again, other words: repeated
    #   (the same words would be answered again: a host's resend, test_vcan_busy_bus.py)
    cansend("100#00000000000000FF")            # STATE seq 255, behind 0: stale
    cansend("102#0000000500000000")            # SETPOINT_ACC seq 5 without its SETPOINT_POS
    assert link.recv_reply(0.3) is None
    # a parameter write from cansend while armed: refused, old value kept
    idx = link.param_index["BRD_WDG_US"]
    cansend(f"141#{idx:02X}30750000")          # 30000 us: in range, but the board is armed
    ack = link.wait_for({"PARAM_ACK"}, 2.0)
    assert ack is not None and ack[1]["status"] == "ARMED" and ack[1]["value"] == 20000
    got += [good_step(b, 1), good_step(b, 2)]
    after = counters(b)
    d = {k: after[k] - before[k] for k in after}
    assert d["drop_unknown_id"] == 3
    assert d["drop_bad_length"] == 2
    assert d["drop_out_of_range"] == 1
    assert d["drop_repeated_seq"] == 1
    assert d["drop_stale_seq"] == 1
    assert d["drop_unpaired"] == 1
    assert d["param_rejected"] == 1
    assert link.param_read("BRD_WDG_US").value == 20000
    assert all(board == core for board, core in got), got


def test_a_flood_is_dropped_and_counted_frame_for_frame_and_control_goes_on(armed):
    b, link = armed, armed.link
    got = [good_step(b, 0)]
    before = counters(b)
    n = 5000
    rep_state = encode(link, "STATE", depth=1, velocity=0, seq=0)   # seq 0 again: repeated
    for i in range(n):
        if i % 2:
            link.send_raw(0x7FF, bytes([i & 0xFF]) * 8)
        else:
            link.send_raw(ID["STATE"], rep_state)
    # can-utils' generator on top: 3000 frames of an unknown id, as fast as it can
    subprocess.run(["cangen", "vcan0", "-g", "0", "-p", "100", "-n", "3000", "-I", "7FE",
                    "-L", "8"], check=True, timeout=120)
    assert b.proc.alive()
    link.drain()
    got += [good_step(b, 1), good_step(b, 2)]
    after = counters(b)
    d = {k: after[k] - before[k] for k in after}
    # every frame is accounted for: seen and dropped by reason, or lost in the full receive queue
    assert d["drop_unknown_id"] + d["drop_repeated_seq"] + d["drop_rx_overflow"] == n + 3000, d
    assert d["drop_repeated_seq"] <= n // 2
    assert all(board == core for board, core in got), got
    print(f"flood: {d['drop_unknown_id']} unknown, {d['drop_repeated_seq']} repeated, "
          f"{d['drop_rx_overflow']} lost in the receive queue")
