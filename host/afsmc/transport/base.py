"""The ONE interface between the SIL runner and a link to the board.

A link (vcan.py, mavlink_udp.py) subclasses BoardLink and implements its abstract methods in
the link's own messages; everything above it (configuration, arming, the closed loop, the
reports, `afsmc sil`) is shared:

    BoardProcess   starts build/host/thruster-board with the link's arguments, stops it with
                   SIGTERM (clean shutdown), keeps its stderr.
    LinkController the Controller (afsmc.controller) whose step() goes over the link: lockstep
                   (one sample -> one thrust reply with the same seq) or realtime (paced to
                   the wall clock, the board's 500 Hz timer steps the latest sample).
    configure_board(link, raw_params) writes every parameter, reads it back, arms.

The raw words on every link are those of afsmc.firmware.convert (quantise_input, RawParams),
so a lockstep run over any link gives the same thrust words as the in-process FixedController.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import time
from abc import ABC, abstractmethod
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

from afsmc import params, paths
from afsmc.controller import ControlInput, ControlOutput
from afsmc.errors import UserError
from afsmc.firmware import convert
from afsmc.firmware.convert import RawInput

class BoardMode(StrEnum):
    """The board's modes (board.h board_mode_t; the DBC's and the dialect's value tables)."""
    DISARMED = "DISARMED"
    ARMED = "ARMED"
    FAILSAFE = "FAILSAFE"


class ParamStatus(StrEnum):
    """The answer to a parameter request (CAN PARAM_ACK.status; MAVLink AFSMC_PARAM_REFUSED)."""
    OK = "OK"
    UNKNOWN_INDEX = "UNKNOWN_INDEX"
    UNKNOWN = "UNKNOWN"                # MAVLink: no parameter of that name
    OUT_OF_RANGE = "OUT_OF_RANGE"
    ARMED = "ARMED"
    NOT_FINITE = "NOT_FINITE"          # MAVLink: a NaN or infinite float32


class CommandResult(StrEnum):
    """The answer to a command (CAN CMD_ACK.result; MAVLink COMMAND_ACK and its detail)."""
    OK = "OK"
    REFUSED_CONFIG = "REFUSED_CONFIG"
    UNKNOWN_CMD = "UNKNOWN_CMD"
    ALREADY = "ALREADY"


def as_enum(cls, name: str):
    """The member of a StrEnum of that name, else the name itself (a code the host does not
    know, e.g. '?7', is shown as it came)."""
    return cls(name) if name in cls._value2member_map_ else name


def telemetry_divider() -> str:
    """The name of the board parameter that sets how often telemetry follows a thrust reply:
    a link tracks it, a realtime run lowers the telemetry rate with it. The table marks it
    (host_role = "telemetry_divider"), so its name is written only there."""
    return params.by_host_role("telemetry_divider").name


REALTIME_TELEMETRY_EVERY = 5


class LinkError(UserError):
    """The board did not answer as the protocol says (timeout, refusal, wrong reply)."""


@dataclass(frozen=True, slots=True)
class Sample:
    """One control sample as the board receives it: raw boundary words, seq, time."""

    seq: int            # full counter; a link sends it modulo its width
    time_us: int        # sample time (simulation time in lockstep), a link sends it mod 2^32
    raw: RawInput       # in sensor mode only its setpoint words are sent
    sensor: "SensorWords | None" = None   # sensor mode: the raw sensor words instead of the state


@dataclass(frozen=True, slots=True)
class SensorWords:
    """The sensor mode's words of one period: d1 = d2 = 0 when no conversion ended in it."""

    d1: int
    d2: int
    acc_raw: int | None


@dataclass(frozen=True, slots=True)
class StepReply:
    seq: int            # echoed seq (modulo the link's width)
    thrust_uN: int
    mode: BoardMode | str
    limited: bool = False
    core_sat: bool = False
    setpoint_stale: bool = False
    forced_zero: bool = False
    step: int = 0
    s_q4: int | None = None       # telemetry (None when the board did not send it this step)
    d_hat_uN: int | None = None
    k_uN: int | None = None
    esc_us: int | None = None     # sensor mode: the ESC command sent with the thrust word


@dataclass(frozen=True, slots=True)
class ParamAck:
    name: str
    index: int
    op: str             # "READ" | "WRITE"
    status: ParamStatus | str
    value: int          # the value the board holds after the request


@dataclass(frozen=True, slots=True)
class CommandAck:
    command: str        # "ARM" | "DISARM" | "STATUS_REQUEST" | "CLEAR_COUNTERS" | other
    result: CommandResult | str
    mode: BoardMode | str
    detail: int = 0


@dataclass
class BoardReport:
    """Status and counters as the board reported them."""

    mode: BoardMode | str
    faults: dict[str, bool] = field(default_factory=dict)
    counters: dict[str, int] = field(default_factory=dict)
    timing: dict[str, float] = field(default_factory=dict)   # seconds / counts
    board_time_s: float = 0.0


# Lockstep recovery: a sample (or its answer) lost on the way is sent again, the same seq and
# the same words, every RESEND_INTERVAL_S of silence until the reply timeout; the board
# answers a repeated sample from its last reply without stepping again (PROTOCOL.md and
# MAVLINK.md, "lockstep"), so a resend is harmless even when only the answer was slow. Far
# above a round trip (~0.02-0.5 ms native, a few ms in the emulated VM), so that a healthy
# run never resends.
RESEND_INTERVAL_S = 0.25
REPLY_TIME_SAMPLING = 16  # exchanges per sampled reply time (see BoardLink.exchange)


def resend_tries(timeout_s: float) -> int:
    """How many times a lockstep sample is sent within timeout_s: bounded, at least 2."""
    return max(2, int(timeout_s / RESEND_INTERVAL_S))


class BoardLink(ABC):
    """A link to one board. Subclasses set `name` (the metrics' transport) and `seq_modulus`."""

    name: str = "?"
    seq_modulus: int = 256
    log_name: str = "bus.log"     # the link's log of every frame / message, in the out folder
    # microseconds the host's lockstep reply wait polls before it blocks (start_board sets it
    # with the board's --spin-us; firmware/hal/linux/lockstep_spin.h). 0: block at once. Only
    # the MAVLink link's C exchange spins; every other wait blocks.
    lockstep_spin_us: int = 0
    # the host side's own count of those polls after a run, {"caught": n, "ran_out": m}, where
    # its exchange spun (the MAVLink C exchange); None elsewhere
    lockstep_spin_counts: dict[str, int] | None = None

    # ---- command line and process ----
    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        """Add this link's options to `afsmc sil` (names must not clash with other links)."""

    @classmethod
    @abstractmethod
    def from_args(cls, args: argparse.Namespace, log_path: Path | None) -> "BoardLink":
        ...

    @abstractmethod
    def firmware_args(self) -> list[str]:
        """Arguments that make build/host/thruster-board speak this link (e.g. --can vcan0)."""

    @classmethod
    def needs_vm(cls, args: argparse.Namespace) -> bool:
        """True if this link cannot run on this kernel and `afsmc sil` must go into the VM."""
        return False

    def prepare(self) -> None:
        """Before the board process starts (e.g. create the interface). Default: nothing."""

    # ---- the link ----
    @abstractmethod
    def open(self) -> None: ...

    @abstractmethod
    def close(self) -> None: ...

    ready_poll_s: float = 0.5     # how long each status request of wait_ready waits

    @property
    def where(self) -> str:
        """The link's address, for messages (channel, endpoint)."""
        return self.name

    def wait_ready(self, timeout_s: float) -> BoardReport:
        """Until the board answers a status request; LinkError on timeout. The board process
        may still be starting, so each request that goes unanswered is simply repeated."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                return self.report(timeout_s=self.ready_poll_s)
            except LinkError:
                continue
        raise LinkError(f"{self.where}: the board did not answer within {timeout_s:g} s")

    @abstractmethod
    def param_read(self, name: str, timeout_s: float = 1.0) -> ParamAck: ...

    @abstractmethod
    def param_write(self, name: str, value: int, timeout_s: float = 1.0) -> ParamAck: ...

    @abstractmethod
    def command(self, command: str, timeout_s: float = 1.0) -> CommandAck:
        """"ARM", "DISARM", "STATUS_REQUEST", "CLEAR_COUNTERS"."""

    @abstractmethod
    def report(self, timeout_s: float = 1.0) -> BoardReport:
        """Asks for and returns the board's status, counters and timing."""

    @abstractmethod
    def send_sample(self, sample: Sample) -> None:
        """Setpoint and state of one control step."""

    @abstractmethod
    def recv_reply(self, timeout_s: float) -> StepReply | None:
        """The next thrust reply (with its telemetry, if sent), or None at the timeout."""

    def exchange(self, sample: Sample, timeout_s: float) -> StepReply:
        """Lockstep: send one sample, return the reply that echoes its seq. Sent again after
        each RESEND_INTERVAL_S without that reply, at most resend_tries(timeout_s) times."""
        want = sample.seq % self.seq_modulus
        # the resend interval never falls below 20 times the slowest answer seen so far: a
        # link that is slow (the emulated VM on a loaded machine) is not resent into
        interval = min(timeout_s / 2, max(RESEND_INTERVAL_S, 20 * self._slowest_reply_s))
        tries = max(2, int(timeout_s / interval))
        per_try = timeout_s / tries
        # A clock read is a system call where the link runs in User-mode Linux (about 50 us,
        # no vDSO): the reply time is sampled one exchange in REPLY_TIME_SAMPLING, and the
        # clock is read in a try only once a stale reply has come (its deadline is then
        # counted from that reply: a try lasts at most twice per_try).
        self._exchanges += 1
        timed = self._exchanges % REPLY_TIME_SAMPLING == 1
        for _ in range(tries):
            t0 = time.monotonic() if timed else None
            self.send_sample(sample)
            left = per_try
            while left > 0:
                reply = self.recv_reply(left)
                if reply is None:
                    break
                if reply.seq == want:
                    if t0 is not None:
                        self._slowest_reply_s = max(self._slowest_reply_s, time.monotonic() - t0)
                    return reply
                if t0 is None:
                    t0 = time.monotonic()
                left = t0 + per_try - time.monotonic()
        raise self.no_reply_error(sample, timeout_s, tries)

    _slowest_reply_s = 0.0
    _exchanges = 0

    def lockstep_c_stepper(self, controller: "LinkController"):
        """Optional: the lockstep exchange as a C stepper of the closed loop's kernel
        (afsmc.loop_kernel, loop_kernel.h): an object with `fn` and `ctx` (the stepper's
        address and its context), begin() and end() around the run (the stream's state handed
        over and taken back: seq, counters, log), raise_error(code, t, z, v, z_d, z_d', z_d'')
        raising what the Python path raises. The same datagrams as exchange(). Default: None,
        the Python loop with exchange()."""
        return None

    # ---- the fault injector's access to the wire (afsmc.transport.faults, lockstep) ----
    fault_can_bus = False   # True: the link is a CAN bus (error frames, bus-off)

    def _no_faults(self) -> UserError:
        return UserError(f"faults are not supported on the {self.name} link")

    def fault_pack(self, sample: Sample) -> list:
        """The frames / messages of one sample as they go on the wire, the state last (its
        arrival makes the board step)."""
        raise self._no_faults()

    def fault_part_bits(self, part) -> int:
        """How many bits of a part (or of a reply's raw form) a bit flip may hit."""
        raise self._no_faults()

    def fault_send(self, parts: list, sim_time_us: int) -> list[bool]:
        """The simulation time (never faulted), then each (part, flipped bits or None) in
        order; returns for each whether the board's link layer takes it (False for a
        corrupted one; MAVLink signing: False for a replay)."""
        raise self._no_faults()

    def fault_recv(self, timeout_s: float):
        """(the next thrust reply, its raw form) or None at the timeout."""
        raise self._no_faults()

    def fault_corrupt_reply(self, raw, bits: list[int]) -> bool:
        """A reply corrupted on its way: True if the host's link layer refuses it."""
        raise self._no_faults()

    def fault_bus_event(self, event: str) -> None:
        """CAN: "bus_off" | "restarted", as the bus controller reports them (error frames)."""
        raise UserError(f"faults.bus_off: a CAN fault; the {self.name} link has no bus")

    def fault_board_restarted(self) -> None:
        """The board process was restarted (faults.board_reset). Default: nothing."""

    def no_reply_error(self, sample: Sample, timeout_s: float, tries: int) -> "LinkError":
        """The error for a sample never answered, naming the likeliest cause: the board's
        receive queue overflowing (a flood), as the board counts it, if it still answers."""
        head = (f"{self.name}: no thrust reply to sample seq {sample.seq} within {timeout_s:g} s "
                f"({tries} tries)")
        try:
            rep = self.report(timeout_s=1.0)
        except LinkError:
            return LinkError(f"{head}; the board does not answer a status request either "
                             f"(gone, or its receive queue is flooded)")
        ovf = int(rep.counters.get("drop_rx_overflow", 0))
        if ovf:
            return LinkError(f"{head}; the board's receive queue overflowed: its kernel dropped "
                             f"{ovf} messages (drop_rx_overflow), a flood out-paces the board")
        return LinkError(f"{head}; the board is {rep.mode} and reports no receive overflow")


def find_board_binary(explicit: str | Path | None = None) -> Path:
    """The board's Linux binary: explicit (--board), AFSMC_BOARD_BIN, else the build's."""
    chosen = explicit or os.environ.get("AFSMC_BOARD_BIN")
    path = Path(chosen) if chosen else paths.require(paths.BOARD_BIN, "board")
    if not path.is_file() or not os.access(path, os.X_OK):
        raise UserError(f"board firmware not found at {path}: build it with `make board`")
    return path


@contextmanager
def lockstep_scheduling(pin_cpu: bool = True, batch: bool = False) -> Iterator[int | None]:
    """The scheduling of a lockstep run, for this process and the board process started
    inside the block (it inherits both); the old settings are restored after.

    In lockstep the host and the board strictly take turns, so:
    - with batch, both run SCHED_BATCH: a woken batch task does not preempt the running one.
      The board, woken by the first of a step's frames (sendmmsg reschedules between its
      messages), then waits until the host blocks for the reply instead of taking the CPU
      mid-send and sleeping again: a step is two hand-overs, not six. For the VM, where
      nothing else runs and a hand-over costs most: measured in the User-mode Linux guest,
      1.96x -> 2.64x and 1.41x -> 1.83x real time over vcan (pairs of 10 s runs, the machine
      loaded). Not on a shared machine: a batch task woken while another program runs waits
      for the next tick.
    - with pin_cpu, both are pinned to one CPU: two CPUs buy nothing, and each hand-over
      between CPUs wakes an idle core. Measured on these 2-core VMs, a lockstep MAVLink/UDP
      round trip took ~90 us with the cores idle and ~12 us with both processes on one CPU.

    Yields the CPU pinned to, or None."""
    old_policy = None
    if batch and hasattr(os, "sched_setscheduler") and hasattr(os, "SCHED_BATCH"):
        try:
            old_policy = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
        except OSError:  # a policy this process may not leave (e.g. realtime): keep it
            old_policy = None
    before = os.sched_getaffinity(0) if pin_cpu and hasattr(os, "sched_setaffinity") else None
    cpu = None
    if before is not None:
        cpu = min(before)
        os.sched_setaffinity(0, {cpu})
    try:
        yield cpu
    finally:
        if before is not None:
            os.sched_setaffinity(0, before)
        if old_policy is not None:
            os.sched_setscheduler(0, old_policy[0], old_policy[1])


# the busy-poll of an unpinned lockstep run, each side (firmware/hal/linux/lockstep_spin.h):
# measured 30, 50 and 100 us on this 2-CPU VM (paper case, 5 runs each, before the back-off
# was adaptive): 98-131x, 88-138x, 101-116x; 50 covers the board's turn (~6 us) and the
# host's (~3 us) many times over
LOCKSTEP_SPIN_US = 50


def spin_us_for(pinned_cpu: int | None) -> int:
    """The lockstep busy-poll for a run scheduled by lockstep_scheduling: 0 when both
    processes are pinned to one CPU (a spin there only keeps the peer off the CPU it waits
    for) or this process may run on one CPU only; else LOCKSTEP_SPIN_US."""
    if pinned_cpu is not None:
        return 0
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return LOCKSTEP_SPIN_US if cpus >= 2 else 0


def board_args(link: BoardLink, mode: str, spin_us: int = 0) -> list[str]:
    """The board process's arguments for this link in `mode`; spin_us > 0 (lockstep only):
    its --spin-us."""
    args = [*link.firmware_args(), f"--{mode}"]
    if spin_us > 0 and mode == "lockstep":
        args += ["--spin-us", str(int(spin_us))]
    return args


class BoardProcess:
    """The firmware as its own process: started with a link's arguments, stopped with SIGTERM."""

    def __init__(self, binary: Path, args: list[str], stderr_path: Path | None = None) -> None:
        self.argv = [str(binary), *args]
        self.stderr_path = stderr_path
        self._stderr = open(stderr_path, "w") if stderr_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=self._stderr)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout_s: float = 5.0) -> int:
        """SIGTERM, wait; SIGKILL if it does not stop. Returns the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._stderr is not subprocess.DEVNULL:
            self._stderr.close()
        return self.proc.returncode

    def stderr_text(self) -> str:
        if self.stderr_path and self.stderr_path.exists():
            return self.stderr_path.read_text(errors="replace")
        return ""

    def __enter__(self) -> "BoardProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


# ---- the one start-up sequence (afsmc sil, the benchmarks, the test fixtures) -----------

def start_board(link: BoardLink, binary: Path, mode: str = "lockstep",
                stderr_path: Path | None = None, ready_timeout_s: float = 15.0,
                spin_us: int = 0) -> BoardProcess:
    """1. The board process for this link in `mode` (lockstep | realtime), the link opened,
    the board answering. On a failure both are stopped; a board that died says so with the
    end of its stderr. spin_us (lockstep): both sides' busy-poll before blocking for the
    other's turn (spin_us_for; 0: none)."""
    spin_us = spin_us if mode == "lockstep" else 0
    link.lockstep_spin_us = spin_us
    proc = BoardProcess(binary, board_args(link, mode, spin_us), stderr_path=stderr_path)
    try:
        link.open()
        link.wait_ready(ready_timeout_s)
    except BaseException:
        link.close()
        dead = not proc.alive()
        proc.stop()
        if dead:
            raise UserError(f"the board process exited ({proc.proc.returncode}): "
                            f"{proc.stderr_text().strip()[-500:]}") from None
        raise
    return proc


def configure_and_arm(link: BoardLink, values: dict[str, int], timeout_s: float = 1.0,
                      fresh: bool = True) -> CommandAck:
    """2. fresh: DISARM and CLEAR_COUNTERS first (a board that ran before starts clean);
    every parameter written and read back; ARM."""
    if fresh:
        link.command("DISARM", timeout_s)
        link.command("CLEAR_COUNTERS", timeout_s)
    configure_board(link, values, timeout_s)
    return arm(link, timeout_s)


def configure_board(link: BoardLink, values: dict[str, int], timeout_s: float = 1.0) -> None:
    """Writes each parameter and checks the board holds exactly that word."""
    for name, value in values.items():
        ack = link.param_write(name, int(value), timeout_s)
        if ack.status != ParamStatus.OK or ack.value != int(value):
            raise LinkError(f"board refused {name} = {value}: {ack.status} (holds {ack.value})")


def arm(link: BoardLink, timeout_s: float = 1.0) -> CommandAck:
    ack = link.command("ARM", timeout_s)
    if ack.result != CommandResult.OK:
        raise LinkError(f"board refused ARM: {ack.result} (detail {ack.detail})")
    return ack


class LinkController:
    """A Controller whose step() goes over a link to the board process.

    lockstep: every step sends the sample and waits for the thrust reply echoing its seq
    (simulation time is the board's clock). realtime: steps are paced to the wall clock
    (t0 + t_s); the reply used is the first one echoing this step's seq that arrives before
    the next step is due, else the latest one received (counted in `late_replies`)."""

    name = "fixed"

    def __init__(self, link: BoardLink, mode: str = "lockstep", reply_timeout_s: float = 5.0,
                 control_dt_s: float = 0.002) -> None:
        if mode not in ("lockstep", "realtime"):
            raise UserError(f"unknown SIL mode {mode!r}")
        self.link = link
        self.mode = mode
        self.reply_timeout_s = reply_timeout_s
        self.dt = control_dt_s
        self.seq = 0
        self.late_replies = 0
        self.stale_setpoints = 0
        self.replies: list[StepReply] = []
        self._t0: float | None = None
        self._last: StepReply | None = None
        self._tel = (0, 0, 0)
        self.last_mode: str | None = None
        self.mode_changes: list[tuple[float, str]] = []   # sensor mode: (t_s, mode) as seen
        # sensor faults (faults.rearm): ARM again this long after FAILSAFE is seen (the link is
        # perfect then: FAILSAFE is the board's verdict on its sensor); None: never
        self.rearm_after_s: float | None = None
        self.rearms: list[float] = []
        self._failsafe_t: float | None = None
        # realtime with link faults (afsmc.transport.realtime_faults): the ESC's hold time;
        # a step without a new reply for that long gets neutral (0 N), not the last thrust
        self.esc_hold_s: float | None = None
        self.esc_neutral_steps = 0
        self._last_reply_t: float | None = None
        # the lockstep hot path of a link that offers one (MavlinkUdpLink.exchange_words)
        path = getattr(link, "lockstep_words_path", None)
        self._exchange_words = path() if path is not None and mode == "lockstep" else None

    def _sample(self, inp: ControlInput) -> Sample:
        raw = convert.quantise_input(inp)
        return Sample(seq=self.seq, time_us=convert.round_half_away(inp.t_s * 1e6), raw=raw)

    def step(self, inp: ControlInput) -> ControlOutput:
        sample = self._sample(inp)
        if self.mode == "lockstep":
            reply = self.link.exchange(sample, self.reply_timeout_s)
        else:
            reply = self._step_realtime(sample, inp.t_s)
        self.seq += 1
        self.last_mode = reply.mode
        if reply.setpoint_stale:
            self.stale_setpoints += 1
        if reply.s_q4 is not None:
            self._tel = (reply.s_q4, reply.d_hat_uN or 0, reply.k_uN or 0)
        s_q4, d_hat, k = self._tel
        return ControlOutput(u_N=convert.thrust_N(reply.thrust_uN), s_m_s=convert.s_m_s(s_q4),
                             d_hat_N=convert.force_N(d_hat), K_N=convert.force_N(k),
                             u_raw=int(reply.thrust_uN))

    def step_values(self, t_s: float, z_m: float, z_dot_m_s: float, z_d_m: float,
                    z_d_dot_m_s: float, z_d_ddot_m_s2: float) -> tuple:
        """step() without its per-step objects (ControlInput, RawInput, Sample, StepReply,
        ControlOutput), for the closed loop's hot path: the same words on the wire, the same
        bookkeeping; returns (u_N, s_m_s, d_hat_N, K_N, u_raw). Falls back to step() where
        the link has no such path or the run is not lockstep."""
        fast = self._exchange_words
        if fast is None:
            out = self.step(ControlInput(t_s=t_s, z_m=z_m, z_dot_m_s=z_dot_m_s, z_d_m=z_d_m,
                                         z_d_dot_m_s=z_d_dot_m_s, z_d_ddot_m_s2=z_d_ddot_m_s2))
            return out.u_N, out.s_m_s, out.d_hat_N, out.K_N, out.u_raw
        q = convert.quantise_um
        thrust, mode, stale, s_q4, d_hat, k = fast(
            self.seq, convert.round_half_away(t_s * 1e6),
            (q(z_m), q(z_dot_m_s), q(z_d_m), q(z_d_dot_m_s), q(z_d_ddot_m_s2)), self.reply_timeout_s)
        self.seq += 1
        self.last_mode = mode
        if stale:
            self.stale_setpoints += 1
        if s_q4 is not None:
            self._tel = (s_q4, d_hat or 0, k or 0)
        s_q4, d_hat, k = self._tel
        return (thrust / convert.UM, s_q4 / convert.Q4_UM, d_hat / convert.UM, k / convert.UM,
                int(thrust))

    def c_stepper(self):
        """The C stepper of the closed loop's kernel (afsmc.loop_kernel) for this controller:
        the link's lockstep exchange in C (BoardLink.lockstep_c_stepper), which keeps this
        object's bookkeeping (seq, last_mode, stale_setpoints, telemetry) as step_values
        does; None where the link has none or the run is not lockstep."""
        offer = getattr(self.link, "lockstep_c_stepper", None)
        if offer is None or self.mode != "lockstep" or self._exchange_words is None:
            return None
        cls = type(self)
        if cls.step is not LinkController.step or cls.step_values is not LinkController.step_values:
            return None   # a subclass that steps differently keeps its own step()
        return offer(self)

    def _step_realtime(self, sample: Sample, t_s: float) -> StepReply:
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now - t_s
        due = self._t0 + t_s
        if due > now:
            time.sleep(due - now)
        self.link.send_sample(sample)
        want = sample.seq % self.link.seq_modulus
        # the reply is due within one board period; a host behind the wall clock still waits
        # that long for it
        next_due = max(due + self.dt, time.perf_counter() + self.dt)
        got: StepReply | None = None
        while True:
            left = next_due - time.perf_counter()
            if left <= 0:
                break
            r = self.link.recv_reply(left)
            if r is None:
                break
            self._last = r
            self._last_reply_t = t_s     # a command the ESC received in this period
            if r.seq == want:
                got = r
                break
        if got is None:
            self.late_replies += 1
            if self._last is None:
                return StepReply(seq=-1, thrust_uN=0, mode="?", forced_zero=True)
            if (self.esc_hold_s is not None and self._last_reply_t is not None
                    and t_s - self._last_reply_t >= self.esc_hold_s - 1e-9):
                self.esc_neutral_steps += 1   # the ESC gave up on the link: neutral
                return StepReply(seq=-1, thrust_uN=0, mode=self._last.mode, forced_zero=True)
            return self._last
        return got

    def step_sensor(self, inp) -> "object":
        """Sensor mode, lockstep: the setpoint and the raw sensor words of one period
        (afsmc.sensor_mode.SensorInput) out, the thrust word and the ESC command back."""
        from afsmc.sensor_mode import SensorOutput

        if self.mode != "lockstep":
            raise UserError("the sensor mode runs in lockstep only")
        raw = RawInput(0, 0, convert.quantise(inp.z_d_m, convert.UM),
                       convert.quantise(inp.z_d_dot_m_s, convert.UM),
                       convert.quantise(inp.z_d_ddot_m_s2, convert.UM))
        sample = Sample(seq=self.seq, time_us=convert.round_half_away(inp.t_s * 1e6), raw=raw,
                        sensor=SensorWords(inp.d1, inp.d2, inp.acc_raw))
        reply = self.link.exchange(sample, self.reply_timeout_s)
        self.seq += 1
        if reply.mode != self.last_mode:
            self.mode_changes.append((inp.t_s, str(reply.mode)))
            self._failsafe_t = inp.t_s if reply.mode == BoardMode.FAILSAFE else None
        self.last_mode = reply.mode
        if (self._failsafe_t is not None and self.rearm_after_s is not None
                and inp.t_s - self._failsafe_t >= self.rearm_after_s - 1e-9):
            arm(self.link)          # the board re-initialises its estimator from the next
            self.rearms.append(inp.t_s)   # conversion; without one it gives up again
            self._failsafe_t = None
        if reply.esc_us is None:
            raise LinkError(f"{self.link.name}: the board answered sample seq {sample.seq} "
                            f"without an ESC command: is {params.by_host_role('board_mode').name} "
                            f"= 1 (sensor mode)?")
        if reply.s_q4 is not None:
            self._tel = (reply.s_q4, reply.d_hat_uN or 0, reply.k_uN or 0)
        s_q4, d_hat, k = self._tel
        return SensorOutput(u_N=convert.thrust_N(reply.thrust_uN), esc_us=float(reply.esc_us),
                            s_m_s=convert.s_m_s(s_q4), d_hat_N=convert.force_N(d_hat),
                            K_N=convert.force_N(k), depth_est_m=math.nan, velocity_est_m_s=math.nan,
                            u_raw=int(reply.thrust_uN), esc_raw=int(reply.esc_us))

    def close(self) -> None:
        pass
