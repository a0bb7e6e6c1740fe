"""What the MAVLink adapter sends, message by message and field by field, in process
(build/host/libafsmc_mav_inproc.so, HAL time given by hand): the 1 Hz and 10 Hz messages,
the answer to a state sample, the parameter protocol against the documented table
(protocol/PROTOCOL.md) and the commands. Expected values are worked out by hand: a state
sample 0.2 m below z_d on the first step after ARM with the paper's defaults gives
s = lambda z~ = 0.12 m/s and u = -K = -(m^ mu eta + delta) = -10 N."""

from __future__ import annotations

import ctypes
import os
import math
import struct
import subprocess
from pathlib import Path
from fractions import Fraction

import pytest

from afsmc.transport import mavlink_dialect as md
from support import REPO_ROOT

from test_board_edges import PARAMS as DOC_PARAMS   # the documented table (PROTOCOL.md)

# AFSMC_MAV_INPROC_LIB: another build of it (tests/test_mavlink_asan.py: under ASan and UBSan)
LIB = Path(os.environ.get("AFSMC_MAV_INPROC_LIB")
           or REPO_ROOT / "build" / "host" / "libafsmc_mav_inproc.so")
PEER_SYS, PEER_COMP = 250, 190
ARM_DISARM, REQUEST_MESSAGE, REQUEST_CAPS, CLEAR_COUNTERS = 400, 512, 520, 54100
ACCEPTED, DENIED, UNSUPPORTED = 0, 2, 3
PERIODIC = ["HEARTBEAT", "SYS_STATUS", "AFSMC_LINK_STATUS", "AFSMC_BOARD_STATUS"]
TELEMETRY = ["NAMED_VALUE_FLOAT"] * 4 + ["ACTUATOR_OUTPUT_STATUS"]
# SI value of one raw LSB of each parameter, from the raw format column of PROTOCOL.md
LSB = {"CTL_MASS_HAT": Fraction(1, 2**16), "CTL_DRAG_HAT": Fraction(10**6, 2**36),
       "CTL_MU": Fraction(1, 2**16), "CTL_DRAG_BND": Fraction(10**6, 2**36),
       "CTL_DELTA": Fraction(1, 10**6), "CTL_LAMBDA": Fraction(1, 2**24),
       "CTL_ETA": Fraction(1, 16 * 10**6), "CTL_PHI": Fraction(1, 16 * 10**6),
       "CTL_GAMMA": Fraction(1, 2**16), "CTL_PERIOD": Fraction(1, 10**6),
       **{f"CTL_CENTRE_{k}": Fraction(1, 16 * 10**6) for k in range(7)},
       "CTL_THR_LIM": Fraction(1, 10**6), "CTL_SMOOTHING": Fraction(1),
       "BRD_WDG_US": Fraction(1, 10**6), "BRD_THR_MAX": Fraction(1, 10**6),
       "BRD_THR_MIN": Fraction(1, 10**6), "BRD_TELEM_DIV": Fraction(1),
       "BRD_HB_MS": Fraction(1, 1000), "BRD_MODE": Fraction(1),
       # the sensor mode's (issue 11)
       **{f"SNS_PROM{k}": Fraction(1) for k in range(7)},
       "SNS_DENSITY": Fraction(1, 1000), "SNS_SURFACE": Fraction(10),
       "SNS_TMO_US": Fraction(1, 10**6), "SNS_GATE_UM": Fraction(1, 10**6), "SNS_STUCK_N": Fraction(1),
       "EST_ALPHA": Fraction(1, 2**16), "EST_BETA": Fraction(1, 2**16),
       "EST_SNS_PERIOD": Fraction(1, 10**6), "EST_ACC_LSB": Fraction(1, 10**6 * 2**8),
       "EST_ACC_OFS": Fraction(1, 10**6), "THR_COUNT": Fraction(1), "THR_FMIN": Fraction(1, 10**6),
       **{f"THR_US_{s}{k}": Fraction(1, 10**6) for s in "FR" for k in range(6)},
       **{f"THR_N_{s}{k}": Fraction(1, 1000) for s in "FR" for k in range(6)}}


def f32(x) -> float:
    """The float32 nearest to x, as a Python float."""
    return struct.unpack("<f", struct.pack("<f", float(x)))[0]


@pytest.fixture(scope="module")
def so():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), str(LIB.relative_to(REPO_ROOT))],
                   check=True, stdout=subprocess.DEVNULL)
    lib = ctypes.CDLL(str(LIB))
    lib.mav_inproc_sizeof.restype = ctypes.c_uint32
    lib.mav_inproc_init.argtypes = [ctypes.c_void_p, ctypes.c_int]
    lib.mav_inproc_rx.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint32]
    lib.mav_inproc_rx.restype = ctypes.c_uint32
    lib.mav_inproc_poll.argtypes = [ctypes.c_void_p, ctypes.c_uint32]
    lib.mav_inproc_take.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.mav_inproc_take.restype = ctypes.c_uint32
    lib.mav_inproc_param_raw.argtypes = [ctypes.c_void_p, ctypes.c_uint32]
    lib.mav_inproc_param_raw.restype = ctypes.c_int32
    lib.mav_inproc_fail_tx.argtypes = [ctypes.c_void_p, ctypes.c_uint32]
    return lib


class Bench:
    def __init__(self, so):
        self.so = so
        self.p = ctypes.create_string_buffer(so.mav_inproc_sizeof())
        so.mav_inproc_init(self.p, 1)
        self.d = md.load()
        self.gcs = self.d.MAVLink(None, srcSystem=PEER_SYS, srcComponent=PEER_COMP)
        self.rxp = self.d.MAVLink(None, srcSystem=0, srcComponent=0)

    def sent(self):
        out = []
        buf = ctypes.create_string_buffer(300)
        while (n := self.so.mav_inproc_take(self.p, buf)) != 0:
            msgs = self.rxp.parse_buffer(buf.raw[:n])
            assert msgs and len(msgs) == 1, buf.raw[:n]
            out.append(msgs[0])
        return out

    def send(self, msg):
        data = msg.pack(self.gcs)
        self.so.mav_inproc_rx(self.p, data, len(data))
        return self.sent()

    def raw(self, data: bytes):
        self.so.mav_inproc_rx(self.p, data, len(data))
        return self.sent()

    def poll(self, ms):
        self.so.mav_inproc_poll(self.p, ms)
        return self.sent()

    def cmd(self, command, p1=0.0, target=(1, 1)):
        return self.send(self.d.MAVLink_command_long_message(*target, command, 0, p1,
                                                             0, 0, 0, 0, 0, 0))

    def sample(self, seq, depth_um=0, time_us=None, z_d_um=0):
        return self.send(self.d.MAVLink_afsmc_state_sample_message(
            seq * 2000 if time_us is None else time_us, seq, depth_um, 0, z_d_um, 0, 0, 1, 1))

    def param_set(self, name, value, target=(1, 1)):
        return self.send(self.d.MAVLink_param_set_message(*target, name.encode(), value, 9))

    def status(self):
        return {m.get_type(): m for m in self.cmd(REQUEST_MESSAGE, 54103.0)}.get("AFSMC_BOARD_STATUS")


def types(msgs):
    return [m.get_type() for m in msgs]


def text(msgs):
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


@pytest.fixture
def bench(so):
    """A board after its first housekeeping call at HAL time 0 (what it then sent is kept in
    bench.boot: the boot's mode announcement and the first 1 Hz messages)."""
    b = Bench(so)
    b.boot = b.poll(0)
    return b


# ---------------------------------------------------------------- periodic messages


def test_periodic_messages_at_1hz_with_their_fields_before_any_sample(bench):
    msgs = bench.boot
    assert types(msgs) == ["STATUSTEXT", "HEARTBEAT"] + PERIODIC   # no telemetry before a step
    assert text(msgs) == ["AFSMC board: DISARMED"]
    hb, sys_, link, board = msgs[2:]
    assert (hb.type, hb.autopilot, hb.base_mode, hb.system_status, hb.custom_mode,
            hb.mavlink_version) == (12, 0, 1, 3, 0, 3)  # SUBMARINE, GENERIC, CUSTOM_MODE, STANDBY
    assert (sys_.voltage_battery, sys_.current_battery, sys_.battery_remaining) == (65535, -1, -1)
    assert (sys_.drop_rate_comm, sys_.errors_comm, sys_.errors_count1, sys_.errors_count2,
            sys_.errors_count3, sys_.errors_count4) == (0, 0, 0, 0, 0, 0)
    assert link.tx_datagrams == 5 and link.rx_ok == 0 and link.steps == 0   # 5: itself included
    assert (board.mode, board.faults, board.clock_sim, board.last_config_status) == (0, 0, 1, 0)
    assert bench.poll(999) == []
    assert types(bench.poll(1000)) == PERIODIC
    assert bench.poll(1999) == []


def test_heartbeat_shows_armed_and_the_mode_change_is_announced(bench):
    msgs = bench.cmd(ARM_DISARM, 1.0)
    assert types(msgs) == ["COMMAND_ACK", "STATUSTEXT", "HEARTBEAT"]
    ack, st, hb = msgs
    assert (ack.command, ack.result, ack.target_system, ack.target_component) == (
        ARM_DISARM, ACCEPTED, PEER_SYS, PEER_COMP)
    assert (st.severity, st.text) == (5, "AFSMC board: ARMED")
    assert (hb.base_mode, hb.system_status, hb.custom_mode) == (1 | 128, 4, 1)  # ARMED, ACTIVE
    msgs = bench.cmd(ARM_DISARM, 0.0)
    assert text(msgs) == ["AFSMC board: DISARMED"]
    assert msgs[-1].base_mode == 1 and msgs[-1].system_status == 3


def test_state_sample_is_answered_by_one_thrust_with_every_field(bench):
    assert bench.cmd(ARM_DISARM, 1.0)[0].result == ACCEPTED
    msgs = bench.sample(5, depth_um=200_000, time_us=12345)
    assert types(msgs) == ["AFSMC_THRUST"]
    t = msgs[0]
    assert (t.time_us, t.seq, t.thrust_uN, t.s_q4, t.d_hat_uN, t.k_uN, t.step, t.mode,
            t.flags) == (12345, 5, -10_000_000, 1_920_000, 0, 10_000_000, 1, 1, 0)
    t = bench.sample(6, depth_um=-200_000, time_us=14345)[0]
    # the other way: s on the left shoulder, whose D^ the first step (right shoulder) left at
    # zero: u = +K
    assert (t.time_us, t.seq, t.step, t.thrust_uN, t.d_hat_uN, t.k_uN, t.s_q4) == (
        14345, 6, 2, 10_000_000, 0, 10_000_000, -1_920_000)


def test_telemetry_at_10hz_carries_the_last_step_in_si_units(bench):
    bench.cmd(ARM_DISARM, 1.0)
    bench.sample(0, depth_um=200_000)
    msgs = bench.poll(100)
    assert types(msgs) == TELEMETRY
    named = {m.name: (m.value, m.time_boot_ms) for m in msgs[:4]}
    assert named == {"s": (f32(0.12), 100), "d_hat": (0.0, 100), "K": (10.0, 100),
                     "u": (-10.0, 100)}
    act = msgs[4]
    assert (act.time_usec, act.active, act.actuator[0]) == (100_000, 1, -10.0)
    assert bench.poll(199) == []
    assert types(bench.poll(200)) == TELEMETRY


def test_thrust_flags_limited_and_forced_zero(bench):
    t = bench.sample(0, depth_um=200_000)[0]
    assert (t.thrust_uN, t.flags, t.mode, t.step) == (0, 0x08, 0, 0)        # not armed
    assert bench.param_set("BRD_THR_MIN", -1.0)[0].param_value == -1.0
    bench.cmd(ARM_DISARM, 1.0)
    t = bench.sample(1, depth_um=200_000)[0]
    assert (t.thrust_uN, t.flags) == (-1_000_000, 0x01)                      # board limit


def test_drop_rate_and_error_counts_in_sys_status(bench):
    bench.raw(b"\x00\x01\x02")                              # 3 bytes of garbage
    bench.send(bench.d.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))  # accepted
    bench.send(bench.d.MAVLink_param_request_read_message(7, 1, b"CTL_MU", -1))  # other target
    sys_ = {m.get_type(): m for m in bench.poll(1000)}["SYS_STATUS"]
    drops, seen = 4, 5                                      # 3 garbage + 1 other target; + 1 ok
    assert sys_.errors_comm == drops and sys_.drop_rate_comm == drops * 10000 // seen
    assert sys_.errors_count1 == 3 and sys_.errors_count2 == 0


# ---------------------------------------------------------------- parameters


def test_param_list_is_the_documented_table_in_si_units(bench):
    msgs = bench.send(bench.d.MAVLink_param_request_list_message(1, 1))
    assert types(msgs) == ["PARAM_VALUE"] * len(DOC_PARAMS)
    for i, (m, (name, lo, hi, default)) in enumerate(zip(msgs, DOC_PARAMS)):
        assert (m.param_id, m.param_index, m.param_count, m.param_type) == (name, i, len(DOC_PARAMS), 9)
        assert m.param_value == f32(default * LSB[name]), name


def nearest_raw(si: float, lsb: Fraction) -> int:
    """The raw word nearest to an SI value (half away from zero; no tie is used here)."""
    q = Fraction(si) / lsb
    return int(math.copysign(math.floor(abs(q) + Fraction(1, 2)), q))


@pytest.mark.parametrize("index,name", list(enumerate(p[0] for p in DOC_PARAMS)))
def test_param_set_in_si_units_stores_the_nearest_raw_word_and_echoes_it(bench, index, name):
    """The SI value of a raw word near each documented bound and in the middle, as a
    float32: the board stores the raw word nearest to it (the documented scale) and answers
    that word's SI value."""
    _, lo, hi, _ = DOC_PARAMS[index]
    lsb = LSB[name]
    checked = 0
    for raw in (lo, hi, (lo + hi) // 2, lo + 12345, hi - 54321):
        si = f32(raw * lsb)
        want = nearest_raw(si, lsb)
        if not lo <= want <= hi:
            continue                                 # float32 rounding left the range
        msgs = bench.param_set(name, si)
        assert types(msgs) == ["PARAM_VALUE"], (name, raw, text(msgs))
        assert bench.so.mav_inproc_param_raw(bench.p, index) == want, (name, si)
        assert msgs[0].param_value == f32(want * lsb)
        checked += 1
    assert checked >= 3, name


def test_param_set_refusals_answer_the_old_value_and_say_why(bench):
    msgs = bench.param_set("CTL_MU", 0.5)
    assert [m.param_value for m in msgs if m.get_type() == "PARAM_VALUE"] == [1.0]
    assert text(msgs) == ["PARAM_SET CTL_MU refused: out of range"]
    assert text(bench.param_set("CTL_MU", math.nan)) == ["PARAM_SET CTL_MU refused: not finite"]
    assert text(bench.param_set("CTL_MU", 1e30)) == ["PARAM_SET CTL_MU refused: out of range"]
    assert text(bench.param_set("NO_SUCH_PARAM", 1.0)) == ["PARAM_SET: unknown parameter"]
    bench.cmd(ARM_DISARM, 1.0)
    assert text(bench.param_set("CTL_MU", 2.0)) == ["PARAM_SET CTL_MU refused: armed"]
    assert bench.param_set("CTL_MU", 2.0)[0].param_value == 1.0
    assert bench.param_set("CTL_MU", 2.0, target=(9, 1)) == []       # other target: no answer


def refusals(msgs):
    return [(m.param_id, m.param_index, m.reason) for m in msgs
            if m.get_type() == "AFSMC_PARAM_REFUSED"]


def test_param_set_refusals_carry_their_reason_as_a_code_after_the_value_kept(bench):
    d = bench.d
    msgs = bench.param_set("CTL_MU", 0.5)
    assert types(msgs)[:2] == ["PARAM_VALUE", "AFSMC_PARAM_REFUSED"]
    assert refusals(msgs) == [("CTL_MU", 2, d.AFSMC_PARAM_REFUSAL_OUT_OF_RANGE)]
    assert refusals(bench.param_set("CTL_MU", math.nan)) == [
        ("CTL_MU", 2, d.AFSMC_PARAM_REFUSAL_NOT_FINITE)]
    assert refusals(bench.param_set("CTL_MU", 1e30)) == [
        ("CTL_MU", 2, d.AFSMC_PARAM_REFUSAL_OUT_OF_RANGE)]
    assert refusals(bench.param_set("NO_SUCH_PARAM", 1.0)) == [
        ("NO_SUCH_PARAM", 0xFFFF, d.AFSMC_PARAM_REFUSAL_UNKNOWN)]
    assert refusals(bench.param_set("CTL_MU", 2.0)) == []                  # accepted
    bench.cmd(ARM_DISARM, 1.0)
    assert refusals(bench.param_set("CTL_MU", 1.5)) == [("CTL_MU", 2, d.AFSMC_PARAM_REFUSAL_ARMED)]


def test_arm_while_armed_is_accepted_and_says_already_as_the_can_link_does(bench):
    d = bench.d
    first = bench.cmd(ARM_DISARM, 1.0)[0]
    assert (first.result, first.result_param2) == (ACCEPTED, d.AFSMC_CMD_DETAIL_DONE)
    again = bench.cmd(ARM_DISARM, 1.0)[0]
    assert (again.result, again.result_param2) == (ACCEPTED, d.AFSMC_CMD_DETAIL_ALREADY)
    assert bench.status().mode == d.AFSMC_BOARD_MODE_ARMED


def test_param_read_by_name_by_index_and_unknown(bench):
    m = bench.send(bench.d.MAVLink_param_request_read_message(1, 1, b"CTL_GAMMA", -1))
    assert (m[0].param_id, m[0].param_value, m[0].param_index) == ("CTL_GAMMA", 150.0, 8)
    m = bench.send(bench.d.MAVLink_param_request_read_message(0, 0, b"", 23))
    assert (m[0].param_id, m[0].param_value) == ("BRD_HB_MS", f32(0.1))
    m = bench.send(bench.d.MAVLink_param_request_read_message(1, 1, b"", len(DOC_PARAMS)))
    assert text(m) == ["PARAM_REQUEST_READ: unknown parameter"]
    m = bench.send(bench.d.MAVLink_param_request_read_message(1, 1, b"CTL_GAMM", -1))
    assert text(m) == ["PARAM_REQUEST_READ: unknown parameter"]


# ---------------------------------------------------------------- commands


def test_commands_requests_and_refusals(bench):
    ack = bench.cmd(ARM_DISARM, 2.0)
    assert (ack[0].command, ack[0].result) == (ARM_DISARM, DENIED)
    m = bench.cmd(REQUEST_MESSAGE, 0.0)                      # HEARTBEAT
    assert types(m) == ["COMMAND_ACK", "HEARTBEAT"] and m[0].result == ACCEPTED
    m = bench.cmd(REQUEST_MESSAGE, 1.0)                      # SYS_STATUS
    assert types(m) == ["COMMAND_ACK", "SYS_STATUS"]
    m = bench.cmd(REQUEST_MESSAGE, 54102.0)
    assert types(m) == ["COMMAND_ACK", "AFSMC_LINK_STATUS"]
    m = bench.cmd(REQUEST_MESSAGE, 33.0)                     # not offered
    assert types(m) == ["COMMAND_ACK"] and m[0].result == DENIED
    m = bench.cmd(REQUEST_CAPS, 1.0)
    assert types(m) == ["COMMAND_ACK", "AUTOPILOT_VERSION"]
    # MAVLINK2 | PARAM_FLOAT | PARAM_ENCODE_C_CAST
    assert m[1].capabilities == 8192 | 2 | 131072 and m[1].flight_sw_version == 0x00010000
    m = bench.cmd(12345, 0.0)
    assert (m[0].command, m[0].result) == (12345, UNSUPPORTED)
    assert bench.status().cmd_rejected == 1
    assert bench.cmd(ARM_DISARM, 1.0, target=(1, 7)) == []    # another component
    assert bench.status().mode == 0


def test_arm_refused_by_the_controller_says_so_with_the_status(bench):
    assert types(bench.param_set("CTL_CENTRE_0", 1.0)) == ["PARAM_VALUE"]   # not increasing
    m = bench.cmd(ARM_DISARM, 1.0)
    assert (m[0].result, m[0].result_param2) == (DENIED, 12)                  # AFSMC_ERR_CENTRES
    assert text(m) == ["ARM refused: parameters rejected by the controller"]
    st = bench.status()
    assert (st.mode, st.faults, st.last_config_status, st.cmd_rejected) == (0, 0x02, 12, 1)


def test_clear_counters_zeroes_board_and_link_counters(bench):
    bench.raw(b"\x00")
    bench.cmd(12345, 0.0)
    m = bench.cmd(CLEAR_COUNTERS, 0.0)
    assert (m[0].command, m[0].result) == (CLEAR_COUNTERS, ACCEPTED)
    st = bench.status()
    assert st.cmd_rejected == 0
    link = {x.get_type(): x for x in bench.cmd(REQUEST_MESSAGE, 54102.0)}["AFSMC_LINK_STATUS"]
    assert (link.rx_garbage, link.rx_ok) == (0, 2)     # the two requests since the clear


def test_ftp_is_refused_at_once_with_a_nak(bench):
    payload = bytes([7, 0, 1, 4, 0, 0, 0, 0]) + bytes(243)   # seq 7, session 1, opcode 4
    m = bench.send(bench.d.MAVLink_file_transfer_protocol_message(0, 1, 1, list(payload)))
    assert types(m) == ["FILE_TRANSFER_PROTOCOL"]
    r = bytes(m[0].payload)
    assert (m[0].target_system, m[0].target_component) == (PEER_SYS, PEER_COMP)
    assert (r[0] | r[1] << 8, r[2], r[3], r[4], r[5], r[12]) == (8, 1, 129, 1, 4, 10)


def test_sys_status_sums_every_kind_of_drop(bench):
    """One message of each kind the link drops, with a signing key set: errors_comm is their
    sum (8), errors_count1 framing (bad CRC, garbage), errors_count2 signing (unsigned, bad
    signature, replay), and the drop rate their share of all messages seen, in 1/10000."""
    key = bytes(range(32))
    t0 = 30_000_000_000_000
    bench.so.mav_inproc_set_key.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint64]
    bench.so.mav_inproc_set_key(bench.p, key, t0)
    d = bench.d
    signed = d.MAVLink(None, srcSystem=PEER_SYS, srcComponent=PEER_COMP)
    signed.signing.secret_key, signed.signing.sign_outgoing = key, True
    signed.signing.link_id, signed.signing.timestamp = 1, t0 + 1
    wrong = d.MAVLink(None, srcSystem=PEER_SYS + 1, srcComponent=PEER_COMP)
    wrong.signing.secret_key, wrong.signing.sign_outgoing = bytes(32), True
    wrong.signing.link_id, wrong.signing.timestamp = 1, t0 + 1
    good = d.MAVLink_param_set_message(1, 1, b"CTL_MU", 2.0, 9).pack(signed)
    bench.raw(good)                                                        # rx_ok
    bench.raw(good)                                                        # replay
    bench.raw(b"\x00")                                                     # garbage
    bad = bytearray(d.MAVLink_param_set_message(1, 1, b"CTL_MU", 3.0, 9).pack(signed))
    bad[-14] ^= 0x5A
    bench.raw(bytes(bad))                                                  # bad CRC
    bench.raw(d.MAVLink_system_time_message(1, 2).pack(signed))            # unknown id
    bench.raw(d.MAVLink_param_request_read_message(7, 1, b"CTL_MU", -1).pack(signed))  # other target
    bench.send(d.MAVLink_param_set_message(1, 1, b"CTL_MU", 2.0, 9))       # unsigned
    bench.raw(d.MAVLink_param_set_message(1, 1, b"CTL_MU", 2.0, 9).pack(wrong))  # bad signature
    bench.raw(d.MAVLink_param_set_message(1, 1, b"NOPE", 2.0, 9).pack(signed))   # bad value
    msgs = {m.get_type(): m for m in bench.poll(1000)}
    link, sys_ = msgs["AFSMC_LINK_STATUS"], msgs["SYS_STATUS"]
    assert (link.rx_ok, link.rx_bad_crc, link.rx_garbage, link.rx_unknown_id, link.rx_other_target,
            link.rx_unsigned, link.rx_bad_signature, link.rx_replay, link.rx_bad_value) == (
        1, 1, 1, 1, 1, 1, 1, 1, 1)
    assert (sys_.errors_comm, sys_.errors_count1, sys_.errors_count2) == (8, 2, 3)
    assert sys_.drop_rate_comm == 8 * 10000 // 9


# ---------------------------------------------------------------- fields set by no branch


def test_sys_status_fields_the_board_has_no_value_for_are_zero(bench):
    """SYS_STATUS's sensor bitmasks and load are not the board's to report: 0, on the first
    message and on one sent after a busy stack (a full parameter list)."""
    for msgs in (bench.boot, [*bench.send(bench.d.MAVLink_param_request_list_message(1, 1)),
                              *bench.cmd(REQUEST_MESSAGE, 1.0)]):
        sys_ = [m for m in msgs if m.get_type() == "SYS_STATUS"][0]
        assert (sys_.onboard_control_sensors_present, sys_.onboard_control_sensors_enabled,
                sys_.onboard_control_sensors_health, sys_.load) == (0, 0, 0, 0)
        assert (sys_.onboard_control_sensors_present_extended,
                sys_.onboard_control_sensors_enabled_extended,
                sys_.onboard_control_sensors_health_extended) == (0, 0, 0)


def test_command_ack_progress_is_zero(bench):
    """COMMAND_ACK.progress (0..100 for a command in progress) is 0: every answer is final."""
    bench.send(bench.d.MAVLink_param_request_list_message(1, 1))   # dirty the stack first
    for p1, command in ((1.0, ARM_DISARM), (2.0, ARM_DISARM), (0.0, 12345), (1.0, REQUEST_MESSAGE)):
        ack = bench.cmd(command, p1)[0]
        assert (ack.command, ack.progress) == (command, 0), (command, p1)


def test_sys_status_counts_saturate_at_65535(bench):
    """70 000 bytes of garbage in one datagram: rx_garbage = 70 000 (AFSMC_LINK_STATUS is
    32-bit), SYS_STATUS's u16 counts stop at 65535 (not 65534, not 70 000 mod 2^16 = 4464)."""
    bench.raw(bytes(70_000))
    msgs = {m.get_type(): m for m in bench.poll(1000)}
    assert msgs["AFSMC_LINK_STATUS"].rx_garbage == 70_000
    assert (msgs["SYS_STATUS"].errors_comm, msgs["SYS_STATUS"].errors_count1) == (65535, 65535)
    assert msgs["SYS_STATUS"].drop_rate_comm == 10000


def test_sys_status_counts_stop_at_65535_from_exactly_65536(bench):
    """The u16 counts' edge: 65 535 garbage bytes read 65535; one byte more (65 536, 0 modulo
    2^16) still reads 65535."""
    bench.raw(bytes(65_535))
    sys_status = {m.get_type(): m for m in bench.poll(1000)}["SYS_STATUS"]
    assert (sys_status.errors_comm, sys_status.errors_count1) == (65535, 65535)
    bench.raw(bytes(1))
    sys_status = {m.get_type(): m for m in bench.poll(2000)}["SYS_STATUS"]
    assert (sys_status.errors_comm, sys_status.errors_count1) == (65535, 65535)


def test_sends_the_hal_refuses_are_counted_in_board_status(bench):
    """A send the HAL refuses (a full socket buffer) is lost and counted: the PARAM_SET's one
    answer refused, then the first two of the three answers to an ARM (COMMAND_ACK, the mode
    STATUSTEXT, HEARTBEAT): BOARD_STATUS.tx_failed = 3, and the board is armed all the same."""
    assert bench.status().tx_failed == 0
    bench.so.mav_inproc_fail_tx(bench.p, 1)
    assert bench.param_set("CTL_MU", 2.0) == []
    assert bench.so.mav_inproc_param_raw(bench.p, 2) == 2 * 65536   # taken, only its echo lost
    bench.so.mav_inproc_fail_tx(bench.p, 2)
    assert types(bench.cmd(ARM_DISARM, 1.0)) == ["HEARTBEAT"]
    st = bench.status()
    assert (st.tx_failed, st.mode) == (3, 1)


def test_a_refused_name_that_fills_the_16_byte_field_is_echoed_whole(bench):
    name = "ABCDEFGHIJKLMNOP"                                  # 16 characters, no NUL
    assert refusals(bench.param_set(name, 1.0)) == [
        (name, 0xFFFF, bench.d.AFSMC_PARAM_REFUSAL_UNKNOWN)]


# ---------------------------------------------------------------- THRUST flags alone


def test_thrust_flag_core_sat_alone(bench):
    """20 m below z_d: s = lambda z~ = 0.6/s * 20 m = 12 m/s, beyond the core's s range (2^23
    um/s = 8.39 m/s): s is clamped (a core saturation event) and sat(s/phi) = 1, u = -K =
    -10 N, within the board limits. flags = 0x02 (core_sat) and nothing else."""
    bench.cmd(ARM_DISARM, 1.0)
    t = bench.sample(0, depth_um=20_000_000)[0]
    assert (t.thrust_uN, t.flags, t.s_q4, t.mode) == (-10_000_000, 0x02, 1 << 27, 1)


# ---------------------------------------------------------------- ARM param1 exactly


@pytest.mark.parametrize("bits", [0x00000001, 0x80000001, 0x007FFFFF, 0x3F800001, 0x3F7FFFFF])
def test_arm_param1_next_to_0_or_1_is_denied(bench, bits):
    """param1 must be exactly 1.0 or +-0.0 (MAVLINK.md): the smallest subnormals (+-1.4e-45,
    which round to 0), the largest subnormal, and the floats next to 1.0 are DENIED, and the
    board stays as it was (armed here, so a wrongly read 0 would disarm it)."""
    assert bench.cmd(ARM_DISARM, 1.0)[0].result == ACCEPTED
    p1 = struct.unpack("<f", struct.pack("<I", bits))[0]
    m = bench.cmd(ARM_DISARM, p1)
    assert (m[0].result, text(m)) == (DENIED, ["ARM_DISARM refused: param1 must be 1 or 0"])
    assert m[0].result_param2 == 0          # the controller's refusal status goes there: none
    assert bench.status().mode == 1
    assert bench.cmd(ARM_DISARM, -0.0)[0].result == ACCEPTED and bench.status().mode == 0


# ---------------------------------------------------------------- the peer, while armed


def rx_from(bench, msg, from_peer: bool, mav=None) -> int:
    """1 when the board tells the HAL to make the sender its peer."""
    data = msg.pack(mav or bench.gcs)
    so = bench.so
    so.mav_inproc_rx_from.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint32,
                                      ctypes.c_int]
    return so.mav_inproc_rx_from(bench.p, data, len(data), int(from_peer))


def test_a_second_arm_from_another_sender_while_armed_does_not_take_the_peer(bench):
    """While DISARMED an accepted message from anyone claims the peer; an accepted ARM fixes
    it. A stranger's ARM while ARMED is acknowledged (already armed) but the peer stays, and
    the refusal is counted in rx_peer_refused."""
    d = bench.d
    stranger = d.MAVLink(None, srcSystem=77, srcComponent=190)
    arm = d.MAVLink_command_long_message(1, 1, ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0)
    assert rx_from(bench, d.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), False, stranger) == 1
    assert rx_from(bench, arm, True) == 1                       # the ARM: the peer
    bench.sent()
    assert rx_from(bench, arm, False, stranger) == 0            # armed: the peer is fixed
    acks = [m for m in bench.sent() if m.get_type() == "COMMAND_ACK"]
    assert [(a.result, a.target_system) for a in acks] == [(ACCEPTED, 77)]
    link = {m.get_type(): m for m in bench.cmd(REQUEST_MESSAGE, 54102.0)}["AFSMC_LINK_STATUS"]
    assert link.rx_peer_refused == 1
    assert bench.status().mode == 1


# ---------------------------------------------------------------- unsigned reads from boot


def test_unsigned_reads_under_signing_are_answered_from_boot_100_then_limited(so):
    """With a key, a fresh board (HAL time 0, no housekeeping yet) answers 100 unsigned
    PARAM_REQUEST_READs at once (its bucket starts full: 100 a second) and refuses the 101st,
    counted in rx_rate_limited."""
    b = Bench(so)
    so.mav_inproc_set_key.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint64]
    so.mav_inproc_set_key(b.p, bytes(range(32)), 30_000_000_000_000)
    req = b.d.MAVLink_param_request_read_message(1, 1, b"CTL_GAMMA", -1)
    for i in range(100):
        values = [x.param_id for x in b.send(req) if x.get_type() == "PARAM_VALUE"]
        assert values == ["CTL_GAMMA"], i          # (the first comes with the boot's mode)
    assert b.send(req) == []
    link = {m.get_type(): m for m in b.poll(0)}["AFSMC_LINK_STATUS"]
    assert link.rx_rate_limited == 1


# ---------------------------------------------------------------- the HAL's poll timeout
