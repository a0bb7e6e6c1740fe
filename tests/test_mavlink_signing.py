"""MAVLink 2 signing: with a 32-byte key on both sides the board accepts PARAM_SET,
COMMAND_LONG and state samples only when signed with that key; unsigned and wrongly signed
ones are dropped and counted; a replayed signed message is refused; read-only requests
still work unsigned; the board signs what it sends."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from afsmc.firmware.convert import RawInput
from afsmc.transport import mavlink_dialect as md
from afsmc.transport.base import BoardProcess, Sample, arm
from afsmc.transport.mavlink_udp import MavlinkUdpLink, check_frame, signing_now_10us

ROOT = Path(__file__).resolve().parents[1]
KEY = bytes(range(32))
WRONG = bytes(range(1, 33))


@pytest.fixture
def board(board_bin, tmp_path):
    link = MavlinkUdpLink(signing_key=KEY, board_bin=board_bin)
    proc = BoardProcess(board_bin, [*link.firmware_args(), "--lockstep"],
                        stderr_path=tmp_path / "board.stderr")
    link.open()
    link.wait_ready(5.0)
    yield link
    link.close()
    assert proc.stop() == 0, proc.stderr_text()
    assert "signing required" in proc.stderr_text()


class Peer:
    def __init__(self, port: int, key: bytes | None, sysid: int = 251) -> None:
        self.d = md.load()
        self.mav = self.d.MAVLink(None, srcSystem=sysid, srcComponent=190)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 3
            self.mav.signing.timestamp = signing_now_10us()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(("127.0.0.1", port))

    def send(self, msg) -> bytes:
        data = msg.pack(self.mav)
        self.sock.send(data)
        return data

    def param_set(self, value: float) -> bytes:
        return self.send(self.d.MAVLink_param_set_message(1, 1, b"CTL_MASS_HAT", value, 9))

    def recv(self, timeout: float = 0.5) -> bytes | None:
        self.sock.settimeout(timeout)
        try:
            return self.sock.recv(4096)
        except (socket.timeout, ConnectionRefusedError):
            return None


def _mass(board) -> int:
    return board.param_read("CTL_MASS_HAT").value


def test_signed_param_set_with_the_key_is_accepted(board):
    p = Peer(board.port, KEY)
    p.param_set(60.0)
    assert p.recv() is not None
    assert _mass(board) == 60 * 65536


def test_unsigned_param_set_is_dropped_and_counted(board):
    before = board.link_status()["rx_unsigned"]
    Peer(board.port, None).param_set(60.0)
    assert _mass(board) == 50 * 65536
    assert board.link_status()["rx_unsigned"] == before + 1


def test_wrongly_signed_param_set_and_command_are_dropped_and_counted(board):
    p = Peer(board.port, WRONG)
    before = board.link_status()["rx_bad_signature"]
    p.param_set(60.0)
    p.send(p.d.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert _mass(board) == 50 * 65536
    assert board.report().mode == "DISARMED"
    assert board.link_status()["rx_bad_signature"] == before + 2


def test_unsigned_arm_command_and_unsigned_samples_are_refused(board):
    p = Peer(board.port, None)
    p.send(p.d.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert board.report().mode == "DISARMED"
    arm(board)  # signed, by the link
    p.send(p.d.MAVLink_afsmc_state_sample_message(0, 0, 1000, 0, 0, 0, 0, 1, 1))
    assert board.report().counters["steps"] == 0
    assert board.link_status()["rx_unsigned"] == 2


def test_replayed_signed_message_is_refused(board):
    p = Peer(board.port, KEY)
    frame = p.param_set(60.0)
    assert p.recv() is not None
    board.param_write("CTL_MASS_HAT", 50 * 65536)
    before = board.link_status()["rx_replay"]
    p.sock.send(frame)  # the same signed bytes again
    assert _mass(board) == 50 * 65536
    assert board.link_status()["rx_replay"] == before + 1


def test_read_only_requests_work_unsigned(board):
    p = Peer(board.port, None)
    p.send(p.d.MAVLink_param_request_read_message(1, 1, b"CTL_GAMMA", -1))
    data = p.recv()
    assert data is not None
    msgs = p.mav.parse_buffer(data)
    assert msgs and msgs[0].get_type() == "PARAM_VALUE" and msgs[0].param_value == 150.0


def test_the_board_signs_what_it_sends(board):
    arm(board)
    board.send_sample(Sample(seq=0, time_us=0, raw=RawInput(1000, 0, 0, 0, 0)))
    r = board.recv_reply(1.0)  # decode_thrust checks the signature with the key
    assert r is not None and r.seq == 0
    p = Peer(board.port, KEY)
    p.send(p.d.MAVLink_param_request_read_message(1, 1, b"CTL_GAMMA", -1))
    data = p.recv()
    crc = md.load().MAVLink_param_value_message.crc_extra
    assert check_frame(data, crc, KEY) is not None
    assert check_frame(data, crc, WRONG) is None


def test_signed_frame_with_a_bad_crc_is_counted_once_as_bad_crc(board):
    p = Peer(board.port, KEY)
    frame = bytearray(p.d.MAVLink_param_set_message(1, 1, b"CTL_MASS_HAT", 60.0, 9).pack(p.mav))
    frame[-14] ^= 0x5A  # the CRC's high byte; the 13 signature bytes follow it
    before = board.link_status()
    p.sock.send(bytes(frame))
    after = board.link_status()
    assert after["rx_bad_crc"] - before["rx_bad_crc"] == 1
    assert after["rx_bad_signature"] == before["rx_bad_signature"]
    assert _mass(board) == 50 * 65536
