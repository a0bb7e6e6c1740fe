"""Frames in batches (afsmc.transport.can_batch: sendmmsg/recvmmsg on a raw CAN socket), as
the host's vcan link sends a step's three frames and takes the board's reply: every frame
arrives once, in order, with its ID, flags, length and data, also beyond one batch."""

from __future__ import annotations

import socket
import struct
import time

from afsmc.transport.can_batch import FRAME, FrameBatch


def _sock(channel: str) -> socket.socket:
    s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    s.bind((channel,))
    s.setsockopt(socket.SOL_SOCKET, 35, 1)  # SO_TIMESTAMPNS: the receive time with each frame
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("ll", 0, 200_000))
    return s


def test_twenty_frames_sent_in_batches_of_sixteen_arrive_once_each_in_order(vcan0):
    tx, rx = _sock(vcan0), _sock(vcan0)
    try:
        frames = [(0x100 + i, bytes([i] * (i % 9))) for i in range(20)]
        assert FrameBatch(tx.fileno(), capacity=16).send(frames) == 20
        got = [FRAME.unpack(rx.recv(16)) for _ in range(20)]
        assert [(i, d[:n]) for i, n, d in got] == frames
    finally:
        tx.close()
        rx.close()


def test_a_batch_read_gives_what_is_queued_with_flags_and_receive_times(vcan0):
    tx, rx = _sock(vcan0), _sock(vcan0)
    try:
        before = time.time()
        ext = 0x1ABCDE01 | socket.CAN_EFF_FLAG
        for can_id, data in ((0x7FF, b"\x01\x02"), (ext, bytes(8)), (0x123, b"")):
            tx.send(FRAME.pack(can_id, len(data), data.ljust(8, b"\0")))
        batch = FrameBatch(rx.fileno(), capacity=2)
        first = batch.recv(block=True)
        second = batch.recv(block=True)
        assert [(i, n, d) for i, n, d, _ in first] == [(0x7FF, 2, b"\x01\x02"), (ext, 8, bytes(8))]
        assert [(i, n, d) for i, n, d, _ in second] == [(0x123, 0, b"")]
        assert all(before - 1 < ts < time.time() + 1 for *_, ts in first + second)
        assert batch.recv(block=False) == []   # nothing left
        assert batch.recv(block=True) == []    # nothing comes within SO_RCVTIMEO
    finally:
        tx.close()
        rx.close()
