"""The thruster board's Cortex-M images under qemu-system-arm, for processor in the loop
(`afsmc pil`): QEMU runs build/<target>/pil_board.elf with the image's UART on a local TCP
socket that QEMU serves (`-chardev socket,host=127.0.0.1,port=0,server=on,wait=on,
nodelay=on,mux=on` behind `-serial chardev:uart0`: the guest starts only once the host has
connected, so no byte is lost; port 0 lets the kernel choose one, which QEMU prints and this
module reads), `-icount shift=0,align=off` (guest time counts instructions, 1 ns each: the
image's SysTick timings are instruction counts) and semihosting (the image's fault report and
exit status).

Why the mux (`mux=on`, QEMU's chardev multiplexer, with one front end: the UART): the UARTs
modelled here take one byte at a time (the CMSDK UART's can_receive is 1 while its holding
register is empty, 0 while full; the nRF51's FIFO holds 6), so without the mux each received
byte costs a main-loop iteration *and* a vCPU wake-up with the BQL handed back and forth:
~2 context switches per byte on each of QEMU's two threads. The mux keeps reading the socket
into its own 32-byte buffer while the UART is full, and when the guest reads the data
register it hands over the next buffered byte at once, inside that read
(mux_chr_accept_input): the receive interrupt's `while (RXFULL) read` loop drains a burst in
one wake-up. Measured on M4 (paper-known, lockstep): 91 -> 10 context switches per step on
each QEMU thread, ~1000 -> ~500 system calls per step, 2-3x the real-time factor
(firmware/hal/cortexm/README.md). The mux's escape character (Ctrl-A, whose next byte would
be a command: 'x' quits QEMU) is set to 256 with `-echr`: no byte equals it, so every byte
value reaches the UART; a test sends the escape sequences.

QEMU is always stopped the same way (QemuBoard.stop: SIGTERM, which QEMU handles by
shutting down cleanly; SIGKILL only if it has not exited 5 s later); its stdout and stderr
are kept in the out folder (qemu.stdout, qemu.stderr)."""

from __future__ import annotations

import re
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from afsmc import paths
from afsmc.errors import UserError


@dataclass(frozen=True)
class Target:
    name: str
    machine: str      # qemu-system-arm -M
    cpu: str          # what QEMU emulates
    uart: str


TARGETS: dict[str, Target] = {
    "cortex-m4": Target("cortex-m4", "mps2-an386", "Cortex-M4 (FPU off)", "CMSDK APB UART0"),
    "cortex-m3": Target("cortex-m3", "mps2-an385", "Cortex-M3", "CMSDK APB UART0"),
    "cortex-m0plus": Target("cortex-m0plus", "microbit", "Cortex-M0 (ARMv6-M, as M0+)",
                            "nRF51 UART0"),
}

# Exit status of an image that faulted (firmware/hal/cortexm/startup.c: PIL_EXIT_FAULT).
EXIT_FAULT = 3

# The UART's chardev (see the module's docstring): a TCP server socket behind QEMU's mux, the
# mux's escape character out of the byte range.
UART_CHARDEV = ["-chardev", "socket,id=uart0,host=127.0.0.1,port=0,server=on,wait=on,"
                "nodelay=on,mux=on", "-serial", "chardev:uart0", "-echr", "256"]

_PORT_RE = re.compile(r"waiting for connection on: disconnected:tcp:([0-9.]+):(\d+)")


def target(name: str) -> Target:
    if name not in TARGETS:
        raise UserError(f"--target: unknown target {name!r} (known: {', '.join(TARGETS)})")
    return TARGETS[name]


def image_path(t: Target, link: str = "mavlink") -> Path:
    """The PIL image of a target: MAVLink on the UART (pil_board.elf) or the CAN frames as
    SLCAN lines (pil_board_slcan.elf)."""
    name = "pil_board.elf" if link == "mavlink" else "pil_board_slcan.elf"
    return paths.require(f"{t.name}/{name}", "pil")


def qemu_binary() -> str:
    exe = shutil.which("qemu-system-arm")
    if exe is None:
        raise UserError("qemu-system-arm not found: install it (Debian: apt-get install "
                        "qemu-system-arm; scripts/install-system-deps.sh does)")
    return exe


class QemuBoard:
    """One QEMU process running a PIL image; `port` is its UART's TCP port once started."""

    def __init__(self, t: Target, out_dir: Path, icount: bool = True, realtime: bool = False,
                 start_timeout_s: float = 15.0, link: str = "mavlink") -> None:
        self.target = t
        self.elf = image_path(t, link)
        out_dir.mkdir(parents=True, exist_ok=True)
        self.stderr_path = out_dir / "qemu.stderr"
        self.stdout_path = out_dir / "qemu.stdout"
        self.argv = [qemu_binary(), "-M", t.machine, "-nographic", "-monitor", "none",
                     "-semihosting-config", "enable=on,target=native,arg=pil_board"
                     + (",arg=realtime" if realtime else ""),
                     *(["-icount", "shift=0,align=off"] if icount else []),
                     *UART_CHARDEV,
                     "-kernel", str(self.elf)]
        self._err = open(self.stderr_path, "w")
        self._out = open(self.stdout_path, "w")
        self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=self._out,
                                     stderr=self._err)
        self.host, self.port = self._wait_port(start_timeout_s)
        self.exit_status: int | None = None

    def _wait_port(self, timeout_s: float) -> tuple[str, int]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = _PORT_RE.search(self.stderr_path.read_text(errors="replace"))
            if m:
                return m.group(1), int(m.group(2))
            if self.proc.poll() is not None:
                self.stop()
                raise UserError(f"qemu-system-arm exited ({self.proc.returncode}) before "
                                f"serving the UART: {self.stderr_text().strip()[-400:]}")
            time.sleep(0.02)
        self.stop()
        raise UserError(f"qemu-system-arm did not serve the UART within {timeout_s:g} s: "
                        f"{self.stderr_text().strip()[-400:]}")

    @property
    def endpoint(self) -> str:
        return f"tcp:{self.host}:{self.port}"

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stderr_text(self) -> str:
        try:
            if not self._err.closed:
                self._err.flush()
            return self.stderr_path.read_text(errors="replace") + \
                self.stdout_path.read_text(errors="replace")
        except OSError:
            return ""

    def fault_report(self) -> str | None:
        """The image's fault line (startup.c), if it reported one."""
        for line in self.stderr_text().splitlines():
            if line.startswith("pil: fault"):
                return line
        return None

    def stop(self, timeout_s: float = 5.0) -> int:
        """SIGTERM (QEMU shuts down cleanly), wait; SIGKILL if it has not exited. Returns
        QEMU's exit status (the image's own when it exited by semihosting, e.g. 3 = fault)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for f in (self._err, self._out):
            if not f.closed:
                f.close()
        self.exit_status = self.proc.returncode
        return self.proc.returncode

    def __enter__(self) -> "QemuBoard":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
