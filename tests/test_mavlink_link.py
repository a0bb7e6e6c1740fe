"""The host link's hand-packed hot path (afsmc.transport.mavlink_udp) is byte-for-byte what
pymavlink packs, signed and unsigned, and its checks refuse what they must: a thrust frame
with a bad CRC, a wrong signature, a truncated frame."""

from __future__ import annotations

import pytest

from afsmc.firmware.convert import RawInput
from afsmc.transport import mavlink_dialect as md
from afsmc.transport.base import Sample
from afsmc.transport.mavlink_udp import (BOARD_COMPID, BOARD_SYSID, MavlinkUdpLink, check_frame,
                                         parse_endpoint, parse_key)

KEY = bytes(range(32))


def _pair(key: bytes | None):
    link = MavlinkUdpLink(endpoint="udp:127.0.0.1:1", signing_key=key)
    d = md.load()
    ref = d.MAVLink(None, srcSystem=link.mav.srcSystem, srcComponent=link.mav.srcComponent)
    if key is not None:
        ref.signing.secret_key = key
        ref.signing.sign_outgoing = True
        ref.signing.link_id = link.mav.signing.link_id
        ref.signing.timestamp = link.mav.signing.timestamp
    return link, d, ref


@pytest.mark.parametrize("key", [None, KEY])
def test_hand_packed_state_sample_equals_pymavlinks_frame(key):
    link, d, ref = _pair(key)
    for i, raw in enumerate([RawInput(0, 0, 0, 0, 0), RawInput(1, -2, 3, -4, 5),
                             RawInput(2**31 - 1, -(2**31), 123456, -654321, 7)]):
        s = Sample(seq=(2**32 - 2 + i), time_us=2**40 + i, raw=raw)
        mine = link.encode_sample(s)
        theirs = d.MAVLink_afsmc_state_sample_message(
            s.time_us, s.seq % 2**32, *raw.as_tuple(), BOARD_SYSID, BOARD_COMPID).pack(ref)
        ref.seq = (ref.seq + 1) % 256  # what pymavlink's send() does after pack()
        assert mine == theirs


@pytest.mark.parametrize("key", [None, KEY])
def test_thrust_frames_packed_by_pymavlink_decode_to_the_same_words(key):
    link, d, _ = _pair(key)
    board = d.MAVLink(None, srcSystem=1, srcComponent=1)
    if key is not None:
        board.signing.secret_key = key
        board.signing.sign_outgoing = True
    for seq, thrust, flags in ((0, 0, 8), (7, -1248590, 1), (2**32 - 1, 2**31 - 1, 6)):
        f = d.MAVLink_afsmc_thrust_message(99, seq, thrust, -5, 6, 7, 1, flags, 123).pack(board)
        r = link.decode_thrust(f)
        assert (r.seq, r.thrust_uN, r.s_q4, r.d_hat_uN, r.k_uN, r.step, r.mode) == \
            (seq, thrust, -5, 6, 7, 123, "ARMED")
        assert (r.limited, r.core_sat, r.setpoint_stale, r.forced_zero) == \
            (bool(flags & 1), bool(flags & 2), bool(flags & 4), bool(flags & 8))


def test_thrust_with_a_bad_crc_or_a_wrong_signature_or_truncated_is_refused():
    link, d, _ = _pair(KEY)
    crc = d.MAVLink_afsmc_thrust_message.crc_extra
    board = d.MAVLink(None, srcSystem=1, srcComponent=1)
    board.signing.secret_key = KEY
    board.signing.sign_outgoing = True
    good = d.MAVLink_afsmc_thrust_message(0, 1, 2, 3, 4, 5, 6, 0, 7).pack(board)
    assert check_frame(good, crc, KEY) is not None
    bad = bytearray(good)
    bad[12] ^= 1
    assert check_frame(bytes(bad), crc, KEY) is None
    assert check_frame(good, crc, bytes(32)) is None
    assert check_frame(good[:-5], crc, KEY) is None
    board.signing.secret_key = None
    board.signing.sign_outgoing = False
    unsigned = d.MAVLink_afsmc_thrust_message(0, 1, 2, 3, 4, 5, 6, 0, 7).pack(board)
    assert check_frame(unsigned, crc, None) is not None
    assert check_frame(unsigned, crc, KEY) is None  # a signed link refuses unsigned replies
    assert link.decode_thrust(unsigned) is None


def test_endpoint_and_key_parsing_refuse_bad_input():
    assert parse_endpoint("udp:127.0.0.1:14560") == ("127.0.0.1", 14560)
    assert parse_endpoint("udpout:localhost:5") == ("localhost", 5)
    for bad in ("udp:127.0.0.1", "udp::5", "udp:host:99999", "tcp"):
        with pytest.raises(Exception):
            parse_endpoint(bad)
    assert parse_key("00" * 32) == bytes(32)
    for bad in ("00" * 31, "zz" * 32, ""):
        with pytest.raises(Exception):
            parse_key(bad)
