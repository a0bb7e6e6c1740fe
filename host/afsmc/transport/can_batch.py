"""Several CAN frames in one system call on a SocketCAN raw socket: sendmmsg(2) and
recvmmsg(2), through ctypes (Python's socket module has neither).

Why: where the kernel has no SocketCAN the link runs in User-mode Linux (afsmc.uml), where a
system call costs about 50 us. A lockstep step sends three frames and receives three: one
call each way instead of python-can's six sends, three selects, three ioctls and a dozen
clock reads halves the step there. Natively it saves little and costs nothing.

The frames are the kernel's `struct can_frame` (16 bytes: id, dlc, pad, 8 data bytes), the
same bytes python-can writes on the same socket."""

from __future__ import annotations

import ctypes
import errno
import os
import struct

FRAME = struct.Struct("=IB3x8s")  # struct can_frame
FRAME_SIZE = FRAME.size
MSG_DONTWAIT = 0x40
MSG_WAITFORONE = 0x10000
SOL_SOCKET = 1
SO_TIMESTAMPNS = 35
# one control message per frame: the receive time (SO_TIMESTAMPNS, which python-can enables on
# its socket), a cmsghdr (len, level, type) then a struct timespec
_CMSG_TS = struct.Struct("=Qiiqq")
CONTROL_SIZE = _CMSG_TS.size  # CMSG_SPACE(sizeof(struct timespec)) on 64-bit Linux: 32


class _Iovec(ctypes.Structure):
    _fields_ = [("iov_base", ctypes.c_void_p), ("iov_len", ctypes.c_size_t)]


class _Msghdr(ctypes.Structure):
    _fields_ = [("msg_name", ctypes.c_void_p), ("msg_namelen", ctypes.c_uint32),
                ("msg_iov", ctypes.POINTER(_Iovec)), ("msg_iovlen", ctypes.c_size_t),
                ("msg_control", ctypes.c_void_p), ("msg_controllen", ctypes.c_size_t),
                ("msg_flags", ctypes.c_int)]


class _Mmsghdr(ctypes.Structure):
    _fields_ = [("msg_hdr", _Msghdr), ("msg_len", ctypes.c_uint)]


def _libc():
    try:
        # the interpreter is linked with libc: no find_library (it runs ldconfig or gcc)
        lib = ctypes.CDLL(None, use_errno=True)
        lib.sendmmsg.argtypes = [ctypes.c_int, ctypes.POINTER(_Mmsghdr), ctypes.c_uint, ctypes.c_int]
        lib.recvmmsg.argtypes = [ctypes.c_int, ctypes.POINTER(_Mmsghdr), ctypes.c_uint,
                                 ctypes.c_int, ctypes.c_void_p]
        return lib
    except (OSError, AttributeError):
        return None


_LIBC = _libc()


def available() -> bool:
    return _LIBC is not None


class FrameBatch:
    """A fixed set of `capacity` frame buffers, for one socket, reused call after call."""

    def __init__(self, fd: int, capacity: int = 16) -> None:
        if _LIBC is None:
            raise OSError("sendmmsg/recvmmsg not available from libc")
        self.fd = fd
        self.capacity = capacity
        self._buf = ctypes.create_string_buffer(FRAME_SIZE * capacity)
        self._iov = (_Iovec * capacity)()
        self._msgs = (_Mmsghdr * capacity)()
        self._ctl = ctypes.create_string_buffer(CONTROL_SIZE * capacity)
        self.odd = 0
        base = ctypes.addressof(self._buf)
        ctl = ctypes.addressof(self._ctl)
        for i in range(capacity):
            self._iov[i].iov_base = base + i * FRAME_SIZE
            self._iov[i].iov_len = FRAME_SIZE
            h = self._msgs[i].msg_hdr
            h.msg_iov = ctypes.pointer(self._iov[i])
            h.msg_iovlen = 1
            h.msg_control = ctl + i * CONTROL_SIZE

    def send(self, frames: list[tuple[int, bytes]]) -> int:
        """Sends the frames (id, data) in order, in as few calls as the kernel allows;
        returns how many were sent before an error (raised as OSError, errno set, e.g.
        ENOBUFS when the interface's queue is full)."""
        sent = 0
        while sent < len(frames):
            chunk = frames[sent:sent + self.capacity]
            for i, (can_id, data) in enumerate(chunk):
                FRAME.pack_into(self._buf, i * FRAME_SIZE, can_id, len(data), bytes(data))
                self._msgs[i].msg_hdr.msg_controllen = 0  # no ancillary data out
            n = _LIBC.sendmmsg(self.fd, self._msgs, len(chunk), 0)
            if n < 0:
                e = ctypes.get_errno()
                err = OSError(e, os.strerror(e))
                err.frames_sent = sent  # type: ignore[attr-defined]
                raise err
            sent += n
        return sent

    def recv(self, block: bool) -> list[tuple[int, int, bytes, float | None]]:
        """The frames waiting on the socket, at most `capacity`, as (can_id with its flag bits,
        dlc, data, kernel receive time or None); block: wait for the first (up to the socket's
        SO_RCVTIMEO), then take what else is queued. [] when nothing came in that time. A
        message of another size than a classic frame (CAN FD is not enabled on this socket,
        so none should come) is skipped and counted in `odd`."""
        flags = MSG_WAITFORONE if block else MSG_DONTWAIT
        for i in range(self.capacity):
            self._msgs[i].msg_hdr.msg_controllen = CONTROL_SIZE
        n = _LIBC.recvmmsg(self.fd, self._msgs, self.capacity, flags, None)
        if n < 0:
            e = ctypes.get_errno()
            if e in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EINTR):
                return []
            raise OSError(e, os.strerror(e))
        out = []
        raw = self._buf.raw
        ctl = self._ctl.raw
        for i in range(n):
            if self._msgs[i].msg_len != FRAME_SIZE:
                self.odd += 1
                continue
            can_id, dlc, data = FRAME.unpack_from(raw, i * FRAME_SIZE)
            stamp = None
            if self._msgs[i].msg_hdr.msg_controllen >= CONTROL_SIZE:
                _len, level, kind, sec, nsec = _CMSG_TS.unpack_from(ctl, i * CONTROL_SIZE)
                if level == SOL_SOCKET and kind == SO_TIMESTAMPNS:
                    stamp = sec + nsec * 1e-9
            out.append((can_id, dlc, data[:min(dlc, 8)], stamp))
        return out
