"""MAVLink 2 over a byte stream on TCP (transport "pil-uart"): the link to a Cortex-M image's
UART, which QEMU serves on tcp:127.0.0.1:PORT (afsmc.qemu, `afsmc pil`).

Everything but the byte transport is the MAVLink/UDP link's (mavlink_udp.MavlinkUdpLink:
the dialect, packing, parameter protocol, commands, status, the thrust decoder, link.tlog):
this class connects with pymavlink (`mavutil.mavlink_connection("tcp:HOST:PORT")`), sends
each message as bytes on the stream and cuts the received stream back into frames by their
MAVLink headers, one frame where the UDP link has one datagram. Lockstep uses the links'
generic exchange (BoardLink.exchange: send the sample, wait for the reply echoing its seq,
send it again after a silence). The PIL images do not sign (no key store on the target)."""

from __future__ import annotations

import argparse
import select
import socket
import time
from pathlib import Path

from afsmc.transport.base import BoardLink, LinkError, Sample, StepReply
from afsmc.transport.mavlink_udp import IFLAG_SIGNED, STX, MavlinkUdpLink

STX_V1 = 0xFE
_HDR_V2, _HDR_V1, _CRC, _SIG = 10, 6, 2, 13


def frame_length(buf: bytes | bytearray) -> int | None:
    """Total length of the MAVLink frame that starts buf (at its STX), None while its header
    is incomplete."""
    if buf[0] == STX:
        if len(buf) < _HDR_V2:
            return None
        return _HDR_V2 + buf[1] + _CRC + (_SIG if buf[2] & IFLAG_SIGNED else 0)
    if len(buf) < _HDR_V1:
        return None
    return _HDR_V1 + buf[1] + _CRC


def parse_tcp_endpoint(ep: str) -> tuple[str, int]:
    rest = ep[len("tcp:"):] if ep.startswith("tcp:") else ep
    host, _, port = rest.rpartition(":")
    try:
        p = int(port)
    except ValueError:
        raise LinkError(f"bad endpoint {ep!r}: want tcp:HOST:PORT") from None
    if not host or not 0 < p <= 65535:
        raise LinkError(f"bad endpoint {ep!r}: want tcp:HOST:PORT with a port 1..65535")
    return host, p


class MavlinkTcpLink(MavlinkUdpLink):
    name = "pil-uart"
    seq_modulus = 1 << 32
    log_name = "link.tlog"
    connect_timeout_s = 10.0

    def __init__(self, endpoint: str, log_path: Path | None = None) -> None:
        host, port = parse_tcp_endpoint(endpoint)
        super().__init__(f"udp:{host}:{port}", signing_key=None, log_path=log_path)
        self._conn = None
        self._rx = bytearray()
        self.stream_garbage_bytes = 0   # bytes the host skipped outside frames
        self.samples_sent = 0           # AFSMC_STATE_SAMPLE frames written, resends included

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        """`afsmc pil` owns the options (the endpoint is QEMU's, found at run time)."""

    @classmethod
    def from_args(cls, args: argparse.Namespace, log_path: Path | None) -> "MavlinkTcpLink":
        return cls(args.endpoint, log_path=log_path)

    def firmware_args(self) -> list[str]:
        raise LinkError("the pil-uart link drives a Cortex-M image under QEMU (afsmc pil), "
                        "not the Linux board process")

    @property
    def endpoint(self) -> str:
        return f"tcp:{self.host}:{self.port}"

    # ---- the stream ----
    def open(self) -> None:
        from pymavlink import mavutil

        try:
            self._conn = mavutil.mavlink_connection(self.endpoint, source_system=255,
                                                    source_component=190, retries=3)
        except OSError as exc:
            raise LinkError(f"{self.endpoint}: cannot connect: {exc}") from None
        self.sock = self._conn.port
        self.sock.setblocking(True)
        if self.log_path is not None:
            self._log = open(self.log_path, "wb", buffering=1 << 16)

    def close(self) -> None:
        if self.sock is not None:
            try:  # what is already on the stream still goes into the log
                while select.select([self.sock], [], [], 0)[0]:
                    data = self.sock.recv(65536)
                    if not data:
                        break
                    self._rx += data
                while (frame := self._cut_frame()) is not None:
                    self._log_frame(frame)
            except OSError:
                pass
        if self._conn is not None:
            try:
                self._conn.close()
            except OSError:
                pass
            self._conn = None
        self.sock = None
        if self._log is not None:
            self._log.close()
            self._log = None

    def send_bytes(self, data: bytes) -> None:
        """Any bytes, valid or not (the bad-input tests use this); a message is one write."""
        assert self.sock is not None
        try:
            self.sock.sendall(data)
        except OSError as exc:
            raise LinkError(f"{self.endpoint}: the board's UART is gone ({exc})") from None
        self.datagrams_tx += 1
        self._log_frame(data)

    def _cut_frame(self) -> bytes | None:
        rx = self._rx
        while rx:
            if rx[0] != STX and rx[0] != STX_V1:
                k = next((i for i, c in enumerate(rx) if c in (STX, STX_V1)), len(rx))
                self.stream_garbage_bytes += k
                del rx[:k]
                continue
            n = frame_length(rx)
            if n is None or len(rx) < n:
                return None
            frame = bytes(rx[:n])
            del rx[:n]
            return frame
        return None

    def _recv_datagram(self, timeout_s: float) -> bytes | None:
        """The next whole frame within timeout_s (it goes into link.tlog), else None."""
        assert self.sock is not None
        deadline = time.monotonic() + max(timeout_s, 0.0)
        while True:
            frame = self._cut_frame()
            if frame is not None:
                self.datagrams_rx += 1
                self._log_frame(frame)
                return frame
            left = deadline - time.monotonic()
            if not select.select([self.sock], [], [], max(left, 0.0))[0]:
                return None
            try:
                data = self.sock.recv(65536)
            except OSError as exc:
                raise LinkError(f"{self.endpoint}: the board's UART is gone ({exc})") from None
            if not data:
                raise LinkError(f"{self.endpoint}: the board closed its UART (QEMU exited)")
            self._rx += data

    def send_sample(self, sample: Sample) -> None:
        self.samples_sent += 1
        self.send_bytes(self.encode_sample(sample))

    _send_sample_frame = send_sample

    def exchange(self, sample: Sample, timeout_s: float) -> StepReply:
        return BoardLink.exchange(self, sample, timeout_s)

    # ---- what the target measures on itself ----
    def target_status(self, timeout_s: float = 3.0):
        """The newest AFSMC_TARGET_STATUS already received (kept while waiting for other
        answers), else the next one within timeout_s (the board sends one at every mode
        change and at 1 Hz); LinkError if none comes."""
        kept = [m for m in self._inbox if m.get_type() == "AFSMC_TARGET_STATUS"]
        if kept:
            self._inbox = [m for m in self._inbox if m.get_type() != "AFSMC_TARGET_STATUS"]
            return kept[-1]
        m = self.wait_for({"AFSMC_TARGET_STATUS"}, timeout_s, keep_others=True)
        if m is None:
            raise LinkError(f"no AFSMC_TARGET_STATUS within {timeout_s:g} s")
        return m
