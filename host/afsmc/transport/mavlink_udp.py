"""The MAVLink v2 / UDP link (transport "mavlink-udp"): the board process listens on
udp:127.0.0.1:PORT and answers whoever last sent to it; this side sends from its own socket.

Standard messages configure and watch the board (PARAM_SET/PARAM_VALUE, COMMAND_LONG/ACK,
HEARTBEAT, STATUSTEXT); the control stream uses the project's dialect (protocol/afsmc_board.xml):
AFSMC_STATE_SAMPLE out, AFSMC_THRUST back, micrometre words and a 32-bit sequence counter.
Every datagram in both directions goes into `link.tlog` (MAVLink telemetry log: 8-byte
big-endian microsecond timestamp, then the frame), which pymavlink's mavlogdump.py reads.

Parameters: the board's table holds raw int32 words; PARAM_SET carries a float32 in SI units.
A write sends the float32 that the board's float-free conversion turns into exactly the raw
word asked for (checked here with the same rule, afsmc.transport.mavlink_dialect), so a
lockstep run over MAVLink is bit-identical to the in-process fixed-point run.

The hot path (one sample out, one thrust back) is packed and checked by hand with struct,
fastcrc (pymavlink's own CRC when present) and hashlib, not through pymavlink's generic
encoder: tests/test_mavlink_link.py checks both against pymavlink byte for byte."""

from __future__ import annotations

import argparse
import ctypes
import hashlib
import os
import select
import socket
import stat
import struct
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from afsmc.firmware.convert import RawInput
from afsmc.transport import mavlink_dialect as md
from afsmc.transport.base import (BoardLink, BoardMode, BoardReport, CommandAck, CommandResult,
                                  LinkError, ParamAck, ParamStatus, Sample, StepReply, as_enum,
                                  resend_tries)

try:  # pymavlink uses the same package for its CRC when it is installed
    from fastcrc import crc16 as _crc16

    def crc_mcrf4xx(data: bytes) -> int:
        return _crc16.mcrf4xx(data, 0xFFFF)
except ImportError:  # pragma: no cover - fastcrc is a dependency; slow but correct fallback
    from pymavlink.generator.mavcrc import x25crc_slow

    def crc_mcrf4xx(data: bytes) -> int:
        return x25crc_slow(data).crc

BOARD_SYSID = 1
BOARD_COMPID = 1
GCS_SYSID = 255
GCS_COMPID = 190            # MAV_COMP_ID_MISSIONPLANNER: a ground station
STX = 0xFD
IFLAG_SIGNED = 0x01
SIGNING_EPOCH_S = 1420070400  # 2015-01-01T00:00:00Z

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_REQUEST_MESSAGE = 512
MAV_RESULT = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED",
              4: "FAILED", 5: "IN_PROGRESS", 6: "CANCELLED"}
MAV_PARAM_TYPE_REAL32 = 9
_TLOG_TS = struct.Struct(">Q")
CONTROL_TRIES = 3   # a configuration request is sent at most this many times (see _ask)
# A request unanswered CONTROL_TRIES times: the board is gone, or its receive queue is flooded
# (the kernel drops what arrives while it is full, the request with the rest).
UNANSWERED = ": the board is gone or its receive queue is flooded"


def parse_key(hex_key: str) -> bytes:
    try:
        key = bytes.fromhex(hex_key.strip())
    except ValueError as exc:
        raise LinkError(f"--signing-key: not hex: {exc}") from exc
    if len(key) != 32:
        raise LinkError(f"--signing-key: need 32 bytes (64 hex digits), got {len(key)}")
    return key


def signing_now_10us() -> int:
    return int((max(time.time(), SIGNING_EPOCH_S) - SIGNING_EPOCH_S) * 100_000)


def free_udp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def parse_endpoint(ep: str) -> tuple[str, int]:
    rest = ep
    for prefix in ("udp:", "udpout:", "udpin:"):
        if rest.startswith(prefix):
            rest = rest[len(prefix):]
            break
    host, _, port = rest.rpartition(":")
    try:
        p = int(port)
    except ValueError:
        raise LinkError(f"bad endpoint {ep!r}: want udp:HOST:PORT") from None
    if not host or not 0 <= p <= 65535:
        raise LinkError(f"bad endpoint {ep!r}: want udp:HOST:PORT")
    return host, p


class FrameCodec:
    """Packs MAVLink 2 frames for a pymavlink MAVLink object's stream: shares its sequence
    number and its signing state (key, link id, timestamp), so hand-packed and pymavlink-packed
    messages form one stream that the board's replay check accepts."""

    def __init__(self, mav) -> None:
        self.mav = mav
        self._hdr = struct.Struct("<BBBBBBBHB")  # stx len incompat compat seq sys comp msgid

    def pack(self, msgid: int, crc_extra: int, payload: bytes) -> bytes:
        mav = self.mav
        sig = mav.signing
        payload = payload.rstrip(b"\0") or b"\0"  # MAVLink 2 trims trailing zeros
        signed = sig.sign_outgoing and sig.secret_key is not None
        hdr = self._hdr.pack(STX, len(payload), IFLAG_SIGNED if signed else 0, 0, mav.seq,
                             mav.srcSystem, mav.srcComponent, msgid & 0xFFFF, msgid >> 16)
        mav.seq = (mav.seq + 1) % 256
        crc = crc_mcrf4xx(hdr[1:] + payload + bytes((crc_extra,)))
        frame = hdr + payload + struct.pack("<H", crc)
        if not signed:
            return frame
        tail = bytes((sig.link_id,)) + sig.timestamp.to_bytes(6, "little")
        sig.timestamp += 1
        return frame + tail + hashlib.sha256(sig.secret_key + frame + tail).digest()[:6]


def check_frame(frame: bytes, crc_extra: int, key: bytes | None) -> bytes | None:
    """The payload of a MAVLink 2 frame if its CRC (and, with a key, its signature) is good."""
    if len(frame) < 12 or frame[0] != STX:
        return None
    n = frame[1]
    end = 10 + n
    if len(frame) < end + 2:
        return None
    if crc_mcrf4xx(frame[1:end] + bytes((crc_extra,))) != frame[end] | (frame[end + 1] << 8):
        return None
    if key is not None:
        if not frame[2] & IFLAG_SIGNED or len(frame) < end + 2 + 13:
            return None
        tail = frame[end + 2:end + 2 + 7]
        if hashlib.sha256(key + frame[:end + 2] + tail).digest()[:6] != frame[end + 9:end + 15]:
            return None
    return frame[10:end]


class MavlinkUdpLink(BoardLink):
    name = "mavlink-udp"
    seq_modulus = 1 << 32
    log_name = "link.tlog"

    def __init__(self, endpoint: str = "udp:127.0.0.1:0", signing_key: bytes | None = None,
                 log_path: Path | None = None, board_bin: str | Path | None = None) -> None:
        host, port = parse_endpoint(endpoint)
        self.host = host
        self.port = port or free_udp_port(host)
        self.key = signing_key
        self.log_path = log_path
        self.board_bin = board_bin
        self.d = md.load()
        self.mav = self.d.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.mav.robust_parsing = True
        if self.key is not None:
            self.mav.signing.secret_key = self.key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 1
            self.mav.signing.timestamp = signing_now_10us()
        self.codec = FrameCodec(self.mav)
        self.sock: socket.socket | None = None
        self._log = None
        self._inbox: list = []
        self._key_file: str | None = None
        self._table = None
        self.datagrams_rx = 0
        self.datagrams_tx = 0
        self.bad_rx = 0
        d = self.d
        self._id_sample = d.MAVLINK_MSG_ID_AFSMC_STATE_SAMPLE
        self._crc_sample = d.MAVLink_afsmc_state_sample_message.crc_extra
        self._id_sim_time = d.MAVLINK_MSG_ID_AFSMC_SIM_TIME
        self._crc_sim_time = d.MAVLink_afsmc_sim_time_message.crc_extra
        self._id_thrust = d.MAVLINK_MSG_ID_AFSMC_THRUST
        self._crc_thrust = d.MAVLink_afsmc_thrust_message.crc_extra
        # wire order: uint64 time_us, uint32 seq, 5 x int32, uint8 target sys, comp
        self._sample_fmt = struct.Struct("<QIiiiiiBB")
        # uint64 time_us, uint32 seq, int32 thrust, s_q4, d_hat, k, uint32 step, uint8 mode, flags
        self._thrust_fmt = struct.Struct("<QIiiiiIBB")
        self._thrust_len = self._thrust_fmt.size
        self._msgid_thrust_bytes = bytes((self._id_thrust & 0xFF, (self._id_thrust >> 8) & 0xFF,
                                          self._id_thrust >> 16))
        # the dialect's enums (protocol/afsmc_board.xml), not copies of them
        self._modes = {v: as_enum(BoardMode, n) for v, n in md.enum_names(d, "AFSMC_BOARD_MODE").items()}
        self._faults = {v: n.lower() for v, n in md.enum_names(d, "AFSMC_BOARD_FAULT").items()}
        self._refusals = {v: as_enum(ParamStatus, n)
                          for v, n in md.enum_names(d, "AFSMC_PARAM_REFUSAL").items()}
        # sensor mode (issue 11): AFSMC_SENSOR_SAMPLE out, AFSMC_THRUST + AFSMC_ESC back
        self._id_sensor = d.MAVLINK_MSG_ID_AFSMC_SENSOR_SAMPLE
        self._crc_sensor = d.MAVLink_afsmc_sensor_sample_message.crc_extra
        # wire order: uint64 time_us, uint32 seq, d1, d2, 3 x int32, int16 acc_z, uint8 flags, sys, comp
        self._sensor_fmt = struct.Struct("<QIIIiiihBBB")
        self._id_esc = d.MAVLINK_MSG_ID_AFSMC_ESC
        self._crc_esc = d.MAVLink_afsmc_esc_message.crc_extra
        self._esc_fmt = struct.Struct("<QIHB")
        self._msgid_esc_bytes = bytes((self._id_esc & 0xFF, (self._id_esc >> 8) & 0xFF, self._id_esc >> 16))
        self._flag_acc_valid = d.AFSMC_SENSOR_FLAG_ACC_VALID
        self._flag_limited = d.AFSMC_THRUST_FLAG_LIMITED
        self._flag_core_sat = d.AFSMC_THRUST_FLAG_CORE_SAT
        self._flag_stale = d.AFSMC_THRUST_FLAG_SETPOINT_STALE
        self._flag_zero = d.AFSMC_THRUST_FLAG_FORCED_ZERO
        self.last_tries = 0
        self._sample_buf: bytearray | None = None   # pack_sample_words' frame, packed in place
        assert BOARD_SYSID != 0 and BOARD_COMPID != 0

    # ---- command line ----
    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        g = parser.add_argument_group("mavlink-udp transport")
        g.add_argument("--endpoint", default="udp:127.0.0.1:0",
                       help="where the board listens, udp:HOST:PORT (port 0: any free port)")
        g.add_argument("--signing-key", default=None, metavar="HEX",
                       help="32-byte MAVLink 2 signing key (64 hex digits), given to both sides")

    @classmethod
    def from_args(cls, args: argparse.Namespace, log_path: Path | None) -> "MavlinkUdpLink":
        key = getattr(args, "signing_key", None)
        return cls(endpoint=getattr(args, "endpoint", None) or "udp:127.0.0.1:0",
                   signing_key=parse_key(key) if key else None, log_path=log_path,
                   board_bin=getattr(args, "board", None))

    @property
    def endpoint(self) -> str:
        return f"udp:{self.host}:{self.port}"

    def firmware_args(self) -> list[str]:
        spec = self.endpoint
        if self.key is not None:
            if self._key_file is None:
                fd, path = tempfile.mkstemp(prefix="afsmc-mavkey-", text=True)
                os.fchmod(fd, stat.S_IRUSR | stat.S_IWUSR)
                os.write(fd, self.key.hex().encode())
                os.close(fd)
                self._key_file = path
            spec += f",key-file={self._key_file}"
        return ["--mavlink", spec]

    # ---- socket ----
    def open(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        s.bind((self.host, 0))
        s.connect((self.host, self.port))  # only the board's datagrams reach us
        s.settimeout(None)  # blocking; timeouts are the kernel's SO_RCVTIMEO
        self.sock = s
        self._timeout = None
        if self.log_path is not None:
            self._log = open(self.log_path, "wb", buffering=1 << 16)

    def close(self) -> None:
        if self.sock is not None:
            try:
                while True:  # what is already queued still goes into the log
                    self._log_frame(self.sock.recv(4096, socket.MSG_DONTWAIT))
            except OSError:
                pass
            self.sock.close()
            self.sock = None
        if self._log is not None:
            self._log.close()
            self._log = None
        if self._key_file is not None:
            try:
                os.unlink(self._key_file)
            except FileNotFoundError:
                pass
            self._key_file = None

    def _log_frame(self, data: bytes) -> None:
        if self._log is not None:
            self._log.write(_TLOG_TS.pack(time.time_ns() // 1000) + data)

    def send_bytes(self, data: bytes, note: bool = True) -> None:
        """Any datagram, valid or not (the bad-input tests use this)."""
        assert self.sock is not None
        if note and self.key is not None:
            self._note_sent(data)
        try:
            self.sock.send(data)
        except ConnectionRefusedError:  # ICMP from before the board was up: resend once
            self.sock.send(data)
        self.datagrams_tx += 1
        self._log_frame(data)

    def send_msg(self, msg) -> None:
        """A pymavlink message of the dialect, packed (and signed) by pymavlink; the sequence
        number advances as pymavlink's own send() advances it."""
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.send_bytes(data)

    def _settimeout(self, timeout_s: float) -> None:
        """The kernel's receive timeout of the blocking socket (SO_RCVTIMEO), for the lockstep
        exchange: one recv() system call per datagram, no poll() before it. Its resolution
        is the kernel's tick (ms), fine for a reply timeout of seconds."""
        t = max(timeout_s, 1e-3)
        if t != self._timeout:
            sec = int(t)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO,
                                 struct.pack("@ll", sec, int((t - sec) * 1e6) or (0 if sec else 1)))
            self._timeout = t

    def _recv_datagram(self, timeout_s: float) -> bytes | None:
        """One datagram within timeout_s (precise: select, then a non-blocking recv)."""
        assert self.sock is not None
        if not select.select([self.sock], [], [], max(timeout_s, 0.0))[0]:
            return None
        try:
            data = self.sock.recv(4096, socket.MSG_DONTWAIT)
        except BlockingIOError:
            return None
        except ConnectionRefusedError:  # ICMP from before the board was up
            return None
        self.datagrams_rx += 1
        self._log_frame(data)
        return data

    def _decode(self, data: bytes) -> list:
        try:
            msgs = self.mav.parse_buffer(data) or []
        except self.d.MAVError:
            self.bad_rx += 1
            return []
        return [m for m in msgs if m.get_type() != "BAD_DATA"]

    def wait_for(self, types: set[str], timeout_s: float, match=None, keep_others: bool = False):
        """The next message of one of `types` (and match(msg)), or None at the timeout."""
        deadline = time.monotonic() + timeout_s
        kept: list = []
        try:
            while True:
                while self._inbox:
                    m = self._inbox.pop(0)
                    if m.get_type() in types and (match is None or match(m)):
                        return m
                    if keep_others:
                        kept.append(m)
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                data = self._recv_datagram(left)
                if data is not None:
                    self._inbox.extend(self._decode(data))
        finally:
            if kept:
                self._inbox[:0] = kept

    # ---- BoardLink: configuration ----
    def table(self):
        if self._table is None:
            from afsmc import params

            self._table = params.by_name()
        return self._table

    def _info(self, name: str):
        info = self.table().get(name)
        if info is None:
            raise LinkError(f"unknown board parameter {name!r}")
        return info

    @staticmethod
    def _scale(info) -> md.FxScale:
        return md.FxScale(info.scale_mult, info.scale_div, info.exp2)

    def _ask(self, msg, types: set[str], timeout_s: float, match=None):
        """Send a request and wait for its answer; sent again (packed anew) while unanswered,
        at most CONTROL_TRIES times in all, each waiting timeout_s. Every request the board
        takes is idempotent (a parameter write, a read, a status request; ARM answers ACCEPTED
        when already armed), so a resend after a lost answer changes nothing."""
        for tries in range(1, CONTROL_TRIES + 1):
            self.last_tries = tries
            self.send_msg(msg)
            m = self.wait_for(types, timeout_s, keep_others=True, match=match)
            if m is not None:
                return m
        return None

    def _param_value(self, name: str, timeout_s: float, msg=None):
        if msg is None:
            m = self.wait_for({"PARAM_VALUE"}, timeout_s, keep_others=True,
                              match=lambda m: m.param_id == name)
        else:
            m = self._ask(msg, {"PARAM_VALUE"}, timeout_s, match=lambda m: m.param_id == name)
        if m is None:
            raise LinkError(f"no PARAM_VALUE for {name} within {timeout_s:g} s "
                            f"({CONTROL_TRIES} tries){UNANSWERED}")
        return m

    def _raw_of(self, info, value: float) -> int:
        st, raw = md.f32_to_fixed(md.f32_bits(value), self._scale(info))
        if raw is None:
            raise LinkError(f"{info.name}: the board reported a non-finite value")
        return raw

    def param_read(self, name: str, timeout_s: float = 1.0) -> ParamAck:
        info = self._info(name)
        m = self._param_value(name, timeout_s, self.d.MAVLink_param_request_read_message(
            BOARD_SYSID, BOARD_COMPID, name.encode(), -1))
        return ParamAck(name=name, index=int(m.param_index), op="READ", status=ParamStatus.OK,
                        value=self._raw_of(info, m.param_value))

    def param_write(self, name: str, value: int, timeout_s: float = 1.0) -> ParamAck:
        info = self._info(name)
        bits = md.exact_f32_for_raw(int(value), self._scale(info))
        if bits is None:
            raise LinkError(f"{name} = {value} (raw) has no float32 that the board converts back "
                            f"to exactly that word; it cannot be set over MAVLink PARAM_SET")
        self._inbox = [m for m in self._inbox if m.get_type() != "AFSMC_PARAM_REFUSED"]
        m = self._param_value(name, timeout_s, self.d.MAVLink_param_set_message(
            BOARD_SYSID, BOARD_COMPID, name.encode(), md.bits_f32(bits), MAV_PARAM_TYPE_REAL32))
        held = self._raw_of(info, m.param_value)
        status: ParamStatus | str = ParamStatus.OK
        if held != int(value):
            # the refusal's code follows the PARAM_VALUE (AFSMC_PARAM_REFUSAL)
            r = self.wait_for({"AFSMC_PARAM_REFUSED"}, timeout_s, keep_others=True,
                              match=lambda r: r.param_id == name)
            status = (ParamStatus.OUT_OF_RANGE if r is None
                      else self._refusals.get(r.reason, f"?{r.reason}"))
        return ParamAck(name=name, index=int(m.param_index), op="WRITE", status=status, value=held)

    def command_long(self, command: int, *params: float, timeout_s: float = 1.0):
        p = list(params) + [0.0] * (7 - len(params))
        ack = self._ask(self.d.MAVLink_command_long_message(BOARD_SYSID, BOARD_COMPID, command, 0, *p),
                        {"COMMAND_ACK"}, timeout_s, match=lambda a: a.command == command)
        if ack is None:
            raise LinkError(f"no COMMAND_ACK for command {command} within {timeout_s:g} s "
                            f"({CONTROL_TRIES} tries){UNANSWERED}")
        return ack

    def command(self, command: str, timeout_s: float = 1.0) -> CommandAck:
        if command in ("ARM", "DISARM"):
            ack = self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if command == "ARM" else 0.0,
                                    timeout_s=timeout_s)
            result = {0: CommandResult.OK, 2: CommandResult.REFUSED_CONFIG}.get(
                ack.result, MAV_RESULT.get(ack.result, "?"))
            if result == CommandResult.OK and ack.result_param2 == self.d.AFSMC_CMD_DETAIL_ALREADY:
                # ARM while armed; after a resend, the first ARM did it and its answer was lost
                result = CommandResult.OK if self.last_tries > 1 else CommandResult.ALREADY
            mode = self.report(timeout_s).mode
            return CommandAck(command=command, result=result, mode=mode,
                              detail=int(ack.result_param2))
        if command == "CLEAR_COUNTERS":
            ack = self.command_long(self.d.MAV_CMD_AFSMC_CLEAR_COUNTERS, timeout_s=timeout_s)
            return CommandAck(command=command, result=CommandResult.OK if ack.result == 0 else CommandResult.UNKNOWN_CMD,
                              mode="?")
        if command == "STATUS_REQUEST":
            r = self.report(timeout_s)
            return CommandAck(command=command, result=CommandResult.OK, mode=r.mode)
        return CommandAck(command=command, result=CommandResult.UNKNOWN_CMD, mode="?")

    def request_message(self, msg_id: int, type_name: str, timeout_s: float = 1.0):
        self.command_long(MAV_CMD_REQUEST_MESSAGE, float(msg_id), timeout_s=timeout_s)
        m = self.wait_for({type_name}, timeout_s, keep_others=True)
        if m is None:
            raise LinkError(f"no {type_name} within {timeout_s:g} s")
        return m

    def link_status(self, timeout_s: float = 1.0) -> dict[str, int]:
        self._inbox = [m for m in self._inbox if m.get_type() != "AFSMC_LINK_STATUS"]
        m = self.request_message(self.d.MAVLINK_MSG_ID_AFSMC_LINK_STATUS, "AFSMC_LINK_STATUS",
                                 timeout_s)
        return {k: int(v) for k, v in m.to_dict().items() if k != "mavpackettype"}

    def report(self, timeout_s: float = 1.0) -> BoardReport:
        self._inbox = [m for m in self._inbox if m.get_type() != "AFSMC_BOARD_STATUS"]
        st = self.request_message(self.d.MAVLINK_MSG_ID_AFSMC_BOARD_STATUS, "AFSMC_BOARD_STATUS",
                                  timeout_s)
        d = st.to_dict()
        counters = {k: int(d[k]) for k in (
            "drop_unknown_id", "drop_bad_length", "drop_out_of_range", "drop_stale_seq",
            "drop_repeated_seq", "drop_unpaired", "drop_rx_overflow", "param_rejected",
            "cmd_rejected", "watchdog_trips", "setpoint_stale", "tx_failed", "rx_ok", "steps",
            "limit_events", "sat_events", "baro_rejected", "baro_stuck", "baro_implausible",
            "sensor_lost")}
        link = self.link_status(timeout_s)
        counters.update({f"link_{k}": v for k, v in link.items()})
        f = int(d["faults"])
        faults = {name: bool(f & bit) for bit, name in self._faults.items()}
        mode = self._modes.get(d["mode"], f"?{d['mode']}")
        return BoardReport(mode=mode, faults=faults, counters=counters,
                           timing={"jitter_max_s": d["jitter_max_us"] * 1e-6,
                                   "jitter_mean_s": d["jitter_mean_us"] * 1e-6,
                                   "exec_max_s": d["exec_max_us"] * 1e-6,
                                   "overruns": int(d["overruns"])},
                           board_time_s=d["board_time_us"] * 1e-6)

    ready_poll_s = 0.3

    @property
    def where(self) -> str:
        return self.endpoint

    # ---- BoardLink: the control stream (hot path) ----
    def encode_sample(self, sample: Sample) -> bytes:
        r = sample.raw
        sn = sample.sensor
        if sn is not None:
            payload = self._sensor_fmt.pack(
                sample.time_us & 0xFFFFFFFFFFFFFFFF, sample.seq & 0xFFFFFFFF, sn.d1, sn.d2,
                r.z_d_um, r.z_d_dot_um_s, r.z_d_ddot_um_s2, 0 if sn.acc_raw is None else sn.acc_raw,
                0 if sn.acc_raw is None else self._flag_acc_valid, BOARD_SYSID, BOARD_COMPID)
            return self.codec.pack(self._id_sensor, self._crc_sensor, payload)
        payload = self._sample_fmt.pack(sample.time_us & 0xFFFFFFFFFFFFFFFF, sample.seq & 0xFFFFFFFF,
                                        r.depth_um, r.velocity_um_s, r.z_d_um, r.z_d_dot_um_s,
                                        r.z_d_ddot_um_s2, BOARD_SYSID, BOARD_COMPID)
        return self.codec.pack(self._id_sample, self._crc_sample, payload)

    def send_sample(self, sample: Sample) -> None:
        self.send_bytes(self.encode_sample(sample))

    def _thrust_fields(self, data: bytes) -> tuple | None:
        """The fields of a good AFSMC_THRUST datagram (time_us, seq, thrust, s_q4, d_hat, k,
        step, mode, flags), its trimmed payload padded back; None otherwise (a bad CRC or
        signature counted in bad_rx). Both decoders' one check (subclasses time those)."""
        if len(data) < 12 or data[7:10] != self._msgid_thrust_bytes:
            return None
        payload = check_frame(data, self._crc_thrust, self.key)
        if payload is None:
            self.bad_rx += 1
            return None
        if len(payload) < self._thrust_len:
            payload = payload + bytes(self._thrust_len - len(payload))
        return self._thrust_fmt.unpack_from(payload)

    def decode_thrust(self, data: bytes) -> StepReply | None:
        f = self._thrust_fields(data)
        if f is None:
            return None
        (_t, seq, thrust, s_q4, d_hat, k, step, mode, flags) = f
        return StepReply(seq, thrust, self._modes.get(mode) or f"?{mode}",
                         bool(flags & self._flag_limited), bool(flags & self._flag_core_sat),
                         bool(flags & self._flag_stale), bool(flags & self._flag_zero), step,
                         s_q4, d_hat, k)

    def decode_esc(self, data: bytes) -> tuple[int, int] | None:
        """(seq, esc_us) of an AFSMC_ESC datagram, else None."""
        if len(data) < 12 or data[7:10] != self._msgid_esc_bytes:
            return None
        payload = check_frame(data, self._crc_esc, self.key)
        if payload is None:
            self.bad_rx += 1
            return None
        payload = payload + bytes(max(0, self._esc_fmt.size - len(payload)))
        _t, seq, esc, _flags = self._esc_fmt.unpack_from(payload)
        return seq, esc

    def _send_sample_frame(self, sample: Sample) -> None:
        frame = self.encode_sample(sample)  # packed anew: a resend needs a newer signature
        try:
            self.sock.send(frame)
        except ConnectionRefusedError:
            self.sock.send(frame)
        self.datagrams_tx += 1
        if self._log is not None:
            self._log.write(_TLOG_TS.pack(time.time_ns() // 1000) + frame)

    def exchange(self, sample: Sample, timeout_s: float) -> StepReply:
        """Lockstep hot path: one AFSMC_STATE_SAMPLE out, the AFSMC_THRUST echoing its seq
        back; other datagrams (heartbeat, status, telemetry) only go into link.tlog. A sample
        whose reply does not come within RESEND_INTERVAL_S is sent again (the same seq and
        words, a new signature), at most resend_tries(timeout_s) times in timeout_s."""
        assert self.sock is not None
        self._send_sample_frame(sample)
        want = sample.seq & 0xFFFFFFFF
        tid = self._msgid_thrust_bytes
        eid = self._msgid_esc_bytes
        got: StepReply | None = None

        def accept(data: bytes) -> StepReply | None:
            nonlocal got
            if data[7:10] == tid:
                reply = self.decode_thrust(data)
                if reply is not None and reply.seq == want:
                    if sample.sensor is None:
                        return reply
                    got = reply      # the sensor mode's AFSMC_ESC follows it
            elif got is not None and data[7:10] == eid:
                e = self.decode_esc(data)
                if e is not None and e[0] == want:
                    return replace(got, esc_us=e[1])
            return None

        return self._await_reply(accept, lambda: sample, timeout_s)

    def _await_reply(self, accept, sample_of, timeout_s: float):
        """The receive-and-resend loop of both lockstep exchanges, after the sample's first
        send: every datagram goes into link.tlog; accept(datagram) gives the answer or None.
        Silence for one interval, or one interval of datagrams that are no answer (telemetry,
        heartbeats, old replies: the board is alive), sends sample_of() again, at most
        resend_tries(timeout_s) times in all; then no_reply_error."""
        sock = self.sock
        log = self._log
        tries = resend_tries(timeout_s)
        interval = timeout_s / tries
        if interval != self._timeout:
            self._settimeout(interval)  # constant: no system call per step after the first
        sent = 1
        deadline = None
        while True:
            try:
                data = sock.recv(4096)
            except (socket.timeout, BlockingIOError):
                data = None
            except ConnectionRefusedError:
                data = b""
            if data:
                self.datagrams_rx += 1
                if log is not None:
                    log.write(_TLOG_TS.pack(time.time_ns() // 1000) + data)
                answer = accept(data)
                if answer is not None:
                    return answer
            if data is None or (deadline is not None and time.monotonic() > deadline):
                if sent >= tries:
                    raise self.no_reply_error(sample_of(), timeout_s, tries)
                self._send_sample_frame(sample_of())
                sent += 1
                deadline = time.monotonic() + interval
            elif deadline is None:
                deadline = time.monotonic() + interval

    # ---- the lockstep hot path without per-step objects (LinkController.step_values) ----
    # A subclass whose overrides of the exchange's steps keep exchange_words equivalent (the
    # bench's timers) says so here; any other override (the PIL's TCP link, a test's lossy
    # link) turns the hot path off, so that its own exchange() runs.
    words_path_ok = False
    _WORDS_PATH_STEPS = ("exchange", "_send_sample_frame", "encode_sample", "decode_thrust")

    def lockstep_words_path(self):
        """exchange_words, or None where a subclass overrides a step of exchange()."""
        cls = type(self)
        if not cls.__dict__.get("words_path_ok", False):
            for name in self._WORDS_PATH_STEPS:
                if getattr(cls, name) is not getattr(MavlinkUdpLink, name):
                    return None
        return self.exchange_words

    def pack_sample_words(self, seq: int, time_us: int, words: tuple) -> bytes:
        """encode_sample() of a state-mode Sample(seq, time_us, RawInput(*words)): the same
        bytes (tests/test_sil_hot_path.py). Unsigned, the frame is packed in place into one
        preallocated buffer (its payload ends in the target ids, BOARD_SYSID and BOARD_COMPID,
        never zero, so MAVLink 2's trimming of trailing zeros never applies); signed, by
        FrameCodec.pack."""
        mav = self.mav
        sig = mav.signing
        if sig.sign_outgoing and sig.secret_key is not None:
            return self.codec.pack(self._id_sample, self._crc_sample, self._sample_fmt.pack(
                time_us & 0xFFFFFFFFFFFFFFFF, seq & 0xFFFFFFFF, *words, BOARD_SYSID, BOARD_COMPID))
        buf = self._sample_buf
        if buf is None:
            n = self._sample_fmt.size
            buf = self._sample_buf = bytearray(10 + n + 2)
            self.codec._hdr.pack_into(buf, 0, STX, n, 0, 0, 0, mav.srcSystem, mav.srcComponent,
                                      self._id_sample & 0xFFFF, self._id_sample >> 16)
            self._sample_view = memoryview(buf)[1:10 + n + 1]
        end = len(buf) - 2
        buf[4] = mav.seq
        mav.seq = (mav.seq + 1) % 256
        self._sample_fmt.pack_into(buf, 10, time_us & 0xFFFFFFFFFFFFFFFF, seq & 0xFFFFFFFF, *words,
                                   BOARD_SYSID, BOARD_COMPID)
        buf[end] = self._crc_sample           # the CRC runs over header, payload, crc_extra
        crc = crc_mcrf4xx(self._sample_view)
        buf[end] = crc & 0xFF
        buf[end + 1] = crc >> 8
        return bytes(buf)

    def unpack_thrust(self, data: bytes) -> tuple | None:
        """decode_thrust()'s checks, the fields as a tuple: (time_us, seq, thrust, s_q4, d_hat,
        k, step, mode, flags); None if it is not a good AFSMC_THRUST."""
        return self._thrust_fields(data)

    def exchange_words(self, seq: int, time_us: int, words: tuple,
                       timeout_s: float) -> tuple:
        """exchange() of a state-mode sample given as its five words: the same datagrams, the
        same resends and the same log, with no Sample or StepReply object. Returns (thrust,
        mode, setpoint_stale, s_q4, d_hat, k) of the AFSMC_THRUST echoing seq."""
        sock = self.sock
        assert sock is not None
        frame = self.pack_sample_words(seq, time_us, words)
        try:
            sock.send(frame)
        except ConnectionRefusedError:
            sock.send(frame)
        self.datagrams_tx += 1
        if self._log is not None:
            self._log.write(_TLOG_TS.pack(time.time_ns() // 1000) + frame)
        want = seq & 0xFFFFFFFF
        tid = self._msgid_thrust_bytes

        def accept(data: bytes) -> tuple | None:
            if data[7:10] == tid:
                f = self.unpack_thrust(data)
                if f is not None and f[1] == want:
                    mode = f[7]
                    return (f[2], self._modes.get(mode) or f"?{mode}",
                            bool(f[8] & self._flag_stale), f[3], f[4], f[5])
            return None

        return self._await_reply(accept, lambda: Sample(seq, time_us, RawInput(*words)), timeout_s)

    # ---- the lockstep exchange in C, a stepper of the closed loop's kernel (issue 15) ----
    def lockstep_c_stepper(self, controller) -> "MavlinkCStepper | None":
        """exchange_words in C (transport/mavlink_kernel.c) for afsmc.loop_kernel: the same
        datagrams, resends and log. None (the Python path) for a signed link, a subclass
        without the words path, or the kernel not built or not chosen."""
        from afsmc import loop_kernel

        if self.key is not None or self.sock is None or self.lockstep_words_path() is None:
            return None
        lib = loop_kernel.load()
        if lib is None:
            return None
        return MavlinkCStepper(self, controller, lib)

    # ---- the fault injector's access to the wire (afsmc.transport.faults) ----
    _board_ts = -1   # signing: the newest timestamp the board has accepted (as modelled)

    @staticmethod
    def _signing_ts(frame: bytes) -> int | None:
        """The signature's timestamp of a signed MAVLink 2 frame, else None."""
        if len(frame) < 12 or frame[0] != STX or not frame[2] & IFLAG_SIGNED:
            return None
        off = 10 + frame[1] + 2 + 1
        if len(frame) < off + 6 + 6:
            return None
        return int.from_bytes(frame[off:off + 6], "little")

    def _note_sent(self, frame: bytes) -> bool:
        """Signing: would the board take this intact frame (its timestamp newer than the
        last it took)? Keeps the model of the board's replay check up to date."""
        if self.key is None:
            return True
        ts = self._signing_ts(frame)
        if ts is None or ts <= self._board_ts:
            return False
        self._board_ts = ts
        return True

    _fault_sensor = False   # the sensor mode's samples were packed: replies carry an ESC

    def fault_pack(self, sample: Sample) -> list:
        if sample.sensor is not None:
            self._fault_sensor = True
        return [self.encode_sample(sample)]

    def fault_part_bits(self, part) -> int:
        return 8 * len(part)

    @staticmethod
    def _flip(data: bytes, bits: list[int]) -> bytes:
        b = bytearray(data)
        for i in bits:
            b[i // 8] ^= 1 << (i % 8)
        return bytes(b)

    def fault_send(self, parts: list, sim_time_us: int) -> list[bool]:
        payload = struct.pack("<QBB", sim_time_us & 0xFFFFFFFFFFFFFFFF, BOARD_SYSID, BOARD_COMPID)
        self.send_bytes(self.codec.pack(self._id_sim_time, self._crc_sim_time, payload))
        out = []
        for frame, bits in parts:
            if bits is not None:
                self.send_bytes(self._flip(frame, bits), note=False)
                out.append(False)
                continue
            ok = self._note_sent(frame)
            self.send_bytes(frame, note=False)
            out.append(ok)
        return out

    def fault_recv(self, timeout_s: float):
        """(AFSMC_THRUST, its datagram); in the sensor mode with the pulse of the AFSMC_ESC
        that the board sends right after it (one reply: a fault decides for both)."""
        got = self._recv_thrust(timeout_s)
        if got is None or not self._fault_sensor:
            return got
        reply, data = got
        deadline = time.monotonic() + timeout_s
        while True:
            d = self._recv_datagram(deadline - time.monotonic())
            if d is None:
                return reply, data  # no ESC: the injector names the step
            e = self.decode_esc(d)
            if e is not None and e[0] == reply.seq:
                return replace(reply, esc_us=e[1]), data
            if time.monotonic() >= deadline:
                return reply, data

    def fault_corrupt_reply(self, raw, bits: list[int]) -> bool:
        return self.decode_thrust(self._flip(raw, bits)) is None

    def recv_reply(self, timeout_s: float) -> StepReply | None:
        got = self._recv_thrust(timeout_s)
        return None if got is None else got[0]

    def _recv_thrust(self, timeout_s: float) -> tuple[StepReply, bytes] | None:
        """The next AFSMC_THRUST within timeout_s, with its datagram."""
        deadline = time.monotonic() + timeout_s
        while True:
            data = self._recv_datagram(deadline - time.monotonic())
            if data is None:
                return None
            reply = self.decode_thrust(data)
            if reply is not None:
                return reply, data
            # heartbeat, status, telemetry: in link.tlog, not decoded on the hot path
            if time.monotonic() >= deadline:
                return None


_i32, _i64, _u8, _u32, _d = (ctypes.c_int32, ctypes.c_int64, ctypes.c_uint8, ctypes.c_uint32,
                             ctypes.c_double)
MK_NAN, MK_NO_REPLY, MK_OS = 10, 11, 12


class _MkCtx(ctypes.Structure):
    """transport/mavlink_kernel.c's mk_ctx."""
    _fields_ = [("fd", _i32), ("log_fd", _i32), ("tries", _i32), ("interval_s", _d),
                ("src_sys", _u8), ("src_comp", _u8), ("tgt_sys", _u8), ("tgt_comp", _u8),
                ("msgid_sample", _u32), ("msgid_thrust", _u32),
                ("crc_sample", _u8), ("crc_thrust", _u8), ("flag_stale", _u8), ("pad0", _u8),
                ("seq", _i64), ("mav_seq", _i64), ("tx", _i64), ("rx", _i64), ("bad_rx", _i64),
                ("stale_setpoints", _i64), ("resends", _i64),
                ("last_mode", _i32), ("tel_s", _i32), ("tel_d", _i32), ("tel_k", _i32),
                ("err", _i32), ("pad1", _i32),
                ("t_pack", _d), ("t_send", _d), ("t_wait", _d), ("t_unpack", _d),
                ("log_len", _u32), ("pad2", _u32),
                ("spin_us", _u32), ("spin_skip", _u32),              # lockstep_spin_t
                ("spin_backoff", _u32), ("spin_pad", _u32),
                ("spin_caught", ctypes.c_uint64), ("spin_ran_out", ctypes.c_uint64),
                ("frame", _u8 * (10 + 34 + 2)), ("rx_buf", _u8 * 4096), ("log_buf", _u8 * 65536)]


class MavlinkCStepper:
    """MavlinkUdpLink.exchange_words and LinkController.step_values' bookkeeping in C for one
    run of afsmc.loop_kernel: begin() hands the stream's state (seq, MAVLink sequence number,
    the log's file) to the C context, end() takes it back; `timings` the C side's split of a
    step (seconds, summed: pack, send, wait for the reply, unpack)."""

    def __init__(self, link: MavlinkUdpLink, controller, lib) -> None:
        self.link = link
        self.controller = controller
        self.lib = lib
        from afsmc import loop_kernel

        loop_kernel.check_mirror(lib.mk_sizeof_ctx(), _MkCtx, lib._name)
        self.fn = ctypes.cast(lib.mk_step, ctypes.c_void_p).value
        c = self._c = _MkCtx()
        self.ctx = ctypes.addressof(c)
        c.fd = link.sock.fileno()
        c.log_fd = -1
        timeout = controller.reply_timeout_s
        c.tries = resend_tries(timeout)
        c.interval_s = timeout / c.tries
        c.src_sys, c.src_comp = link.mav.srcSystem, link.mav.srcComponent
        c.tgt_sys, c.tgt_comp = BOARD_SYSID, BOARD_COMPID
        c.msgid_sample, c.msgid_thrust = link._id_sample, link._id_thrust
        c.crc_sample, c.crc_thrust = link._crc_sample, link._crc_thrust
        c.flag_stale = link._flag_stale
        c.spin_us = link.lockstep_spin_us   # the reply wait's busy-poll (start_board sets it)
        self.timings: dict[str, float] = {}

    def begin(self) -> None:
        link, c = self.link, self._c
        if c.interval_s != link._timeout:
            link._settimeout(c.interval_s)   # as _await_reply sets it
        if link._log is not None:
            link._log.flush()                # the C side writes the log's file from here on
            c.log_fd = link._log.fileno()
        c.seq = self.controller.seq
        c.mav_seq = link.mav.seq
        self._counts = (c.tx, c.rx, c.bad_rx, c.stale_setpoints)

    def end(self) -> None:
        link, c, ctl = self.link, self._c, self.controller
        if c.log_fd >= 0:
            self.lib.mk_flush_log(self.ctx)
        tx, rx, bad, stale = self._counts
        link.datagrams_tx += c.tx - tx
        link.datagrams_rx += c.rx - rx
        link.bad_rx += c.bad_rx - bad
        ctl.stale_setpoints += c.stale_setpoints - stale
        link.mav.seq = c.mav_seq
        if c.seq != ctl.seq:
            ctl.seq = c.seq
            ctl.last_mode = link._modes.get(c.last_mode) or f"?{c.last_mode}"
            ctl._tel = (c.tel_s, c.tel_d, c.tel_k)
        self.timings = {"pack": c.t_pack, "send": c.t_send, "wait": c.t_wait,
                        "unpack": c.t_unpack, "resends": c.resends,
                        "spin_caught": c.spin_caught, "spin_ran_out": c.spin_ran_out}
        if c.spin_us > 0:
            link.lockstep_spin_counts = {"caught": c.spin_caught, "ran_out": c.spin_ran_out}

    def raise_error(self, code: int, t_s: float, *values: float) -> None:
        """The error the Python path raises for the step that failed."""
        from afsmc.firmware import convert

        if code == MK_NAN:
            raise ValueError("cannot quantise NaN")
        if code == MK_OS:
            err = self._c.err
            raise OSError(err, os.strerror(err))
        words = tuple(convert.quantise_um(x) for x in values)
        sample = Sample(self.controller.seq, convert.round_half_away(t_s * 1e6), RawInput(*words))
        raise self.link.no_reply_error(sample, self.controller.reply_timeout_s, self._c.tries)
