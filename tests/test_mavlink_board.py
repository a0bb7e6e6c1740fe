"""The board over MAVLink/UDP (build/host/thruster-board --mavlink): heartbeat, status,
the parameter protocol on the board's own table, arm/disarm, the lockstep sample/thrust
exchange, telemetry, and the realtime mode. Each test starts its own board process."""

from __future__ import annotations

import math
import socket
import time
from pathlib import Path

import pytest

from afsmc.firmware.convert import RawInput
from afsmc.transport import mavlink_dialect as md
from afsmc.transport.base import BoardProcess, ParamStatus, Sample, arm
from afsmc.transport.mavlink_udp import MavlinkUdpLink
from afsmc import params

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def board(board_bin, tmp_path):
    link = MavlinkUdpLink(log_path=tmp_path / "link.tlog", board_bin=board_bin)
    proc = BoardProcess(board_bin, [*link.firmware_args(), "--lockstep"],
                        stderr_path=tmp_path / "board.stderr")
    link.open()
    try:
        link.wait_ready(5.0)
        yield link
    finally:
        link.close()
        rc = proc.stop()
        assert rc == 0, proc.stderr_text()


class Client:
    """A second MAVLink peer with its own socket (pymavlink packs and parses)."""

    def __init__(self, port: int, sysid: int = 250, compid: int = 190) -> None:
        self.d = md.load()
        self.mav = self.d.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(("127.0.0.1", port))

    def send(self, msg) -> None:
        self.sock.send(msg.pack(self.mav))

    def send_raw(self, data: bytes) -> None:
        self.sock.send(data)

    def recv_all(self, seconds: float) -> list:
        out = []
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.sock.settimeout(left)
            try:
                data = self.sock.recv(4096)
            except (socket.timeout, ConnectionRefusedError):
                break
            out.extend(m for m in (self.mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA")
        return out

    def wait(self, type_: str, seconds: float = 1.0, match=None):
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.sock.settimeout(left)
            try:
                data = self.sock.recv(4096)
            except (socket.timeout, ConnectionRefusedError):
                return None
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() == type_ and (match is None or match(m)):
                    return m
        return None

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def client(board):
    c = Client(board.port)
    yield c
    c.close()


def test_heartbeat_at_1hz_as_a_submarine_before_any_sample(client):
    d = client.d
    client.send(d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    beats = []
    deadline = time.monotonic() + 3.5
    while time.monotonic() < deadline and len(beats) < 3:
        m = client.wait("HEARTBEAT", 2.0)
        if m is not None:
            beats.append((time.monotonic(), m))
    assert len(beats) >= 3
    for _, hb in beats:
        assert hb.type == d.MAV_TYPE_SUBMARINE
        assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
        assert hb.system_status == d.MAV_STATE_STANDBY and not hb.base_mode & d.MAV_MODE_FLAG_SAFETY_ARMED
    gaps = [b[0] - a[0] for a, b in zip(beats, beats[1:])]
    assert all(0.8 < g < 1.5 for g in gaps), gaps  # 1 s, polled at least every 100 ms


def test_sys_status_and_link_status_are_sent_periodically(client):
    d = client.d
    client.send(d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    got = {m.get_type() for m in client.recv_all(1.3)}
    assert {"HEARTBEAT", "SYS_STATUS", "AFSMC_LINK_STATUS", "AFSMC_BOARD_STATUS"} <= got


def test_param_list_is_the_boards_own_table_with_defaults(board, board_bin, client):
    d = client.d
    table = params.table()
    client.send(d.MAVLink_param_request_list_message(1, 1))
    vals = [m for m in client.recv_all(1.0) if m.get_type() == "PARAM_VALUE"]
    assert len(vals) == len(table)
    for m, info in zip(sorted(vals, key=lambda m: m.param_index), table):
        assert m.param_id == info.name and m.param_count == len(table)
        assert m.param_type == d.MAV_PARAM_TYPE_REAL32
        assert md.f32_bits(m.param_value) == md.fixed_to_f32(info.default, MavlinkUdpLink._scale(info))


def test_param_read_by_name_and_by_index(client):
    d = client.d
    client.send(d.MAVLink_param_request_read_message(1, 1, b"CTL_GAMMA", -1))
    m = client.wait("PARAM_VALUE")
    assert m.param_id == "CTL_GAMMA" and m.param_value == 150.0
    client.send(d.MAVLink_param_request_read_message(1, 1, b"", m.param_index))
    m2 = client.wait("PARAM_VALUE")
    assert m2.param_id == "CTL_GAMMA" and m2.param_index == m.param_index


def test_param_set_in_range_is_applied_and_echoed(board, client):
    d = client.d
    client.send(d.MAVLink_param_set_message(1, 1, b"CTL_LAMBDA", 0.75, d.MAV_PARAM_TYPE_REAL32))
    m = client.wait("PARAM_VALUE", match=lambda m: m.param_id == "CTL_LAMBDA")
    assert m.param_value == 0.75
    assert board.param_read("CTL_LAMBDA").value == round(0.75 * 2**24)


@pytest.mark.parametrize("value", [-1.0, 1e9, math.nan, math.inf, -math.inf])
def test_param_set_out_of_range_or_not_finite_is_refused_and_the_old_value_reported(board, client, value):
    d = client.d
    before = board.param_read("CTL_MASS_HAT").value
    client.send(d.MAVLink_param_set_message(1, 1, b"CTL_MASS_HAT", value, d.MAV_PARAM_TYPE_REAL32))
    msgs = client.recv_all(0.4)
    pv = [m for m in msgs if m.get_type() == "PARAM_VALUE"]
    assert len(pv) == 1 and pv[0].param_value == 50.0
    assert any(m.get_type() == "STATUSTEXT" and "refused" in m.text for m in msgs)
    assert board.param_read("CTL_MASS_HAT").value == before
    assert board.link_status()["rx_bad_value"] >= 1


def test_param_set_while_armed_is_refused(board):
    arm(board)
    ack = board.param_write("CTL_GAMMA", 100 * 65536)
    assert ack.status == "ARMED" and ack.value == 150 * 65536


def test_the_host_tells_a_refusal_by_its_code_not_by_the_text(board):
    # a text nobody matches (another language, a shorter one) changes nothing on the host
    ack = board.param_write("CTL_MU", 0)
    assert ack.status == "OUT_OF_RANGE" and ack.value == 65536
    assert not [m for m in board._inbox if m.get_type() == "AFSMC_PARAM_REFUSED"]


def test_arm_while_armed_answers_already_on_this_link_as_on_can(board):
    assert board.command("ARM").result == "OK"
    again = board.command("ARM")
    assert (again.result, again.mode) == ("ALREADY", "ARMED")


def test_param_set_of_an_unknown_name_changes_nothing(board, client):
    d = client.d
    client.send(d.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, d.MAV_PARAM_TYPE_REAL32))
    msgs = client.recv_all(0.3)
    assert not [m for m in msgs if m.get_type() == "PARAM_VALUE"]
    assert any(m.get_type() == "STATUSTEXT" and "unknown" in m.text for m in msgs)


def test_param_id_of_full_16_characters_without_nul_is_found(board, client):
    d = client.d
    name = next(n for n in board.table() if len(n) <= 16)
    padded = name.encode().ljust(16, b"\0")
    assert len(padded) == 16
    client.send(d.MAVLink_param_request_read_message(1, 1, padded, -1))
    assert client.wait("PARAM_VALUE").param_id == name


def test_arm_and_disarm_by_command_long_are_acknowledged_and_shown_in_heartbeat(client):
    d = client.d
    client.send(d.MAVLink_command_long_message(1, 1, d.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    msgs = client.recv_all(0.4)
    acks = [m for m in msgs if m.get_type() == "COMMAND_ACK"]
    assert acks and acks[0].command == d.MAV_CMD_COMPONENT_ARM_DISARM and acks[0].result == d.MAV_RESULT_ACCEPTED
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert hb and hb[-1].base_mode & d.MAV_MODE_FLAG_SAFETY_ARMED and hb[-1].custom_mode == 1
    assert any(m.get_type() == "STATUSTEXT" and "ARMED" in m.text for m in msgs)
    client.send(d.MAVLink_command_long_message(1, 1, d.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0))
    hb = client.wait("HEARTBEAT", 0.5)
    assert hb is not None and not hb.base_mode & d.MAV_MODE_FLAG_SAFETY_ARMED


def test_unsupported_command_is_answered_unsupported(client):
    d = client.d
    client.send(d.MAVLink_command_long_message(1, 1, d.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0))
    ack = client.wait("COMMAND_ACK")
    assert ack.command == d.MAV_CMD_NAV_TAKEOFF and ack.result == d.MAV_RESULT_UNSUPPORTED


def test_autopilot_version_is_sent_on_request(client):
    d = client.d
    client.send(d.MAVLink_command_long_message(1, 1, d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0, 0, 0, 0, 0))
    av = client.wait("AUTOPILOT_VERSION")
    assert av.capabilities & d.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def _sample(i: int, depth_um: int = 1000) -> Sample:
    return Sample(seq=i, time_us=2000 * i, raw=RawInput(depth_um, 0, 0, 0, 0))


def test_each_lockstep_sample_gets_exactly_one_thrust_echoing_its_seq(board):
    arm(board)
    for i in range(200):
        r = board.exchange(_sample(i), 1.0)
        assert r.seq == i and r.mode == "ARMED" and r.step == i + 1
    assert board.recv_reply(0.2) is None  # no extra thrust message
    assert board.report().counters["steps"] == 200


def test_thrust_is_zero_and_flagged_while_disarmed(board):
    r = board.exchange(_sample(0, 50000), 1.0)
    assert r.thrust_uN == 0 and r.forced_zero and r.mode == "DISARMED"


def test_a_repeated_sample_is_answered_again_without_a_step_and_stale_or_altered_ones_are_dropped(board):
    arm(board)
    first = board.exchange(_sample(10), 1.0)
    board.send_sample(_sample(10))  # repeated: the host lost the answer, the same one again
    again = board.recv_reply(0.5)
    assert again == first and again.step == 1          # the same reply, no second step
    board.send_sample(_sample(10, 999))  # the same seq with other words: not an answer
    board.send_sample(_sample(3))        # stale
    assert board.recv_reply(0.3) is None
    c = board.report().counters
    assert c["drop_repeated_seq"] == 2 and c["drop_stale_seq"] == 1
    nxt = board.exchange(_sample(11), 1.0)
    assert nxt.seq == 11 and nxt.step == 2


def test_out_of_range_sample_is_dropped_and_counted(board):
    arm(board)
    board.send_sample(Sample(seq=0, time_us=0, raw=RawInput(1000, 50_000_000, 0, 0, 0)))  # 50 m/s
    assert board.recv_reply(0.3) is None
    assert board.report().counters["drop_out_of_range"] == 1


def test_an_out_of_range_sensor_sample_is_dropped_and_counted_and_the_adc_maximum_is_not(board):
    """AFSMC_SENSOR_SAMPLE's D1 and D2 are 24-bit ADC words: 2^24 in either is out of range
    and counted as such (no reply); 2^24 - 1 in both is a word the ADC can give."""
    from afsmc.transport.base import SensorWords

    assert board.param_write("BRD_MODE", 1).status == ParamStatus.OK

    def out_of_range() -> int:
        return board.report().counters["drop_out_of_range"]

    before = out_of_range()
    for n, (d1, d2) in enumerate([(1 << 24, 0), (0, 1 << 24)], start=1):
        board.send_sample(Sample(seq=n, time_us=2000 * n, raw=RawInput(0, 0, 0, 0, 0),
                                 sensor=SensorWords(d1=d1, d2=d2, acc_raw=None)))
        assert board.recv_reply(0.3) is None
        assert out_of_range() == before + n
    board.send_sample(Sample(seq=3, time_us=6000, raw=RawInput(0, 0, 0, 0, 0),
                             sensor=SensorWords(d1=(1 << 24) - 1, d2=(1 << 24) - 1, acc_raw=None)))
    board.recv_reply(0.3)
    assert out_of_range() == before + 2


def test_telemetry_named_values_and_actuator_output_while_stepping(board, client):
    d = client.d
    arm(board)
    r = None
    for i in range(20):
        r = board.exchange(_sample(i, 20000), 1.0)
    # telemetry goes to the peer, which is fixed while armed: disarm, make the client the
    # peer, then watch the 10 Hz telemetry of the last step
    board.command("DISARM")
    client.send(d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    msgs = client.recv_all(0.5)
    named = {m.name: m.value for m in msgs if m.get_type() == "NAMED_VALUE_FLOAT"}
    assert {"s", "d_hat", "K", "u"} <= named.keys()
    assert named["u"] == pytest.approx(r.thrust_uN * 1e-6, rel=1e-6)
    assert named["K"] == pytest.approx(r.k_uN * 1e-6, rel=1e-6)
    assert named["s"] == pytest.approx(r.s_q4 / 16e6, rel=1e-6)
    act = [m for m in msgs if m.get_type() == "ACTUATOR_OUTPUT_STATUS"]
    assert act and act[-1].active == 1 and act[-1].actuator[0] == pytest.approx(r.thrust_uN * 1e-6, rel=1e-6)


def test_realtime_mode_steps_at_500hz_by_its_own_books_and_reports_jitter(board_bin, tmp_path):
    """Judged by the board's own books, which no load can bend: between two reports, every
    expiry of its 2 ms timer is either a step or a period it counted as missed, so steps +
    overruns equals the board time elapsed over the period (+-2 at the edges). A board that
    stepped at another rate, skipped steps uncounted, or double-stepped breaks it (to within the
    lag of a report behind the timer, bounded by the board's own worst lateness). What this
    host receives only shows the stream flows: a loaded machine delays this process, not the
    board's loop."""
    link = MavlinkUdpLink(board_bin=board_bin)
    proc = BoardProcess(board_bin, [*link.firmware_args(), "--realtime"], stderr_path=tmp_path / "e")
    link.open()
    try:
        link.wait_ready(5.0)
        # the watchdog at its maximum: a stall of this process is not what this tests
        assert link.param_write("BRD_WDG_US", 1_000_000).status == "OK"
        arm(link)
        link.send_sample(_sample(0))
        assert link.recv_reply(1.0) is not None
        before = link.report()
        t0 = time.monotonic()
        replies = []
        i = 1
        while time.monotonic() - t0 < 0.5:  # a sample every 2 ms, as a sensor would send
            link.send_sample(_sample(i))
            i += 1
            until = t0 + 0.002 * i
            while (left := until - time.monotonic()) > 0:
                r = link.recv_reply(left)
                if r is not None:
                    replies.append(r)
        after = link.report()
    finally:
        link.close()
        assert proc.stop() == 0
    elapsed_s = after.board_time_s - before.board_time_s
    steps = after.counters["steps"] - before.counters["steps"]
    missed = after.timing["overruns"] - before.timing["overruns"]
    print(f"{elapsed_s:.4f} s of board time: {steps} steps + {missed} missed periods; "
          f"{len(replies)} THRUST received here")
    assert after.mode == "ARMED"
    assert elapsed_s >= 0.45
    # a report is answered when the request arrives, before the timer expiries pending in
    # that same wake-up are read: at each end the books may lag the board's clock by the
    # board's worst lateness (jitter_max) in periods
    lag = math.ceil(after.timing["jitter_max_s"] / 0.002)
    assert abs(steps + missed - elapsed_s / 0.002) <= 2 + 2 * lag
    # at normal priority a loaded machine makes it miss some (measured: up to 12 % at load 5)
    assert missed <= steps
    assert 0 < len(replies) <= steps + 1  # one THRUST per step at most
    assert after.timing["jitter_max_s"] > 0


def test_failsafe_is_reported_and_heartbeat_and_parameters_work_in_it(board_bin, tmp_path):
    # realtime: armed and no sample -> the watchdog (BRD_WDG_US, 20 ms) trips
    link = MavlinkUdpLink(board_bin=board_bin)
    proc = BoardProcess(board_bin, [*link.firmware_args(), "--realtime"], stderr_path=tmp_path / "e")
    link.open()
    try:
        link.wait_ready(5.0)
        c = Client(link.port)
        d = c.d
        c.send(d.MAVLink_command_long_message(1, 1, d.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        msgs = c.recv_all(1.5)
        texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
        assert any("FAILSAFE" in t for t in texts), texts
        hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
        assert hb and hb[-1].custom_mode == 2 and hb[-1].system_status == d.MAV_STATE_CRITICAL
        c.send(d.MAVLink_param_request_read_message(1, 1, b"BRD_WDG_US", -1))
        pv = c.wait("PARAM_VALUE", 1.0, match=lambda m: m.param_id == "BRD_WDG_US")
        assert pv is not None and pv.param_value == pytest.approx(0.02)
        rep = link.report()
        assert rep.mode == "FAILSAFE" and rep.faults["watchdog"] and rep.counters["watchdog_trips"] >= 1
        c.close()
    finally:
        link.close()
        assert proc.stop() == 0


def test_clear_counters_command_zeroes_board_and_link_counters(board, client):
    d = client.d
    client.send(d.MAVLink_system_time_message(0, 0))  # counted: not handled
    assert board.link_status()["rx_unknown_id"] == 1
    ack = board.command("CLEAR_COUNTERS")
    assert ack.result == "OK"
    rep = board.report()
    assert rep.counters["drop_unknown_id"] == 0
    assert rep.counters["link_rx_unknown_id"] == 0
