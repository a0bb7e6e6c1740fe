"""The CAN protocol of the board as SLCAN (Lawicel ASCII) lines on a byte stream (transport
"pil-slcan"): the link to a Cortex-M image's UART that QEMU serves on tcp:127.0.0.1:PORT
(`afsmc pil --link slcan`; the image: firmware/hal/cortexm/pil_can.c + slcan.c). Everything
but the bus is the vcan link's (vcan.VcanLink: the generated DBC, the frames, the parameter
and command exchanges, lockstep, bus.log): only the python-can bus differs, its `slcan`
interface on pyserial's `socket://HOST:PORT`, so the CAN path is testable with no SocketCAN."""

from __future__ import annotations

import argparse
from pathlib import Path

import can

from afsmc.transport.base import LinkError
from afsmc.transport.mavlink_tcp import parse_tcp_endpoint
from afsmc.transport.vcan import VcanLink


class SlcanTcpLink(VcanLink):
    name = "pil-slcan"

    def __init__(self, endpoint: str, log_path: Path | None = None) -> None:
        host, port = parse_tcp_endpoint(endpoint)
        super().__init__(channel=f"socket://{host}:{port}", log_path=log_path)

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        """`afsmc pil` owns the options."""

    @classmethod
    def from_args(cls, args: argparse.Namespace, log_path: Path | None) -> "SlcanTcpLink":
        return cls(args.endpoint, log_path=log_path)

    @classmethod
    def needs_vm(cls, args: argparse.Namespace) -> bool:
        return False

    def firmware_args(self) -> list[str]:
        raise LinkError("the pil-slcan link drives a Cortex-M image under QEMU (afsmc pil)")

    def prepare(self) -> None:
        """No interface to create."""

    def open(self) -> None:
        try:
            self.bus = can.Bus(interface="slcan", channel=self.channel, sleep_after_open=0,
                               timeout=0.001)
        except (OSError, can.CanError, ValueError) as exc:
            raise LinkError(f"cannot open SLCAN on {self.channel}: {exc}") from exc
        self._batch = None  # frames one by one through python-can
        if self.log_path is not None:
            self.logger = can.Logger(str(self.log_path))
