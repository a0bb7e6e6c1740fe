"""ctypes binding to the sensor-mode modules built for the host: build/host/libafsmc_io.so
(firmware/sensor/ms5837.c, firmware/sensor/sensor_health.c, firmware/estimator/depth_est.c,
firmware/thrust/thrust_map.c).
The struct mirrors must match the headers; the tests exercise every field."""

from __future__ import annotations

import ctypes

from afsmc import paths

LIB_TARGET = "build/host/libafsmc_io.so"
THR_NPTS = 6

i32, u32, i64, u16, u8, c_bool = (ctypes.c_int32, ctypes.c_uint32, ctypes.c_int64,
                                  ctypes.c_uint16, ctypes.c_uint8, ctypes.c_bool)

MS5837_STATUS = {0: "MS5837_OK", 1: "MS5837_E_NULL", 2: "MS5837_E_CRC", 3: "MS5837_E_ADC_ZERO",
                 4: "MS5837_E_ADC_RANGE", 5: "MS5837_E_RANGE", 6: "MS5837_E_DENSITY",
                 7: "MS5837_E_SURFACE"}
EST_STATUS = {0: "EST_OK", 1: "EST_E_NULL", 2: "EST_E_ALPHA", 3: "EST_E_BETA", 4: "EST_E_DT",
              5: "EST_E_T", 6: "EST_E_ACC_LSB"}
THR_STATUS = {0: "THR_OK", 1: "THR_E_NULL", 2: "THR_E_COUNT", 3: "THR_E_US_RANGE",
              4: "THR_E_DEADBAND", 5: "THR_E_US_ORDER", 6: "THR_E_THRUST_ORDER",
              7: "THR_E_THRUST_RANGE", 8: "THR_E_FMIN"}


class Ms5837Result(ctypes.Structure):
    _fields_ = [("d_t", i32), ("temp1_cdeg", i32), ("p1_dmbar", i32), ("temp_cdeg", i32),
                ("p_dmbar", i32), ("off", i64), ("sens", i64)]


class DepthCfg(ctypes.Structure):
    _fields_ = [("surface_dmbar", i32), ("gain_q16", u32)]


class EstParams(ctypes.Structure):
    _fields_ = [("alpha_q16", i32), ("beta_q16", i32), ("dt_us", u32), ("meas_period_us", u32),
                ("acc_lsb_q16", i32), ("acc_offset_um_s2", i32)]


class EstConfig(ctypes.Structure):
    _fields_ = [("alpha_q16", i32), ("kv_q16", i32), ("dt_q31", i32), ("acc_lsb_q16", i32),
                ("acc_offset_q16", i64)]


class EstState(ctypes.Structure):
    _fields_ = [("z_q16", i64), ("v_q16", i64), ("initialised", u32), ("sat_events", u32 * 3)]


class EstInput(ctypes.Structure):
    _fields_ = [("meas_valid", u32), ("meas_um", i32), ("acc_valid", u32), ("acc_raw", i32)]


class EstOutput(ctypes.Structure):
    _fields_ = [("depth_um", i32), ("velocity_um_s", i32), ("valid", u32)]


class ThrParams(ctypes.Structure):
    _fields_ = [("us_fwd", u16 * THR_NPTS), ("thrust_fwd_mN", i32 * THR_NPTS),
                ("us_rev", u16 * THR_NPTS), ("thrust_rev_mN", i32 * THR_NPTS),
                ("count", u32), ("f_min_uN", i32)]


class ThrConfig(ctypes.Structure):
    _fields_ = [("f_uN", (i64 * THR_NPTS) * 2), ("us", (u16 * THR_NPTS) * 2),
                ("slope_q32", (u32 * (THR_NPTS - 1)) * 2), ("f_min_uN", i32)]


class ShParams(ctypes.Structure):
    _fields_ = [("timeout_us", u32), ("gate_um", u32), ("stuck_n", u32)]


class ShState(ctypes.Structure):
    _fields_ = [("last_d1", u32), ("repeats", u32), ("have_d1", c_bool), ("last_depth_um", i32),
                ("have_prev", c_bool), ("last_used_us", u32), ("lost", c_bool)]


SH_VERDICT = {0: "use", 1: "stuck", 2: "implausible", 3: "held"}


class ThrOutput(ctypes.Structure):
    _fields_ = [("esc_us", u16), ("saturated", u16), ("side", i32)]


_LIB: ctypes.CDLL | None = None


def load() -> ctypes.CDLL:
    global _LIB
    if _LIB is not None:
        return _LIB
    lib = ctypes.CDLL(str(paths.require(paths.IO_LIB, LIB_TARGET)))
    P = ctypes.POINTER
    sigs = {
        "ms5837_crc4": ([P(u16)], u8),
        "ms5837_prom_check": ([P(u16), P(u8)], ctypes.c_int),
        "ms5837_compensate": ([P(u16), u32, u32, P(Ms5837Result)], ctypes.c_int),
        "ms5837_depth_configure": ([P(DepthCfg), u32, i32], ctypes.c_int),
        "ms5837_depth_um": ([P(DepthCfg), i32, P(c_bool)], i32),
        "est_configure": ([P(EstConfig), P(EstParams)], ctypes.c_int),
        "est_reset": ([P(EstState)], None),
        "est_step": ([P(EstConfig), P(EstState), P(EstInput), P(EstOutput)], None),
        "thr_configure": ([P(ThrConfig), P(ThrParams), P(i32)], ctypes.c_int),
        "thr_map": ([P(ThrConfig), i32, P(ThrOutput)], None),
        "sh_reset": ([P(ShState), u32], None),
        "sh_check": ([P(ShState), P(ShParams), u32, i32, c_bool, i32], ctypes.c_int),
        "sh_lost": ([P(ShState), P(ShParams), c_bool, u32], c_bool),
    }
    for name, (args, res) in sigs.items():
        fn = getattr(lib, name)
        fn.argtypes = args
        fn.restype = res
    _LIB = lib
    return lib


def prom_array(prom) -> ctypes.Array:
    return (u16 * 7)(*prom)


def compensate(prom, d1: int, d2: int) -> tuple[int, Ms5837Result]:
    r = Ms5837Result()
    rc = load().ms5837_compensate(prom_array(prom), d1, d2, ctypes.byref(r))
    return rc, r


class Estimator:
    """The firmware's estimator, one step per call."""

    def __init__(self, params: EstParams) -> None:
        self.lib = load()
        self.cfg = EstConfig()
        self.state = EstState()
        rc = self.lib.est_configure(ctypes.byref(self.cfg), ctypes.byref(params))
        if rc != 0:
            raise ValueError(f"est_configure refused: {EST_STATUS.get(rc, rc)}")
        self.lib.est_reset(ctypes.byref(self.state))
        self._in = EstInput()
        self._out = EstOutput()

    def step(self, meas_um: int | None, acc_raw: int | None) -> tuple[int, int, int]:
        self._in.meas_valid = 0 if meas_um is None else 1
        self._in.meas_um = 0 if meas_um is None else meas_um
        self._in.acc_valid = 0 if acc_raw is None else 1
        self._in.acc_raw = 0 if acc_raw is None else acc_raw
        self.lib.est_step(ctypes.byref(self.cfg), ctypes.byref(self.state),
                          ctypes.byref(self._in), ctypes.byref(self._out))
        return self._out.depth_um, self._out.velocity_um_s, self._out.valid


def thrust_params(us_fwd, thrust_fwd_mN, us_rev, thrust_rev_mN, count: int, f_min_uN: int = 0) -> ThrParams:
    return ThrParams((u16 * THR_NPTS)(*us_fwd), (i32 * THR_NPTS)(*thrust_fwd_mN),
                     (u16 * THR_NPTS)(*us_rev), (i32 * THR_NPTS)(*thrust_rev_mN), count, f_min_uN)


class ThrustMap:
    def __init__(self, params: ThrParams) -> None:
        self.lib = load()
        self.cfg = ThrConfig()
        bad = i32(-1)
        rc = self.lib.thr_configure(ctypes.byref(self.cfg), ctypes.byref(params), ctypes.byref(bad))
        if rc != 0:
            raise ValueError(f"thr_configure refused: {THR_STATUS.get(rc, rc)} at point {bad.value}")
        self._out = ThrOutput()

    def __call__(self, u_uN: int) -> tuple[int, int]:
        self.lib.thr_map(ctypes.byref(self.cfg), u_uN, ctypes.byref(self._out))
        return self._out.esc_us, self._out.saturated


class SensorHealth:
    """The firmware's checks of the depth sensor (sensor_health.h), as board.c runs them."""

    def __init__(self, timeout_us: int, gate_um: int, stuck_n: int, now_us: int = 0) -> None:
        self.lib = load()
        self.params = ShParams(timeout_us, gate_um, stuck_n)
        self.state = ShState()
        self.lib.sh_reset(ctypes.byref(self.state), now_us % (1 << 32))

    def check(self, d1: int, depth_um: int, est_valid: bool, est_depth_um: int) -> str:
        return SH_VERDICT[self.lib.sh_check(ctypes.byref(self.state), ctypes.byref(self.params), d1,
                                            depth_um, est_valid, est_depth_um)]

    def lost(self, used: bool, now_us: int) -> bool:
        return bool(self.lib.sh_lost(ctypes.byref(self.state), ctypes.byref(self.params), used,
                                     now_us % (1 << 32)))
