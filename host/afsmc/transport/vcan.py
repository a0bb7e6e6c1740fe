"""The SocketCAN link (vcan0 by default): frames encoded and decoded with cantools from
the DBC (build/generated/thruster_board.dbc, made from protocol/thruster_board.dbc.in and the
parameter table: frame IDs, lengths, ranges and every value table come from it, nothing is
copied here), sent and received with python-can, every frame of the exchange in
both directions logged to bus.log (python-can's Logger, candump format, `cantools decode` reads
it). A kernel filter passes only the board's frames to this socket: other nodes' traffic on a
shared bus is neither read nor logged here.

Where the kernel has no SocketCAN, `afsmc sil --transport vcan` and the vcan tests run inside
a small VM (afsmc.vm); this module itself always talks to a real SocketCAN interface."""

from __future__ import annotations

import argparse
import select
import socket
import struct
import time
from pathlib import Path

import can
import cantools
from cantools.database.namedsignalvalue import NamedSignalValue

from afsmc import paths
from afsmc.transport import can_batch
from afsmc.transport.base import (BoardLink, BoardMode, BoardReport, CommandAck, CommandResult,
                                  LinkError, ParamAck, ParamStatus, Sample, StepReply, as_enum,
                                  telemetry_divider)

# Control-plane timeouts are bounded by progress, not by a guess of how slow a machine is
# (the emulated VM is 100x slower than a native bus): a request's timeout is a time of
# *silence*, restarted by every frame the board sends, at most PROGRESS_FRAMES frames that are
# not the answer; then the request is sent again (every request is idempotent: ARM answers
# ALREADY, taken as OK after a resend), at most CONTROL_TRIES times.
CONTROL_TRIES = 4
PROGRESS_FRAMES = 500
VOLATILE = {"THRUST", "TELEM_A", "TELEM_B", "ESC"}
# A blocking read waits at most this long before the wait's own deadline is checked (the
# socket's SO_RCVTIMEO): a wait that is answered in time never reads the clock.
RECV_SLICE_S = 0.02


def dbc_path() -> Path:
    return paths.require(paths.DBC, "generated")


def load_dbc() -> cantools.database.Database:
    return cantools.database.load_file(str(dbc_path()))


def frame_ids(db: cantools.database.Database | None = None) -> dict[str, int]:
    """Message name -> CAN identifier, from the DBC."""
    return {m.name: m.frame_id for m in (db or load_dbc()).messages}


def board_tx_ids(db: cantools.database.Database) -> tuple[int, ...]:
    """The frames the board sends (its node in the DBC): the only ones this socket takes
    (a kernel filter: a busy bus costs nothing here)."""
    return tuple(m.frame_id for m in db.messages if "BOARD" in m.senders)


def choices(db: cantools.database.Database, message: str, signal: str) -> dict[str, int]:
    """A signal's value table from the DBC, name -> code."""
    sig = db.get_message_by_name(message).get_signal_by_name(signal)
    return {str(name): int(code) for code, name in (sig.choices or {}).items()}


def code(v: object) -> int:
    """The raw code of a decoded signal (a choice or a plain integer)."""
    return v.value if isinstance(v, NamedSignalValue) else int(v)  # type: ignore[call-overload]


def label(v: object) -> str:
    """The name of a decoded choice; '?<code>' for a code the DBC does not name."""
    return str(v.name) if isinstance(v, NamedSignalValue) else f"?{v}"


class VcanLink(BoardLink):
    name = "vcan"
    seq_modulus = 256
    log_name = "bus.log"

    def __init__(self, channel: str = "vcan0", log_path: Path | None = None) -> None:
        self.channel = channel
        self.log_path = log_path
        self.db = load_dbc()
        self.msgs = {m.name: m for m in self.db.messages}
        self.param_index = choices(self.db, "PARAM_WRITE", "index")
        self.commands = choices(self.db, "BOARD_CMD", "cmd")
        self.bus: can.BusABC | None = None
        self.logger: can.Listener | None = None
        self.frames_rx = 0
        self.frames_tx = 0
        self._pending_thrust: dict | None = None
        self._inbox: list[can.Message] = []
        self._batch: can_batch.FrameBatch | None = None
        self._ranges: dict[str, dict[str, tuple[int, int]]] = {}
        self.telem_div = 1

    # ---- command line ----
    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        g = parser.add_argument_group("vcan transport")
        g.add_argument("--channel", default="vcan0", help="SocketCAN interface (default vcan0)")

    @classmethod
    def from_args(cls, args: argparse.Namespace, log_path: Path | None) -> "VcanLink":
        return cls(channel=getattr(args, "channel", "vcan0") or "vcan0", log_path=log_path)

    @classmethod
    def needs_vm(cls, args: argparse.Namespace) -> bool:
        from afsmc import vm

        return vm.needs_vm(getattr(args, "channel", "vcan0") or "vcan0")

    def firmware_args(self) -> list[str]:
        return ["--can", self.channel]

    def prepare(self) -> None:
        from afsmc import vm

        vm.ensure_native_vcan(self.channel)

    # ---- bus ----
    def open(self) -> None:
        try:
            self.bus = can.Bus(interface="socketcan", channel=self.channel,
                               receive_own_messages=False,
                               can_filters=[{"can_id": i, "can_mask": 0x7FF, "extended": False}
                                            for i in board_tx_ids(self.db)])
        except (OSError, can.CanError) as exc:
            raise LinkError(f"cannot open SocketCAN interface {self.channel}: {exc}") from exc
        sock = getattr(self.bus, "socket", None)
        if sock is not None and can_batch.available():
            # frames in batches, one system call each way per step (afsmc.transport.can_batch)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO,
                            struct.pack("ll", 0, int(RECV_SLICE_S * 1e6)))
            self._batch = can_batch.FrameBatch(sock.fileno())
        if self.log_path is not None:
            self.logger = can.Logger(str(self.log_path))

    def close(self) -> None:
        if self.bus is not None:
            # frames already queued on the socket are still logged
            self._inbox.clear()
            while self._recv(0.0) is not None:
                self._inbox.clear()
            self._batch = None
            self.bus.shutdown()
            self.bus = None
        if self.logger is not None:
            self.logger.stop()
            self.logger = None

    def _log(self, msg: can.Message) -> None:
        if self.logger is not None:
            self.logger.on_message_received(msg)

    def send_raw(self, arbitration_id: int, data: bytes, extended: bool = False,
                 remote: bool = False, dlc: int | None = None) -> None:
        """Any frame, valid or not (the bad-input tests use this)."""
        assert self.bus is not None
        msg = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=extended,
                          is_remote_frame=remote, dlc=dlc if dlc is not None else len(data),
                          channel=self.channel, timestamp=time.time(), is_rx=False)
        if extended or remote or self._batch is None:
            self._send_bus(msg)
        else:
            self._send_frames([(arbitration_id, bytes(data))], [msg])

    def _send_bus(self, msg: can.Message) -> None:
        assert self.bus is not None
        for attempt in range(50):
            try:
                self.bus.send(msg)
                break
            except (can.CanOperationError, OSError) as exc:  # ENOBUFS under a burst
                if attempt == 49:
                    raise LinkError(f"{self.channel}: send failed: {exc}") from exc
                time.sleep(0.0005)
        self.frames_tx += 1
        self._log(msg)

    def _send_frames(self, frames: list[tuple[int, bytes]], msgs: list[can.Message]) -> None:
        """Classic frames, in order, in one system call (retried on ENOBUFS: a full queue
        under a burst), each logged once it is sent."""
        assert self._batch is not None
        done = 0
        for attempt in range(50):
            try:
                done += self._batch.send(frames[done:])
                break
            except OSError as exc:
                done += getattr(exc, "frames_sent", 0)
                if attempt == 49:
                    raise LinkError(f"{self.channel}: send failed: {exc}") from exc
                time.sleep(0.0005)
        self.frames_tx += len(frames)
        for m in msgs:
            self._log(m)

    def drain(self, quiet_s: float = 0.2, max_s: float = 30.0) -> int:
        """Reads (and logs) frames until none arrives for quiet_s; returns how many."""
        n = 0
        end = time.monotonic() + max_s
        self._inbox.clear()
        while time.monotonic() < end:
            if self._recv(quiet_s) is None:
                break
            n += 1
        return n

    def _raw_ranges(self, m) -> dict[str, tuple[int, int]]:
        r = self._ranges.get(m.name)
        if r is None:
            r = {s.name: (round((s.minimum - s.offset) / s.scale), round((s.maximum - s.offset) / s.scale))
                 for s in m.signals}
            self._ranges[m.name] = r
        return r

    def encode(self, name: str, **values: int) -> tuple[int, bytes]:
        """(frame id, data), encoded with cantools from the DBC; a value outside its DBC range
        is refused here (the board would drop the frame as OUT_OF_RANGE)."""
        m = self.msgs[name]
        for sig, (lo, hi) in self._raw_ranges(m).items():
            v = values.get(sig)
            if v is None:
                raise LinkError(f"{name}: signal {sig} missing")
            if not lo <= v <= hi:
                raise LinkError(f"{name}.{sig} = {v} is outside the DBC range {lo}..{hi} (raw)")
        return m.frame_id, m.encode(values, scaling=False, strict=False)

    def send(self, name: str, **values: int) -> None:
        self.send_raw(*self.encode(name, **values))

    def send_many(self, frames: list[tuple[int, bytes]]) -> None:
        """Classic frames, in order: one system call where the socket allows it."""
        if self._batch is None:
            for f in frames:
                self.send_raw(*f)
            return
        now = time.time()
        msgs = [can.Message(arbitration_id=i, data=d, is_extended_id=False, dlc=len(d),
                            channel=self.channel, timestamp=now, is_rx=False) for i, d in frames]
        self._send_frames(frames, msgs)

    def _recv(self, timeout_s: float) -> can.Message | None:
        if self._inbox:
            return self._inbox.pop(0)
        if self._batch is not None:
            self._fill(timeout_s)
            return self._inbox.pop(0) if self._inbox else None
        assert self.bus is not None
        msg = self.bus.recv(timeout_s)
        if msg is not None:
            self._received(msg)
        return msg

    def _received(self, msg: can.Message) -> None:
        # on vcan every frame is "created locally": mark the board's frames as received
        msg.is_rx = True
        self.frames_rx += 1
        self._log(msg)

    def _fill(self, timeout_s: float) -> None:
        """Reads what the socket holds into the inbox, waiting up to timeout_s for the first
        frame. A wait answered within RECV_SLICE_S reads no clock."""
        assert self._batch is not None
        if 0 < timeout_s < RECV_SLICE_S:  # shorter than a blocking read's slice: poll
            got = self._batch.recv(block=False)
            if not got and select.select([self._batch.fd], [], [], timeout_s)[0]:
                got = self._batch.recv(block=False)
            self._queue(got)
            return
        deadline = None
        while True:
            got = self._batch.recv(block=timeout_s > 0)
            if got:
                break
            if timeout_s <= 0:
                return
            now = time.monotonic()
            if deadline is None:
                deadline = now - RECV_SLICE_S + timeout_s
            if now >= deadline:
                return
        self._queue(got)

    def _queue(self, got: list[tuple[int, int, bytes, float | None]]) -> None:
        for can_id, dlc, data, stamp in got:
            ext = bool(can_id & 0x80000000)
            msg = can.Message(arbitration_id=can_id & (0x1FFFFFFF if ext else 0x7FF),
                              is_extended_id=ext, is_remote_frame=bool(can_id & 0x40000000),
                              is_error_frame=bool(can_id & 0x20000000), dlc=dlc, data=data,
                              channel=self.channel,
                              timestamp=stamp if stamp is not None else time.time())
            self._received(msg)
            self._inbox.append(msg)

    def _decode(self, msg: can.Message) -> tuple[str, dict] | None:
        if msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame:
            return None
        try:
            m = self.db.get_message_by_frame_id(msg.arbitration_id)
        except KeyError:
            return None
        if len(msg.data) != m.length:
            return None
        return m.name, m.decode(bytes(msg.data), scaling=False, decode_choices=True)

    def wait_for(self, names: set[str], timeout_s: float, keep_others: bool = False,
                 match=None, progress: bool = False) -> tuple[str, dict] | None:
        """The next frame whose message is in `names` (and `match(d)`), or None. Frames of
        other messages are dropped from the inbox (or kept, with keep_others). progress:
        timeout_s is a time of silence, restarted by every frame received, for at most
        PROGRESS_FRAMES frames."""
        # the clock is read only once a frame that is not the answer has come (a system call
        # in User-mode Linux): the deadline then counts from that frame, so a wait lasts at
        # most twice timeout_s (progress: timeout_s of silence, restarted by each frame)
        deadline: float | None = None
        kept: list[can.Message] = []
        frames = 0
        try:
            while True:
                left = timeout_s if deadline is None else deadline - time.monotonic()
                if left < 0:
                    return None
                msg = self._recv(left)
                if msg is None:
                    return None
                frames += 1
                dec = self._decode(msg)
                if dec is not None and dec[0] in names and (match is None or match(dec[1])):
                    return dec
                if deadline is None or (progress and frames <= PROGRESS_FRAMES):
                    deadline = time.monotonic() + timeout_s
                # step replies are only of use to recv_reply: never queue them up (a realtime
                # board sends one every 2 ms, armed or not)
                if keep_others and (dec is None or dec[0] not in VOLATILE):
                    kept.append(msg)
        finally:
            if kept:
                self._inbox[:0] = kept

    # ---- BoardLink ----
    ready_poll_s = 0.5

    @property
    def where(self) -> str:
        return self.channel

    def _index(self, name: str) -> int:
        if name not in self.param_index:
            raise LinkError(f"unknown board parameter {name!r}")
        return self.param_index[name]

    def _ask(self, send, names: set[str], timeout_s: float, match=None,
             keep_others: bool = False) -> tuple[tuple[str, dict] | None, int]:
        """send() the request, wait for its answer (progress-bounded, see CONTROL_TRIES);
        returns (the answer or None, how many times it was sent)."""
        for tries in range(1, CONTROL_TRIES + 1):
            send()
            got = self.wait_for(names, timeout_s, keep_others=keep_others, match=match,
                                progress=True)
            if got is not None:
                return got, tries
        return None, CONTROL_TRIES

    def _param_ack(self, index: int, op: str, timeout_s: float, send) -> ParamAck:
        got, _ = self._ask(send, {"PARAM_ACK"}, timeout_s,
                           match=lambda d: code(d["index"]) == index and d["op"] == op)
        if got is None:
            raise LinkError(f"no PARAM_ACK for parameter index {index}: {CONTROL_TRIES} requests, "
                            f"each answered by {timeout_s:g} s of silence")
        d = got[1]
        name = d["index"].name if isinstance(d["index"], NamedSignalValue) else f"#{index}"
        return ParamAck(name=str(name), index=index, op=str(d["op"]),
                        status=as_enum(ParamStatus, label(d["status"])), value=int(d["value"]))

    def param_read(self, name: str, timeout_s: float = 1.0) -> ParamAck:
        return self.param_read_index(self._index(name), timeout_s)

    def param_read_index(self, index: int, timeout_s: float = 1.0) -> ParamAck:
        return self._param_ack(index, "READ", timeout_s, lambda: self.send("PARAM_READ", index=index))

    def param_write(self, name: str, value: int, timeout_s: float = 1.0) -> ParamAck:
        return self.param_write_index(self._index(name), value, timeout_s)

    def param_write_index(self, index: int, value: int, timeout_s: float = 1.0) -> ParamAck:
        ack = self._param_ack(index, "WRITE", timeout_s,
                              lambda: self.send("PARAM_WRITE", index=index, value=value))
        if ack.name == telemetry_divider():
            self.telem_div = max(1, ack.value)
        return ack

    def command(self, command: str, timeout_s: float = 1.0) -> CommandAck:
        cmd = self.commands.get(command)
        if cmd is None:
            raise LinkError(f"unknown command {command!r} (known: {', '.join(self.commands)})")
        return self.command_code(cmd, timeout_s)

    def command_code(self, cmd: int, timeout_s: float = 1.0, keep_others: bool = False) -> CommandAck:
        got, tries = self._ask(lambda: self.send_raw(self.msgs["BOARD_CMD"].frame_id, bytes([cmd])),
                               {"CMD_ACK"}, timeout_s, match=lambda d: code(d["cmd"]) == cmd,
                               keep_others=keep_others)
        if got is None:
            raise LinkError(f"no CMD_ACK for command {cmd}: {CONTROL_TRIES} requests, each "
                            f"answered by {timeout_s:g} s of silence")
        d = got[1]
        res = as_enum(CommandResult, label(d["result"]))
        if tries > 1 and d["cmd"] == "ARM" and res == CommandResult.ALREADY:
            res = CommandResult.OK  # the first ARM did it; its answer was lost
        name = str(d["cmd"]) if isinstance(d["cmd"], NamedSignalValue) else f"#{cmd}"
        return CommandAck(command=name, result=res, mode=as_enum(BoardMode, label(d["mode"])),
                          detail=int(d["detail"]))

    def report(self, timeout_s: float = 1.0) -> BoardReport:
        want = {"STATUS", "COUNTERS_A", "COUNTERS_B", "COUNTERS_C", "COUNTERS_D", "COUNTERS_E",
                "TIMING"}
        ids = {self.msgs[n].frame_id for n in want}
        self._inbox = [m for m in self._inbox if m.arbitration_id not in ids]  # no stale parts
        self.command_code(self.commands["STATUS_REQUEST"], timeout_s, keep_others=True)
        parts: dict[str, dict] = {}
        while want - parts.keys():
            got = self.wait_for(want - parts.keys(), timeout_s, keep_others=True, progress=True)
            if got is None:
                raise LinkError(f"incomplete status report (missing {sorted(want - parts.keys())})")
            parts[got[0]] = got[1]
        st = parts["STATUS"]
        counters: dict[str, int] = {}
        for n in ("COUNTERS_A", "COUNTERS_B", "COUNTERS_C", "COUNTERS_D", "COUNTERS_E"):
            counters.update({k: int(v) for k, v in parts[n].items() if k != "reserved"})
        t = parts["TIMING"]
        faults = {k[len("fault_"):]: bool(v) for k, v in st.items() if k.startswith("fault_")}
        return BoardReport(mode=as_enum(BoardMode, label(st["mode"])), faults=faults, counters=counters,
                           timing={"jitter_max_s": t["jitter_max"] * 1e-6,
                                   "jitter_mean_s": t["jitter_mean"] * 1e-6,
                                   "exec_max_s": t["exec_max"] * 1e-6,
                                   "overruns": int(t["overruns"])},
                           board_time_s=st["board_time"] * 1e-6)

    _sensor_mode = False

    def send_sample(self, sample: Sample) -> None:
        r = sample.raw
        seq = sample.seq % 256
        frames = [
            self.encode("SETPOINT_POS", z_d=r.z_d_um, z_d_dot=r.z_d_dot_um_s, seq=seq),
            self.encode("SETPOINT_ACC", z_d_ddot=r.z_d_ddot_um_s2, seq=seq,
                        time=sample.time_us % (1 << 32))]
        sn = sample.sensor
        if sn is None:
            frames.append(self.encode("STATE", depth=r.depth_um, velocity=r.velocity_um_s, seq=seq))
        else:
            # sensor mode: the conversion (if one ended), then the period's trigger
            self._sensor_mode = True
            if sn.d1 or sn.d2:
                frames.append(self.encode("SENSOR_BARO", d1=sn.d1, d2=sn.d2, seq=seq))
            frames.append(self.encode("SENSOR_IMU", acc_z=0 if sn.acc_raw is None else sn.acc_raw,
                                      seq=seq, acc_valid=int(sn.acc_raw is not None)))
        self.send_many(frames)

    def recv_reply(self, timeout_s: float) -> StepReply | None:
        """THRUST, then (if the board sends telemetry this step) TELEM_A and TELEM_B, which
        follow it immediately on the bus."""
        got = self.wait_for({"THRUST"}, timeout_s)
        if got is None:
            return None
        th = got[1]
        tel_a = tel_b = None
        esc = None
        if self._sensor_mode:
            # the board sends ESC right after its THRUST in the sensor mode
            e = self.wait_for({"ESC", "THRUST"}, 0.5, keep_others=True)
            if e is not None and e[0] == "ESC" and int(e[1]["seq"]) == int(th["seq"]):
                esc = int(e[1]["esc"])
            elif e is not None:
                self._requeue(e)
        # telemetry follows THRUST every telemetry_divider() steps (steps since arm; the frame's
        # 16-bit step count decides it exactly for divisors of 2^16, else up to the wrap)
        if not th["forced_zero"] and th["step"] % self.telem_div == 0:
            a = self.wait_for({"TELEM_A", "THRUST"}, 0.05, keep_others=True)
            if a is not None and a[0] == "TELEM_A":
                tel_a = a[1]
                b = self.wait_for({"TELEM_B", "THRUST"}, 0.05, keep_others=True)
                if b is not None and b[0] == "TELEM_B":
                    tel_b = b[1]
                elif b is not None:
                    self._requeue(b)
            elif a is not None:
                self._requeue(a)
        return StepReply(seq=int(th["seq"]), thrust_uN=int(th["thrust"]),
                         mode=as_enum(BoardMode, label(th["mode"])),
                         limited=bool(th["limited"]), core_sat=bool(th["core_sat"]),
                         setpoint_stale=bool(th["setpoint_stale"]),
                         forced_zero=bool(th["forced_zero"]), step=int(th["step"]),
                         s_q4=int(tel_a["s"]) if tel_a else None,
                         d_hat_uN=int(tel_a["d_hat"]) if tel_a else None,
                         k_uN=int(tel_b["K"]) if tel_b else None, esc_us=esc)

    # ---- the fault injector's access to the wire (afsmc.transport.faults) ----
    fault_can_bus = True
    # error frames as a bus controller reports them (linux/can/error.h)
    ERR_PROT, ERR_BUSOFF, ERR_RESTARTED = 0x008, 0x040, 0x100
    ERR_PROT_LOC_CRC_SEQ = 0x08

    def fault_pack(self, sample: Sample) -> list:
        """The frames send_sample puts on the bus, the trigger last: STATE, or in the sensor
        mode SENSOR_IMU (after SENSOR_BARO when a conversion ended)."""
        r = sample.raw
        seq = sample.seq % 256
        frames = [self.encode("SETPOINT_POS", z_d=r.z_d_um, z_d_dot=r.z_d_dot_um_s, seq=seq),
                  self.encode("SETPOINT_ACC", z_d_ddot=r.z_d_ddot_um_s2, seq=seq,
                              time=sample.time_us % (1 << 32))]
        sn = sample.sensor
        if sn is None:
            frames.append(self.encode("STATE", depth=r.depth_um, velocity=r.velocity_um_s, seq=seq))
            return frames
        self._sensor_mode = True   # the replies: THRUST, then its ESC
        if sn.d1 or sn.d2:
            frames.append(self.encode("SENSOR_BARO", d1=sn.d1, d2=sn.d2, seq=seq))
        frames.append(self.encode("SENSOR_IMU", acc_z=0 if sn.acc_raw is None else sn.acc_raw,
                                  seq=seq, acc_valid=int(sn.acc_raw is not None)))
        return frames

    def fault_part_bits(self, part) -> int:
        # a classic data frame: SOF, 11-bit ID, RTR, IDE, r0, DLC, data, 15-bit CRC
        return 1 + 11 + 3 + 4 + 8 * (len(part[1]) if part else 8) + 15

    def send_error_frame(self, classes: int, data: bytes = bytes(8)) -> None:
        """An error frame (CAN_ERR_FLAG | classes), as a controller reports a bus error."""
        self._send_bus(can.Message(arbitration_id=classes, is_error_frame=True, is_extended_id=False,
                                   dlc=8, data=data, channel=self.channel, timestamp=time.time()))

    def _crc_error(self) -> None:
        # a protocol violation located in the CRC sequence: what every node's controller
        # reports for a frame with flipped bits (and the frame is not received)
        self.send_error_frame(self.ERR_PROT, bytes([0, 0, 0, self.ERR_PROT_LOC_CRC_SEQ, 0, 0, 0, 0]))

    def fault_send(self, parts: list, sim_time_us: int) -> list[bool]:
        batch = [self.encode("SIM_TIME", time=sim_time_us % (1 << 32))]
        out = []
        for part, bits in parts:
            if bits is not None:
                self.send_many(batch)
                batch = []
                self._crc_error()
                out.append(False)
            else:
                batch.append(part)
                out.append(True)
        if batch:
            self.send_many(batch)
        return out

    def fault_recv(self, timeout_s: float):
        r = self.recv_reply(timeout_s)
        return None if r is None else (r, None)

    def fault_corrupt_reply(self, raw, bits: list[int]) -> bool:
        self._crc_error()
        return True

    def fault_bus_event(self, event: str) -> None:
        self.send_error_frame(self.ERR_BUSOFF if event == "bus_off" else self.ERR_RESTARTED)

    def _requeue(self, dec: tuple[str, dict]) -> None:
        """Put a decoded frame back at the head of the inbox (re-encoded from its raw values)."""
        m = self.msgs[dec[0]]
        self._inbox.insert(0, can.Message(arbitration_id=m.frame_id, is_extended_id=False,
                                          data=m.encode(dec[1], scaling=False, strict=False)))
