"""ctypes binding to the firmware core built for the host: build/host/libafsmc.so.

The struct mirrors below must match firmware/include/afsmc/afsmc.h; `load()` checks every
size against the library's own sizeof helpers and refuses a mismatch."""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

from afsmc import paths
from afsmc.errors import UserError

NSETS = 7
ONE_Q30 = 1 << 30
SMOOTHING_SAT = 0
SMOOTHING_TANH = 1

LIB_TARGET = "build/host/libafsmc.so"

SAT_NAMES = ("ztilde", "ztilde_dot", "s", "a_r", "drag", "K", "dhat_adapt", "thrust")

STATUS = {
    0: ("AFSMC_OK", "ok"),
    1: ("AFSMC_ERR_NULL", "a NULL pointer"),
    2: ("AFSMC_ERR_MASS", "mass_hat must be > 0"),
    3: ("AFSMC_ERR_DRAG_HAT", "drag_hat must be >= 0"),
    4: ("AFSMC_ERR_MU", "mu must be >= 1"),
    5: ("AFSMC_ERR_DRAG_BOUND", "drag_bound (varsigma) must be >= 0"),
    6: ("AFSMC_ERR_DELTA", "delta must be >= 0"),
    7: ("AFSMC_ERR_LAMBDA", "lambda must be > 0"),
    8: ("AFSMC_ERR_ETA", "eta must be >= 0"),
    9: ("AFSMC_ERR_PHI", "phi must be > 0"),
    10: ("AFSMC_ERR_GAMMA", "gamma must be >= 0"),
    11: ("AFSMC_ERR_PERIOD", "control period must be 1..1000000 us"),
    12: ("AFSMC_ERR_CENTRES", "centres must be strictly increasing"),
    13: ("AFSMC_ERR_THRUST_LIMIT", "thrust limit must be > 0"),
    14: ("AFSMC_ERR_SMOOTHING", "only sat smoothing is supported by the firmware (tanh is not)"),
    15: ("AFSMC_ERR_RANGE", "a derived constant does not fit its fixed-point format"),
}

i32, u32, i64, u8 = ctypes.c_int32, ctypes.c_uint32, ctypes.c_int64, ctypes.c_uint8


class Params(ctypes.Structure):
    _fields_ = [("mass_hat_q16", i32), ("drag_hat_q36", i32), ("mu_q16", i32),
                ("drag_bound_q36", i32), ("delta_uN", i32), ("lambda_q24", i32),
                ("eta_q4", i32), ("phi_q4", i32), ("gamma_q16", i32), ("period_us", u32),
                ("centres_q4", i32 * NSETS), ("thrust_limit_uN", i32), ("smoothing", u32)]


class Ratio(ctypes.Structure):
    _fields_ = [("inv", u32), ("sh", u32), ("k", u32)]


class Cell(ctypes.Structure):
    _fields_ = [("lo_q8", i32), ("width_q8", u32), ("inv", u32), ("k", u32)]


class Config(ctypes.Structure):
    _fields_ = [("lambda_q24", i32), ("one_q24", i32), ("one_q16", i32),
                ("mass_hat_q16", i32), ("neg_m_lambda_q16", i32),
                ("m_mu1_q16", i32), ("neg_m_mu1_lambda_q16", i32), ("drag_hat_q36", u32),
                ("drag_bound_q36", u32), ("thrust_limit_uN", i32), ("k0r_f16", i64),
                ("thrust_hi_f30", i64), ("thrust_lo_f30", i64),
                ("gdt_q24", i32), ("phi_q8", u32), ("phi", Ratio),
                ("centres_q8", i32 * NSETS), ("cell", Cell * (NSETS - 1)),
                ("drag_free_av_um_s", u32),
                ("drag_hat_pos_av_um_s", u32), ("drag_hat_neg_av_um_s", u32),
                ("drag_bound_av_um_s", u32), ("drag_free_neg_av_um_s", u32)]


class State(ctypes.Structure):
    _fields_ = [("d_hat_q32", i64 * NSETS), ("sat_events", u32 * len(SAT_NAMES)),
                ("steps", u32)]


class Input(ctypes.Structure):
    _fields_ = [("depth_um", i32), ("velocity_um_s", i32), ("z_d_um", i32),
                ("z_d_dot_um_s", i32), ("z_d_ddot_um_s2", i32)]


class Output(ctypes.Structure):
    _fields_ = [("thrust_uN", i32), ("s_q4", i32), ("d_hat_uN", i32), ("k_uN", i32),
                ("sat_q30", i32), ("psi_index", i32), ("psi_w_q30", i32)]


class FirmwareLibError(UserError):
    """The host build of the firmware library is missing or does not match the binding."""


_LIB: ctypes.CDLL | None = None


def load() -> ctypes.CDLL:
    """The loaded library: the build's (afsmc.paths), or AFSMC_LIB. The package never builds
    it: a missing library is an error naming `make build/host/libafsmc.so`."""
    global _LIB
    if _LIB is not None:
        return _LIB
    override = os.environ.get("AFSMC_LIB")
    path = Path(override) if override else paths.require(paths.CORE_LIB, LIB_TARGET)
    if not path.exists():
        raise FirmwareLibError(f"firmware library {path} not found: build it with `make {LIB_TARGET}`")
    lib = ctypes.CDLL(str(path))
    lib.afsmc_configure.argtypes = [ctypes.POINTER(Config), ctypes.POINTER(Params)]
    lib.afsmc_configure.restype = ctypes.c_int
    lib.afsmc_reset.argtypes = [ctypes.POINTER(State)]
    lib.afsmc_reset.restype = None
    lib.afsmc_step.argtypes = [ctypes.POINTER(Config), ctypes.POINTER(State),
                               ctypes.POINTER(Input), ctypes.POINTER(Output)]
    lib.afsmc_step.restype = None
    # N controllers per call (campaigns, afsmc.campaign.batch): arrays of n elements each,
    # passed as raw addresses (numpy buffers and ctypes arrays alike)
    lib.afsmc_step_n.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                 ctypes.c_void_p, u32]
    lib.afsmc_step_n.restype = None
    lib.afsmc_partition.argtypes = [ctypes.POINTER(Config), i32, ctypes.POINTER(i32),
                                    ctypes.POINTER(i32)]
    lib.afsmc_partition.restype = None
    for name, cls in (("params", Params), ("config", Config), ("state", State),
                      ("input", Input), ("output", Output)):
        fn = getattr(lib, f"afsmc_sizeof_{name}")
        fn.restype = u32
        fn.argtypes = []
        if fn() != ctypes.sizeof(cls):
            raise FirmwareLibError(f"{path}: sizeof(afsmc_{name}_t) = {fn()} but the binding "
                                   f"has {ctypes.sizeof(cls)}: rebuild with `make {LIB_TARGET}`")
    _LIB = lib
    return lib


def status_name(code: int) -> str:
    return STATUS.get(code, (f"status {code}", ""))[0]


def status_message(code: int) -> str:
    name, text = STATUS.get(code, (f"status {code}", "unknown status"))
    return f"{name}: {text}"
