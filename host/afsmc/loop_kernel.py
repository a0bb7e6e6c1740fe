"""ctypes binding to the closed loop's C kernel (host/afsmc/loop_kernel.c, built as
build/host/libafsmc_loop.so by `make firmware`), for lockstep SIL (issue 15).

afsmc.sim's Python loop costs tens of microseconds per control step (the plant's RK4
substeps, d(t), the reference, the trace row, the call into the link): alone it is below 50x
real time. The kernel is the same loop with the same double operations in the same order
(compiled without FMA contraction or fast math), and the controller is a C stepper that the
controller offers (`c_stepper()`: MavlinkUdpLink's exchange in transport/mavlink_kernel.c),
so a control step is one pass through C with one send() and one recv(). The Python loop
stays: it is the kernel's reference (AFSMC_LOOP_KERNEL=python selects it; tests/
test_loop_kernel.py checks both give the same trace, u_sha256 and wire bytes), and the
fallback when the library is not built or a scenario has something the kernel does not do."""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

import numpy as np

from afsmc import paths

KERNEL_LIB = "host/libafsmc_loop.so"
ENV_VAR = "AFSMC_LOOP_KERNEL"      # "python": afsmc.sim's Python loop; a path: that library

_p = ctypes.c_void_p
_i64 = ctypes.c_int64
_d = ctypes.c_double

LK_OK, LK_DIVERGED, LK_STEPPER = 0, 1, 2
CHUNK = 500   # control steps per call (the progress report between calls)


class LkRun(ctypes.Structure):
    _fields_ = [("mass", _d), ("drag", _d), ("h", _d), ("substeps", _i64),
                ("z", _d), ("v", _d), ("t_plant", _d), ("steps", _i64),
                ("d_const", _d), ("n_sines", _i64), ("s_amp", _p), ("s_w", _p), ("s_ph", _p),
                ("n_steps", _i64), ("st_t", _p), ("st_amp", _p),
                ("n_noise", _i64), ("noise_vals", _p), ("noise_len", _p), ("noise_dt", _p),
                ("ref_kind", _i64), ("ref_a", _d), ("ref_w", _d), ("ref_depth", _d),
                ("dt", _d), ("max_speed", _d), ("max_length", _d),
                ("t_step", _d), ("bad_e", _d), ("bad_v", _d), ("bad_u", _d)]


_LIB: ctypes.CDLL | None = None
_TRIED = False


def check_mirror(c_size: int, mirror: type[ctypes.Structure], path: Path | str) -> None:
    """A ctypes mirror of one of the kernel's structs must have the C struct's size: a
    library built from other sources would otherwise read and write the wrong fields."""
    if c_size != ctypes.sizeof(mirror):
        raise RuntimeError(f"{path}: its {mirror.__name__} is {c_size} bytes, this package's "
                           f"mirror {ctypes.sizeof(mirror)}: rebuild it with `make firmware`")


def _path() -> Path | None:
    env = os.environ.get(ENV_VAR)
    if env == "python":
        return None
    if env:
        return Path(env)
    return paths.build_path(KERNEL_LIB)


def load() -> ctypes.CDLL | None:
    """The kernel, or None: AFSMC_LOOP_KERNEL=python, or the library not built (then the
    Python loop runs, the same figures, slower)."""
    global _LIB, _TRIED
    if os.environ.get(ENV_VAR) == "python":
        return None
    if _TRIED:
        return _LIB
    _TRIED = True
    path = _path()
    if path is None or not path.exists():
        return None
    lib = ctypes.CDLL(str(path))
    lib.lk_run_steps.restype = _i64
    lib.lk_run_steps.argtypes = [ctypes.POINTER(LkRun), _i64, _i64, _p, _p, _p, _p,
                                 ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]
    lib.mk_flush_log.restype = ctypes.c_int
    lib.mk_flush_log.argtypes = [_p]
    lib.mk_crc.restype = ctypes.c_uint16
    lib.mk_crc.argtypes = [ctypes.c_char_p, ctypes.c_size_t]
    lib.lk_sizeof_run.restype = _i64
    lib.mk_sizeof_ctx.restype = _i64
    check_mirror(lib.lk_sizeof_run(), LkRun, path)
    _LIB = lib
    return lib


def reset() -> None:
    """Forget the loaded library (tests that switch AFSMC_LOOP_KERNEL)."""
    global _LIB, _TRIED
    _LIB, _TRIED = None, False


def supports(scenario, disturbance) -> bool:
    """True if the kernel does this scenario's loop: the state mode, d(t) of the stock
    components, the cosine or constant reference."""
    from afsmc.disturbance import Disturbance
    from afsmc.scenario import CosineReference

    if scenario.sensor_mode or type(disturbance) is not Disturbance:
        return False
    ref = scenario.reference
    return isinstance(ref, CosineReference) or hasattr(ref, "depth_m")


def run(scenario, disturbance, plant, stepper, bar) -> tuple[np.ndarray, list[int], float]:
    """afsmc.sim.run_closed_loop's loop in the kernel: (rows (n x 12, TRACE_COLUMNS +
    z_d_dot, z_d_ddot), the raw thrust words, seconds inside the stepper). The plant's
    state is written back; a divergence raises as afsmc.sim does, a stepper's error as the
    controller's Python path raises it (stepper.raise_error)."""
    from afsmc.scenario import MAX_LENGTH_M, MAX_SPEED_M_S, CosineReference
    from afsmc.sim import _check_bounded

    lib = load()
    assert lib is not None
    sim = scenario.sim
    n = sim.control_steps
    r = LkRun()
    keep: list = []

    def arr(values, dtype=np.float64) -> int:
        a = np.ascontiguousarray(np.asarray(values, dtype=dtype))
        keep.append(a)
        return a.ctypes.data if a.size else 0

    r.mass, r.drag, r.h, r.substeps = plant.mass_kg, plant.drag_coeff, sim.plant_dt_s, sim.substeps
    r.z, r.v, r.t_plant, r.steps = plant.z_m, plant.v_m_s, plant.t_s, plant.steps
    d = disturbance
    r.d_const = float(d._constant)
    r.n_sines = len(d._sines)
    r.s_amp = arr([s[0] for s in d._sines])
    r.s_w = arr([s[1] for s in d._sines])
    r.s_ph = arr([s[2] for s in d._sines])
    r.n_steps = len(d._steps)
    r.st_t = arr([s[0] for s in d._steps])
    r.st_amp = arr([s[1] for s in d._steps])
    r.n_noise = len(d._noise)
    r.noise_vals = arr([arr(nz.values) for nz in d._noise], np.uintp)
    r.noise_len = arr([len(nz.values) for nz in d._noise], np.int64)
    r.noise_dt = arr([nz.dt for nz in d._noise])
    ref = scenario.reference
    if isinstance(ref, CosineReference):
        r.ref_kind, r.ref_a, r.ref_w = 1, ref.amplitude_m, ref.omega_rad_s
    else:
        r.ref_kind, r.ref_depth = 0, ref.depth_m
    r.dt, r.max_speed, r.max_length = sim.control_dt_s, MAX_SPEED_M_S, MAX_LENGTH_M
    rows = np.empty((n, 12))
    raw = np.empty(n, dtype=np.int64)
    status, code = ctypes.c_int(0), ctypes.c_int(0)
    k = 0
    stepper.begin()
    try:
        while k < n:
            k1 = min(n, k + CHUNK)
            done = lib.lk_run_steps(ctypes.byref(r), k, k1, stepper.fn, stepper.ctx,
                                    rows[k:].ctypes.data, raw[k:].ctypes.data,
                                    ctypes.byref(status), ctypes.byref(code))
            k += done
            if status.value != LK_OK:
                break
            bar.update(k)
    finally:
        stepper.end()
        stepper.t_step = r.t_step
        plant.z_m, plant.v_m_s, plant.t_s, plant.steps = r.z, r.v, r.t_plant, r.steps
    if status.value == LK_DIVERGED:
        _check_bounded(scenario, (k - 1) * sim.control_dt_s, r.bad_e, r.bad_v, r.bad_u)
    if status.value == LK_STEPPER:
        from afsmc.scenario import reference_at

        t = k * sim.control_dt_s
        stepper.raise_error(code.value, t, plant.z_m, plant.v_m_s, *reference_at(ref, t))
    return rows, raw.tolist(), r.t_step
