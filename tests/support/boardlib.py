"""ctypes binding of the board layer (build/host/libthruster_board.so): the same C code the
board process and an MCU run, in process, with no bus. Used by the host tests (pack/unpack
against cantools, modes, parameters, watchdog, drop counters) and usable as a reference.

    board = InProcessBoard(lockstep=True)
    frames = board.rx(0x100, payload)      # -> the frames the board sent in answer
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from pathlib import Path

from afsmc import paths
from afsmc.errors import UserError

u8, u16, u32, i32, cbool = (ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32, ctypes.c_int32,
                            ctypes.c_bool)


class CanFrame(ctypes.Structure):
    _fields_ = [("id", u32), ("len", u8), ("extended", cbool), ("remote", cbool),
                ("error", cbool), ("data", u8 * 8)]


class TbState(ctypes.Structure):
    _fields_ = [("depth_um", i32), ("velocity_um_s", i32), ("seq", u8)]


class TbSetpointPos(ctypes.Structure):
    _fields_ = [("z_d_um", i32), ("z_d_dot_um_s", i32), ("seq", u8)]


class TbSetpointAcc(ctypes.Structure):
    _fields_ = [("z_d_ddot_um_s2", i32), ("seq", u8), ("time_us", u32)]


class TbParamWrite(ctypes.Structure):
    _fields_ = [("index", u8), ("value", i32)]


class TbThrust(ctypes.Structure):
    _fields_ = [("thrust_uN", i32), ("seq", u8), ("mode", u8), ("limited", cbool),
                ("core_sat", cbool), ("setpoint_stale", cbool), ("forced_zero", cbool),
                ("step", u16)]


class TbTelemA(ctypes.Structure):
    _fields_ = [("s_q4", i32), ("d_hat_uN", i32)]


class TbTelemB(ctypes.Structure):
    _fields_ = [("k_uN", i32), ("sat_events", u16), ("limit_events", u16)]


class TbParamAck(ctypes.Structure):
    _fields_ = [("index", u8), ("op", u8), ("status", u8), ("value", i32)]


class TbCmdAck(ctypes.Structure):
    _fields_ = [("cmd", u8), ("result", u8), ("mode", u8), ("detail", u8)]


class TbStatus(ctypes.Structure):
    _fields_ = [("mode", u8), ("fault_watchdog", cbool), ("fault_config", cbool),
                ("fault_tx", cbool), ("fault_rx_overflow", cbool), ("clock_sim", cbool),
                ("proto_version", u8), ("last_seq", u8), ("board_time_us", u32),
                ("fault_bus_off", cbool), ("fault_sensor", cbool)]


class TbCounters(ctypes.Structure):
    _fields_ = [("v", u16 * 4)]


class TbTiming(ctypes.Structure):
    _fields_ = [("jitter_max_us", u16), ("jitter_mean_us", u16), ("exec_max_us", u16),
                ("overruns", u16)]


class BoardSample(ctypes.Structure):
    """board_sample_t (board.h)."""
    _fields_ = [("seq", u32), ("depth_um", i32), ("velocity_um_s", i32)]


class BoardSetpoint(ctypes.Structure):
    """board_setpoint_t (board.h)."""
    _fields_ = [("seq", u32), ("z_d_um", i32), ("z_d_dot_um_s", i32), ("z_d_ddot_um_s2", i32),
                ("time_us", u32)]


class BoardOutput(ctypes.Structure):
    """board_output_t (board.h), checked against board_output_sizeof() at load."""
    _fields_ = [("thrust_uN", i32), ("seq", u32), ("mode", u8), ("limited", cbool),
                ("core_sat", cbool), ("setpoint_stale", cbool), ("forced_zero", cbool),
                ("step", u32), ("s_q4", i32), ("d_hat_uN", i32), ("k_uN", i32),
                ("publish_telemetry", cbool), ("sensor_mode", cbool), ("esc_us", u16),
                ("esc_saturated", cbool), ("baro_used", cbool), ("depth_est_um", i32),
                ("velocity_est_um_s", i32)]


SEND_FN = ctypes.CFUNCTYPE(cbool, ctypes.c_void_p, ctypes.POINTER(CanFrame))

# name -> (struct, has unpack, has pack)
MESSAGES = {
    "STATE": (TbState, True), "SETPOINT_POS": (TbSetpointPos, True),
    "SETPOINT_ACC": (TbSetpointAcc, True), "PARAM_WRITE": (TbParamWrite, True),
    "THRUST": (TbThrust, True), "TELEM_A": (TbTelemA, False), "TELEM_B": (TbTelemB, False),
    "PARAM_ACK": (TbParamAck, False), "CMD_ACK": (TbCmdAck, False), "STATUS": (TbStatus, False),
    "COUNTERS_A": (TbCounters, False), "TIMING": (TbTiming, False),
}
C_NAMES = {"STATE": "state", "SETPOINT_POS": "setpoint_pos", "SETPOINT_ACC": "setpoint_acc",
           "PARAM_WRITE": "param_write", "THRUST": "thrust", "TELEM_A": "telem_a",
           "TELEM_B": "telem_b", "PARAM_ACK": "param_ack", "CMD_ACK": "cmd_ack",
           "STATUS": "status", "COUNTERS_A": "counters", "TIMING": "timing"}


def load(path: Path | None = None) -> ctypes.CDLL:
    chosen = path or os.environ.get("AFSMC_BOARD_LIB")
    p = Path(chosen) if chosen else paths.require(paths.BOARD_LIB, "board")
    if not p.exists():
        raise UserError(f"{p} not built: run `make board`")
    lib = ctypes.CDLL(str(p))
    lib.board_sizeof.restype = u32
    lib.board_can_sizeof.restype = u32
    lib.board_can_frame_sizeof.restype = u32
    lib.board_output_sizeof.restype = u32
    if lib.board_can_frame_sizeof() != ctypes.sizeof(CanFrame):
        raise UserError("board_can_frame_t mirror does not match the library")
    if lib.board_output_sizeof() != ctypes.sizeof(BoardOutput):
        raise UserError("board_output_t mirror does not match the library")
    lib.board_step.argtypes = [ctypes.c_void_p, ctypes.POINTER(BoardOutput)]
    lib.board_param_find.argtypes = [ctypes.c_char_p, u32]
    lib.board_param_find.restype = i32
    lib.board_init.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint]
    lib.board_can_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p, cbool, SEND_FN, ctypes.c_void_p]
    lib.board_can_rx.argtypes = [ctypes.c_void_p, ctypes.POINTER(CanFrame)]
    lib.board_can_step.argtypes = [ctypes.c_void_p]
    lib.board_tick.argtypes = [ctypes.c_void_p, u32]
    for name, (st, has_unpack) in MESSAGES.items():
        c = C_NAMES[name]
        f = getattr(lib, f"tb_pack_{c}")
        f.argtypes = [ctypes.POINTER(st), ctypes.POINTER(u8)]
        f.restype = u8
        if has_unpack:
            g = getattr(lib, f"tb_unpack_{c}")
            g.argtypes = [ctypes.POINTER(u8), u8, ctypes.POINTER(st)]
            g.restype = ctypes.c_int
    return lib


def pack(lib: ctypes.CDLL, name: str, **values) -> bytes:
    st = MESSAGES[name][0](**values)
    buf = (u8 * 8)()
    n = getattr(lib, f"tb_pack_{C_NAMES[name]}")(ctypes.byref(st), buf)
    return bytes(buf[:n])


UNPACK_STATUS = {0: "OK", 1: "BAD_LENGTH", 2: "OUT_OF_RANGE"}


def unpack(lib: ctypes.CDLL, name: str, data: bytes) -> tuple[str, dict | None]:
    st = MESSAGES[name][0]()
    buf = (u8 * 8)(*data[:8])
    rc = getattr(lib, f"tb_unpack_{C_NAMES[name]}")(buf, len(data), ctypes.byref(st))
    if rc != 0:
        return UNPACK_STATUS[rc], None
    return "OK", {f: (list(getattr(st, f)) if f == "v" else getattr(st, f)) for f, _ in st._fields_}


@dataclass(frozen=True)
class Frame:
    id: int
    data: bytes


class InProcessBoard:
    """One board_t + board_can_t driven by frames, answers collected in order."""

    CLOCK_SIM, CLOCK_LOCAL = 0, 1

    def __init__(self, lockstep: bool = True, lib: ctypes.CDLL | None = None) -> None:
        self.lib = lib or load()
        self._board = ctypes.create_string_buffer(self.lib.board_sizeof())
        self._can = ctypes.create_string_buffer(self.lib.board_can_sizeof())
        self.sent: list[Frame] = []
        self._cb = SEND_FN(self._on_send)
        self.lib.board_init(self._board, self.CLOCK_SIM if lockstep else self.CLOCK_LOCAL, 8)
        self.lib.board_can_init(self._can, self._board, lockstep, self._cb, None)

    def _on_send(self, ctx, frame_p) -> bool:
        f = frame_p.contents
        self.sent.append(Frame(int(f.id), bytes(f.data[:f.len])))
        return True

    def rx(self, frame_id: int, data: bytes, extended: bool = False, remote: bool = False,
           length: int | None = None) -> list[Frame]:
        f = CanFrame(id=frame_id, len=len(data) if length is None else length, extended=extended,
                     remote=remote, error=False)
        for i, b in enumerate(data[:8]):
            f.data[i] = b
        start = len(self.sent)
        self.lib.board_can_rx(self._can, ctypes.byref(f))
        return self.sent[start:]

    def rx_error(self, classes: int) -> list[Frame]:
        """An error frame (CAN_ERR_FLAG | classes), as the bus controller reports one."""
        f = CanFrame(id=classes, len=8, extended=False, remote=False, error=True)
        start = len(self.sent)
        self.lib.board_can_rx(self._can, ctypes.byref(f))
        return self.sent[start:]

    def tick(self, now_us: int) -> None:
        self.lib.board_tick(self._board, now_us % (1 << 32))

    def step(self) -> list[Frame]:
        start = len(self.sent)
        self.lib.board_can_step(self._can)
        return self.sent[start:]
