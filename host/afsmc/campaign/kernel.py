"""ctypes binding to the batch engine's C kernel (host/afsmc/campaign/kernel.c, built as
build/host/libafsmc_campaign.so by `make firmware`).

Why a C kernel, when issue 14 asks for numpy: numpy's arrays (afsmc.campaign.arrays) are
exact but cost about 100 ufunc calls per control step at 2-3 us each whatever the batch
size, about 1000x real time on two cores; the goal is 10^4x. The kernel is the same loop,
element by element, with the same double operations in the same order (it is compiled
without FMA contraction or fast math), one call per chunk of control steps. The numpy arrays
stay: they are the kernel's reference (AFSMC_CAMPAIGN_KERNEL=numpy selects them, and
tests/test_campaign_batch.py checks kernel = numpy = single run), and the fallback when the
library is not built."""

from __future__ import annotations

import ctypes
import os
import warnings
from pathlib import Path

import numpy as np

from afsmc import paths

KERNEL_LIB = "host/libafsmc_campaign.so"
ENV_VAR = "AFSMC_CAMPAIGN_KERNEL"      # "numpy": the numpy arrays; a path: that library

_p = ctypes.c_void_p
_i64 = ctypes.c_int64
_d = ctypes.c_double


class FloatCtl(ctypes.Structure):
    _fields_ = [(f, _p) for f in ("lam", "k0", "drag_bound", "delta", "m_mu1", "drag_hat",
                                  "m_hat", "phi", "gamma", "centers", "D")] + \
               [("m", _i64), ("dt", _d)]


class FixedCtl(ctypes.Structure):
    _fields_ = [("cfg", _p), ("state", _p)]


class Dist(ctypes.Structure):
    _fields_ = [("nd", _i64), ("ns", _i64), ("nt", _i64)] + \
               [(f, _p) for f in ("constant", "amp", "w", "ph", "t0", "step_amp")]


class Metrics(ctypes.Structure):
    _fields_ = [("tc", _p), ("late_from", _d), ("max_len", _d), ("max_speed", _d)] + \
               [(f, _p) for f in ("thr_e", "thr_edot", "sq_err", "max_err", "max_late", "sq_u",
                                  "max_u", "tv_u", "sq_dh", "sq_d", "entry", "exits")] + \
               [("k0", _i64), ("last_u", _p), ("has_last", _i64), ("cs", _p), ("bad_row", _p),
                ("bad_e", _p), ("bad_v", _p), ("bad_u", _p)]


class Chunk(ctypes.Structure):
    _fields_ = [("rows", _i64), ("sub", _i64), ("n", _i64), ("nf", _i64), ("h", _d),
                ("ps0", _i64)] + \
               [(f, _p) for f in ("mass", "drag", "z", "v", "dist", "dval", "col", "zd",
                                  "zd_dot", "zd_ddot", "fl", "fx", "ubuf", "dhbuf", "dcbuf",
                                  "rawbuf", "rawstep", "scratch", "mx")]


_LIB: ctypes.CDLL | None = None
_TRIED = False


def _path() -> Path | None:
    env = os.environ.get(ENV_VAR)
    if env == "numpy":
        return None
    if env:
        return Path(env)
    core = os.environ.get("AFSMC_LIB")       # a worker given the client's build (task.py)
    if core and Path(core).with_name(Path(KERNEL_LIB).name).exists():
        return Path(core).with_name(Path(KERNEL_LIB).name)
    return paths.build_path(KERNEL_LIB)


def load() -> ctypes.CDLL | None:
    """The kernel, or None for the numpy arrays (AFSMC_CAMPAIGN_KERNEL=numpy, or the library
    not built: then a warning, once, naming the make target)."""
    global _LIB, _TRIED
    if os.environ.get(ENV_VAR) == "numpy":
        return None
    if _TRIED:
        return _LIB
    _TRIED = True
    path = _path()
    if path is None:
        return None
    if not path.exists():
        warnings.warn(f"{path} not found: the campaign runs on the numpy arrays, about ten "
                      f"times slower (`make {paths.DEFAULT_DIR}/{KERNEL_LIB}` builds it)",
                      RuntimeWarning, stacklevel=2)
        return None
    lib = ctypes.CDLL(str(path))
    lib.afsmc_campaign_chunk.argtypes = [ctypes.POINTER(Chunk)]
    lib.afsmc_campaign_chunk.restype = None
    lib.afsmc_campaign_disturbance.argtypes = [ctypes.POINTER(Dist), _p, _i64, _p]
    lib.afsmc_campaign_disturbance.restype = None
    lib.afsmc_campaign_dslots.argtypes = []
    lib.afsmc_campaign_dslots.restype = _i64
    lib.afsmc_campaign_quantise.argtypes = [_p, _p, _i64]
    lib.afsmc_campaign_quantise.restype = None
    lib.afsmc_campaign_sizeof_core.argtypes = [_i64]
    lib.afsmc_campaign_sizeof_core.restype = _i64
    _LIB = lib
    return lib


def reset() -> None:
    """Forget the loaded choice (tests switch between the kernel and the numpy arrays)."""
    global _LIB, _TRIED
    _LIB, _TRIED = None, False


def addr(a: np.ndarray) -> int:
    if not a.flags.c_contiguous:
        raise ValueError("the kernel reads C-contiguous arrays only")
    return a.ctypes.data


class KernelDisturbance:
    """DisturbanceBatch.at in C: the same sums, with libm's sin (math.sin's)."""

    def __init__(self, lib: ctypes.CDLL, dist) -> None:
        self.lib = lib
        self.nd = dist.constant.size
        self.constant = np.ascontiguousarray(dist.constant, dtype=float)
        stack = lambda rows: (np.ascontiguousarray(np.array(rows, dtype=float).reshape(  # noqa: E731
            len(rows), self.nd)))
        self.amp = stack([a for a, _, _ in dist.sines])
        self.w = stack([w for _, w, _ in dist.sines])
        self.ph = stack([p for _, _, p in dist.sines])
        self.t0 = stack([t for t, _ in dist.steps])
        self.step_amp = stack([a for _, a in dist.steps])
        self.ns, self.nt = len(dist.sines), len(dist.steps)
        self.c = Dist(nd=self.nd, ns=self.ns, nt=self.nt, constant=addr(self.constant),
                      amp=addr(self.amp), w=addr(self.w), ph=addr(self.ph), t0=addr(self.t0),
                      step_amp=addr(self.step_amp))

    def at(self, t: np.ndarray) -> np.ndarray:
        """(len(t), nd): what the kernel's loop uses, for the tests."""
        t = np.ascontiguousarray(t, dtype=float)
        du = np.empty((t.size, self.nd))
        self.lib.afsmc_campaign_disturbance(ctypes.byref(self.c), addr(t), t.size, addr(du))
        return du


class KernelLoop:
    """afsmc.campaign.batch's inner loop (the controllers, d(t) at the control times, the
    plant's RK4 steps, the streamed metrics and the divergence check of a chunk) for the
    batch's FloatBatch, FixedBatch, Plant and StreamedMetrics: their arrays, read and updated
    in place by the kernel."""

    def __init__(self, lib: ctypes.CDLL, n: int, nf: int, sub: int, h: float, plant, fl, fx,
                 dist, col: np.ndarray) -> None:
        self.lib, self.n, self.nf = lib, n, nf
        self.dist = KernelDisturbance(lib, dist)
        self.col = np.ascontiguousarray(col, dtype=np.int64)
        self.mass = np.ascontiguousarray(plant.m, dtype=float)
        self.drag = np.ascontiguousarray(plant.c, dtype=float)
        self.X = plant.X                       # (2, n): rows z and v, each contiguous
        self.scratch = np.empty(5 * n)
        self._fl = self._fx = None
        self.fl = fl
        self.fx = fx
        if fl is not None:
            ptrs = {f: addr(getattr(fl, f)) for f in ("lam", "k0", "drag_bound", "delta",
                                                      "m_mu1", "drag_hat", "m_hat", "phi",
                                                      "gamma", "centers", "D")}
            self._fl = FloatCtl(m=fl.centers.shape[1], dt=fl.dt, **ptrs)
        if fx is not None:
            from afsmc.firmware import lib as core

            for which, cls in ((0, core.Config), (1, core.State)):
                if lib.afsmc_campaign_sizeof_core(which) != ctypes.sizeof(cls):
                    raise RuntimeError(f"{lib._name}: its firmware core's {cls.__name__} has "
                                       f"{lib.afsmc_campaign_sizeof_core(which)} bytes, "
                                       f"libafsmc.so's {ctypes.sizeof(cls)}: rebuild both "
                                       f"(`make firmware`)")
            # the kernel steps them with the core compiled into it (kernel.c), on the
            # configurations and states that libafsmc.so's afsmc_configure and reset made
            self._fx = FixedCtl(cfg=ctypes.addressof(fx.cfg), state=ctypes.addressof(fx.state))
        self.dval = np.empty(lib.afsmc_campaign_dslots() * self.dist.nd)   # DSLOTS x nd
        self.c = Chunk(sub=sub, n=n, nf=nf, h=h, dist=ctypes.addressof(self.dist.c),
                       dval=addr(self.dval), mass=addr(self.mass),
                       drag=addr(self.drag), z=addr(self.X[0]), v=addr(self.X[1]),
                       col=addr(self.col), scratch=addr(self.scratch),
                       fl=ctypes.addressof(self._fl) if self._fl is not None else None,
                       fx=ctypes.addressof(self._fx) if self._fx is not None else None)

    def chunk(self, rows: int, plant_steps: int, refs: list[tuple[float, float, float]],
              tc: np.ndarray, k0: int, acc, bounds: tuple[float, float]):
        """One chunk of `rows` control steps from control step k0 (tc: their times) and plant
        step `plant_steps` (the kernel forms the plant's times t, t + h/2, t + h as batch's
        numpy branch does), with StreamedMetrics.add and the divergence check done in the
        kernel, step by step, into `acc`'s arrays (no (rows, n) buffers). Returns the
        firmware's words ((n - nf, rows): one contiguous row per fixed run), then per run the
        chunk's first step that failed the check (-1: none) and its error, z' and u."""
        n, nf = self.n, self.nf
        if not hasattr(self, "_mx"):
            self.last_u = np.zeros(n)
            self.cs = np.empty(6 * n)
            self.bad = np.empty(n, dtype=np.int64)
            self.bad_e, self.bad_v, self.bad_u = np.empty(n), np.empty(n), np.empty(n)
            self._u2, self._dh1, self._dc1 = np.empty((2, n)), np.empty(n), np.empty(n)
            self._acc = acc
            ptrs = {f: addr(getattr(acc, f)) for f in ("thr_e", "thr_edot", "sq_err",
                                                       "max_err", "max_late", "sq_u", "max_u",
                                                       "tv_u", "sq_dh", "sq_d", "entry", "exits")}
            for f in ("entry", "exits"):
                assert getattr(acc, f).dtype == np.int64
            self._mx = Metrics(late_from=0.5 * acc.duration_s, max_len=bounds[0],
                               max_speed=bounds[1], last_u=addr(self.last_u), has_last=0,
                               cs=addr(self.cs), bad_row=addr(self.bad), bad_e=addr(self.bad_e),
                               bad_v=addr(self.bad_v), bad_u=addr(self.bad_u), **ptrs)
        assert acc is self._acc
        mx = self._mx
        tc = np.ascontiguousarray(tc, dtype=float)
        mx.tc, mx.k0 = addr(tc), k0
        r = np.array(refs, dtype=float).reshape(rows, 3)
        zd, zd_dot, zd_ddot = (np.ascontiguousarray(r[:, k]) for k in range(3))
        raw = np.empty((n - nf, rows), dtype="<i4")
        c = self.c
        c.rows = rows
        c.ps0 = plant_steps
        c.zd, c.zd_dot, c.zd_ddot = addr(zd), addr(zd_dot), addr(zd_ddot)
        c.ubuf, c.dhbuf, c.dcbuf = addr(self._u2), addr(self._dh1), addr(self._dc1)
        c.rawbuf = addr(raw)
        if not hasattr(self, "_rawstep") or self._rawstep.size < raw.size:
            self._rawstep = np.empty(raw.size, dtype="<i4")
        c.rawstep = addr(self._rawstep)
        c.mx = ctypes.addressof(mx)
        try:
            self.lib.afsmc_campaign_chunk(ctypes.byref(c))
        finally:
            c.mx = None
        mx.has_last = 1
        late = tc >= 0.5 * acc.duration_s
        acc.n_late += int(np.count_nonzero(late))
        acc.steps += rows
        acc.last_u = self.last_u.copy()
        return raw, self.bad, self.bad_e, self.bad_v, self.bad_u
