"""The MAVLink adapter and the board layer in process (build/host/libafsmc_mav_inproc.so, no
socket, no clock): signing-clock advance, replay and old timestamps on a new stream, and the
32-bit sequence window's edges, with frames built by pymavlink.

Signing timestamps are in 10 us units; the MAVLink library refuses the first message of a
new stream when its timestamp is more than 60 s (6 000 000 units) older than the link's
clock, and a message of a known stream whose timestamp is not newer than that stream's last
one. The board counts both as rx_replay."""

from __future__ import annotations

import ctypes
import os
import subprocess
from pathlib import Path

import pytest

from afsmc.transport import mavlink_dialect as md
from support import REPO_ROOT

# AFSMC_MAV_INPROC_LIB: another build of it (tests/test_mavlink_asan.py: under ASan and UBSan)
LIB = Path(os.environ.get("AFSMC_MAV_INPROC_LIB")
           or REPO_ROOT / "build" / "host" / "libafsmc_mav_inproc.so")
KEY = bytes(range(32))
T0 = 30_000_000_000_000          # 10 us units: about 9.5 years after 2015
MINUTE = 6_000_000
LINK = ("rx_ok", "rx_bad_crc", "rx_garbage", "rx_unknown_id", "rx_other_target", "rx_unsigned",
        "rx_bad_signature", "rx_replay", "rx_bad_value", "rx_datagrams", "tx_datagrams")
DROPS = ("unknown_id", "bad_length", "out_of_range", "stale_seq", "repeated_seq", "unpaired",
         "rx_overflow")
MAV_CMD_COMPONENT_ARM_DISARM = 400


@pytest.fixture(scope="module")
def so():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), str(LIB.relative_to(REPO_ROOT))],
                   check=True, stdout=subprocess.DEVNULL)
    lib = ctypes.CDLL(str(LIB))
    lib.mav_inproc_sizeof.restype = ctypes.c_uint32
    lib.mav_inproc_init.argtypes = [ctypes.c_void_p, ctypes.c_int]
    lib.mav_inproc_set_key.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint64]
    lib.mav_inproc_update_clock.argtypes = [ctypes.c_void_p, ctypes.c_uint64]
    lib.mav_inproc_rx.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint32]
    lib.mav_inproc_rx.restype = ctypes.c_uint32
    lib.mav_inproc_take.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.mav_inproc_take.restype = ctypes.c_uint32
    return lib


class Board:
    def __init__(self, so, key: bytes | None = None, clock: int = T0) -> None:
        self.so = so
        self.p = ctypes.create_string_buffer(so.mav_inproc_sizeof())
        so.mav_inproc_init(self.p, 1)
        if key is not None:
            so.mav_inproc_set_key(self.p, key, clock)

    def rx(self, data: bytes) -> int:
        return self.so.mav_inproc_rx(self.p, data, len(data))

    def link(self) -> dict[str, int]:
        a = (ctypes.c_uint32 * 11)()
        self.so.mav_inproc_link_counters(self.p, a)
        return dict(zip(LINK, a))

    def board(self) -> dict[str, int]:
        a = (ctypes.c_uint32 * (len(DROPS) + 2))()
        self.so.mav_inproc_board_counters(self.p, a)
        out = dict(zip(DROPS, a))
        out["steps"], out["mode"] = a[len(DROPS)], a[len(DROPS) + 1]
        return out

    def sent(self) -> list[bytes]:
        out = []
        buf = ctypes.create_string_buffer(300)
        while (n := self.so.mav_inproc_take(self.p, buf)) != 0:
            out.append(buf.raw[:n])
        return out


class Peer:
    """A ground station: pymavlink's own framing and signing, its clock set by hand."""

    def __init__(self, sysid: int = 251, key: bytes | None = None, timestamp: int = T0,
                 link_id: int = 3) -> None:
        self.d = md.load()
        self.mav = self.d.MAVLink(None, srcSystem=sysid, srcComponent=190)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = timestamp

    def param_set(self, value: float = 60.0) -> bytes:
        return self.d.MAVLink_param_set_message(1, 1, b"CTL_MASS_HAT", value, 9).pack(self.mav)

    def arm(self) -> bytes:
        return self.d.MAVLink_command_long_message(1, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1,
                                                   0, 0, 0, 0, 0, 0).pack(self.mav)

    def sample(self, seq: int, depth_um: int = 0) -> bytes:
        return self.d.MAVLink_afsmc_state_sample_message(seq * 2000, seq, depth_um, 0, 0, 0, 0,
                                                         1, 1).pack(self.mav)


def signature_timestamp(frame: bytes) -> int:
    """The 48-bit timestamp of a signed MAVLink 2 frame (after the link id byte)."""
    assert frame[0] == 0xFD and frame[2] & 0x01, "not a signed MAVLink 2 frame"
    return int.from_bytes(frame[-12:-6], "little")


def delta(before: dict, after: dict) -> dict:
    """What changed in the receive counters (what the board sent is checked apart)."""
    return {k: after[k] - before[k] for k in after
            if after[k] != before[k] and k != "tx_datagrams"}


# ---------------------------------------------------------------- signing clock and replay


def test_a_new_stream_within_a_minute_of_the_clock_is_accepted(so):
    b = Board(so, KEY, T0)
    before = b.link()
    assert b.rx(Peer(key=KEY, timestamp=T0 - MINUTE).param_set()) == 1
    assert delta(before, b.link()) == {"rx_ok": 1, "rx_datagrams": 1}


def test_a_new_stream_older_than_a_minute_is_a_replay_not_a_bad_signature(so):
    b = Board(so, KEY, T0)
    before = b.link()
    assert b.rx(Peer(key=KEY, timestamp=T0 - MINUTE - 1).param_set()) == 0
    assert delta(before, b.link()) == {"rx_replay": 1, "rx_datagrams": 1}
    assert b.sent() == []


def test_the_signing_clock_moves_forward_with_the_boards_clock(so):
    """After update_clock(T0 + 10 min), a new stream 9 minutes behind it is refused; one
    30 s behind is accepted; the board's own messages carry the advanced clock."""
    b = Board(so, KEY, T0)
    so.mav_inproc_update_clock(b.p, T0 + 10 * MINUTE)
    before = b.link()
    assert b.rx(Peer(sysid=10, key=KEY, timestamp=T0 + MINUTE).param_set()) == 0
    assert delta(before, b.link()) == {"rx_replay": 1, "rx_datagrams": 1}
    assert b.rx(Peer(sysid=11, key=KEY, timestamp=T0 + 10 * MINUTE - MINUTE // 2).param_set()) == 1
    sent = b.sent()
    assert sent and all(signature_timestamp(f) >= T0 + 10 * MINUTE for f in sent)


def test_the_signing_clock_never_moves_back(so):
    b = Board(so, KEY, T0)
    so.mav_inproc_update_clock(b.p, T0 + 10 * MINUTE)
    so.mav_inproc_update_clock(b.p, T0)
    assert b.rx(Peer(sysid=10, key=KEY, timestamp=T0 + MINUTE).param_set()) == 0
    assert b.link()["rx_replay"] == 1


def test_what_the_board_signs_carries_its_clock(so):
    b = Board(so, KEY, T0)
    so.mav_inproc_update_clock(b.p, T0 + 123 * MINUTE)
    assert b.rx(Peer(key=KEY, timestamp=T0 + 123 * MINUTE).param_set()) == 1
    ts = [signature_timestamp(f) for f in b.sent()]
    assert ts and ts[0] >= T0 + 123 * MINUTE and ts == sorted(set(ts))   # strictly increasing


def test_the_newest_timestamp_received_moves_the_clock_for_new_streams(so):
    """A board without a clock of its own (0) takes the newest timestamp it accepts."""
    b = Board(so, KEY, 0)
    assert b.rx(Peer(sysid=20, key=KEY, timestamp=T0 + 60 * MINUTE).param_set()) == 1
    before = b.link()
    assert b.rx(Peer(sysid=21, key=KEY, timestamp=T0 + MINUTE).param_set()) == 0
    assert delta(before, b.link()) == {"rx_replay": 1, "rx_datagrams": 1}


def test_replay_on_a_known_stream_and_the_same_frame_from_a_new_link_id(so):
    b = Board(so, KEY, T0)
    p = Peer(key=KEY, timestamp=T0 + 5)
    frame = p.param_set()
    assert b.rx(frame) == 1
    before = b.link()
    assert b.rx(frame) == 0                                   # the same bytes again
    assert delta(before, b.link()) == {"rx_replay": 1, "rx_datagrams": 1}
    # the captured frame with its link id changed: the signature no longer matches
    forged = bytearray(frame)
    forged[-13] ^= 0x01
    before = b.link()
    assert b.rx(bytes(forged)) == 0
    assert delta(before, b.link()) == {"rx_bad_signature": 1, "rx_datagrams": 1}
    # the same stream with a newer timestamp: accepted
    assert b.rx(p.param_set()) == 1


def test_wrong_key_is_a_bad_signature_not_a_replay(so):
    b = Board(so, KEY, T0)
    before = b.link()
    assert b.rx(Peer(key=bytes(range(1, 33)), timestamp=T0 - 10 * MINUTE).param_set()) == 0
    assert delta(before, b.link()) == {"rx_bad_signature": 1, "rx_datagrams": 1}


# ---------------------------------------------------------------- sequence window (32 bits)


@pytest.mark.parametrize("first", [0, 7, (1 << 32) - 3])
def test_sample_sequence_window_ahead_by_2_31_minus_1_accepted_by_2_31_stale(so, first):
    b = Board(so)
    p = Peer()
    assert b.rx(p.arm()) == 1 and b.board()["mode"] == 1
    m = (1 << 32) - 1
    assert b.rx(p.sample(first)) == 1
    assert b.rx(p.sample((first + (1 << 31)) & m)) == 0           # half the range: stale
    c = b.board()
    assert (c["stale_seq"], c["repeated_seq"], c["steps"]) == (1, 0, 1)
    last = (first + (1 << 31) - 1) & m
    assert b.rx(p.sample(last)) == 1                              # the farthest ahead
    # repeated: not stepped again (counted as repeated) but answered again from the last reply,
    # the lockstep resend of issue 9
    assert b.rx(p.sample(last)) == 1
    assert b.rx(p.sample((last + (1 << 31)) & m)) == 0            # stale from the new last
    assert b.rx(p.sample((last - 1) & m)) == 0                    # one behind: stale
    assert b.rx(p.sample((last + 1) & m)) == 1
    c = b.board()
    assert (c["stale_seq"], c["repeated_seq"], c["steps"]) == (3, 1, 3)


# ---------------------------------------------------------------- the key and the link's init


def test_every_byte_of_the_key_counts_the_first_included(so):
    """A key whose first byte is not 0: the peer holding it is accepted; one whose key
    differs in that first byte alone is a bad signature."""
    key = bytes([0x5A]) + KEY[1:]
    b = Board(so, key, T0)
    assert b.rx(Peer(sysid=30, key=key, timestamp=T0 + 1).param_set()) == 1
    before = b.link()
    assert b.rx(Peer(sysid=31, key=KEY, timestamp=T0 + 2).param_set()) == 0
    assert delta(before, b.link()) == {"rx_bad_signature": 1, "rx_datagrams": 1}


class _Link(ctypes.Structure):
    """mav_link_t (firmware/mavlink/mav_link.h): 96 words of opaque storage, 13 counters,
    sysid, compid, tx_seq, signing."""
    _fields_ = [("impl", ctypes.c_uint64 * 96), ("counters", ctypes.c_uint32 * 13),
                ("sysid", ctypes.c_uint8), ("compid", ctypes.c_uint8), ("tx_seq", ctypes.c_uint8),
                ("signing", ctypes.c_bool)]


def test_link_init_gives_the_same_unsigned_link_whatever_the_memory_held(so):
    """mav_link_init on memory full of 0xA5 and on zeroed memory: the same bytes, every
    counter 0, tx_seq 0 and signing off, and not one byte written beyond the struct."""
    so.mav_link_init.argtypes = [ctypes.c_void_p, ctypes.c_uint8, ctypes.c_uint8]
    n = ctypes.sizeof(_Link)
    images = []
    for fill in (0x00, 0xA5):
        buf = ctypes.create_string_buffer(bytes([fill]) * (n + 64), n + 64)
        so.mav_link_init(buf, 1, 1)
        assert buf.raw[n:] == bytes([fill]) * 64
        link = _Link.from_buffer_copy(buf.raw[:n])
        assert (list(link.counters), link.sysid, link.compid, link.tx_seq, link.signing) == (
            [0] * 13, 1, 1, 0, False), hex(fill)
        images.append(buf.raw[:n])
    assert images[0] == images[1]


# ---------------------------------------------------------------- faults (issue 12)


def _thrusts(d, frames: list[bytes]) -> list:
    mav = d.MAVLink(None)
    out = []
    for f in frames:
        for m in mav.parse_buffer(f) or []:
            if m.get_type() == "AFSMC_THRUST":
                out.append(m)
    return out


def _sim_time(peer: Peer, t_us: int) -> bytes:
    return peer.d.MAVLink_afsmc_sim_time_message(t_us, 1, 1).pack(peer.mav)


def test_sim_time_trips_the_watchdog_and_a_repeated_sample_then_gets_zero_thrust(so):
    """AFSMC_SIM_TIME runs the lockstep watchdog with no sample; the resend of the last
    sample after FAILSAFE is answered with thrust zero (fuzzing finding, as on CAN)."""
    b, p = Board(so), Peer()
    d = p.d
    assert b.rx(p.arm()) == 1
    step1 = p.sample(1, 200_000)
    b.rx(step1)
    first = _thrusts(d, b.sent())[0]
    assert first.thrust_uN != 0 and first.mode == 1
    assert b.rx(_sim_time(p, 2000 + 20000)) == 1 and b.board()["mode"] == 1
    b.rx(_sim_time(p, 2000 + 20001))
    assert b.board()["mode"] == 2
    b.sent()
    b.rx(step1)                                   # the same sample again (the host resends)
    again = _thrusts(d, b.sent())
    assert [(t.seq, t.thrust_uN, t.mode, bool(t.flags & d.AFSMC_THRUST_FLAG_FORCED_ZERO))
            for t in again] == [(1, 0, 2, True)]


def test_with_signing_an_unsigned_sim_time_is_refused(so):
    b = Board(so, KEY, T0)
    signed, plain = Peer(key=KEY, timestamp=T0), Peer()
    assert b.rx(signed.arm()) == 1
    b.rx(signed.sample(1))
    before = b.link()
    assert b.rx(_sim_time(plain, 10_000_000)) == 0
    assert delta(before, b.link()) == {"rx_unsigned": 1, "rx_datagrams": 1}
    assert b.board()["mode"] == 1
    assert b.rx(_sim_time(signed, 10_000_000)) == 1 and b.board()["mode"] == 2
