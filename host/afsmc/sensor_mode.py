"""The sensor mode of the loop (issue 11): the board gets only what a real board's sensors
give it, and its thrust goes through an ESC command and a thruster.

Every control period k (time t = k dt):
  * the Bar30: every (control rate / sensor rate)-th period, D1 and D2 of the depth at
    t - latency (the conversion time), with the sensor's noise, bias and drift
    (afsmc.sensors.ms5837); other periods carry no conversion (D1 = D2 = 0, what the ADC reads
    before a conversion ends);
  * the accelerometer (if [sensor].accel): the specific force along z at t, a - g + bias +
    noise, in counts of accel_lsb_m_s2, int16;
  * the controller answers the force u and the ESC command; the thrusters (afsmc.thruster)
    turn the command into force, integrated with the plant in one RK4 over the period.

Two controllers answer it in process: SensorFixedController (the firmware's modules and core
through ctypes, in the order the board runs them) and SensorFloatController (the float64
reference of each: compensation, depth, estimator, AFSMC, inverse map)."""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import dataclass

import numpy as np

from afsmc.controller import ControlInput
from afsmc.disturbance import Disturbance
from afsmc.estimator import G, AlphaBeta
from afsmc.plant import HeavePlant
from afsmc.scenario import Scenario, reference_at
from afsmc.sensors import ms5837
from afsmc.sensors.faults import BaroFaults
from afsmc.thruster import Thruster, ThrustCurve, VehicleWithThrusters, inverse_us


@dataclass(frozen=True, slots=True)
class SensorInput:
    """One control period's words: d1 = d2 = 0 when no conversion ended in it; acc_raw None
    without an accelerometer. The setpoint in SI (quantised by the fixed controller)."""

    t_s: float
    d1: int
    d2: int
    acc_raw: int | None
    z_d_m: float
    z_d_dot_m_s: float
    z_d_ddot_m_s2: float


@dataclass(frozen=True, slots=True)
class SensorOutput:
    u_N: float
    esc_us: float
    s_m_s: float
    d_hat_N: float
    K_N: float
    depth_est_m: float
    velocity_est_m_s: float
    u_raw: int | None = None
    esc_raw: int | None = None


def curve_of(scenario: Scenario) -> ThrustCurve:
    th = scenario.thruster
    us, n = th.curve_us, th.curve_N
    rev = [i for i, w in enumerate(us) if w < 1500][::-1]
    fwd = [i for i, w in enumerate(us) if w > 1500]
    return ThrustCurve(us_fwd=tuple(int(us[i]) for i in fwd), n_fwd=tuple(n[i] for i in fwd),
                       us_rev=tuple(int(us[i]) for i in rev), n_rev=tuple(-n[i] for i in rev))


# ------------------------------------------------------------------ float64 reference

def compensate_float(prom, d1: float, d2: float) -> float:
    """The datasheet's first- and second-order compensation in float64, without its integer
    rounding: pressure in mbar. Written from the equations (MS5837-30BA, p. 11-12)."""
    c1, c2, c3, c4, c5, c6 = (float(c) for c in prom[1:7])
    dt = d2 - c5 * 256.0
    temp = 2000.0 + dt * c6 / 8388608.0
    off = c2 * 65536.0 + c4 * dt / 128.0
    sens = c1 * 32768.0 + c3 * dt / 256.0
    if temp < 2000.0:
        offi = 1.5 * (temp - 2000.0) ** 2
        sensi = 0.625 * (temp - 2000.0) ** 2
        if temp < -1500.0:
            offi += 7.0 * (temp + 1500.0) ** 2
            sensi += 4.0 * (temp + 1500.0) ** 2
    else:
        offi = (temp - 2000.0) ** 2 / 16.0
        sensi = 0.0
    p = (d1 * (sens - sensi) / 2097152.0 - (off - offi)) / 8192.0
    return p / 10.0


class HealthRules:
    """The board's checks of its depth sensor, written from protocol/FAULTS.md (the float
    reference's copy; firmware/sensor/sensor_health.c is the board's): a pressure word that
    repeated the one before it stuck_n times is refused; with a gate, the first conversion
    is held to confirm the next, and one further than the gate from the estimate (or, before
    it has one, from the conversion before) is refused; lost, for good, after more than
    timeout_s without a used conversion."""

    def __init__(self, timeout_s: float, gate_m: float, stuck_n: int, dt_s: float) -> None:
        self.timeout_s, self.gate_m, self.stuck_n, self.dt_s = timeout_s, gate_m, stuck_n, dt_s
        self.prev: tuple[int, float] | None = None   # the last conversion not stuck
        self.last_d1: int | None = None
        self.repeats = 0
        self.k = 0              # control periods since the start (the board's clock)
        self.last_used_k = 0
        self.is_lost = False

    def use(self, d1: int, z_m: float, est_valid: bool, est_z_m: float) -> bool:
        prev = self.prev
        self.repeats = self.repeats + 1 if self.last_d1 == d1 else 0
        self.last_d1 = d1
        if self.stuck_n and self.repeats >= self.stuck_n:
            return False       # a stuck word confirms nothing
        self.prev = (d1, z_m)
        if not self.gate_m:
            return True
        if est_valid:
            return abs(z_m - est_z_m) <= self.gate_m
        return prev is not None and abs(z_m - prev[1]) <= self.gate_m

    def lost(self, used: bool) -> bool:
        """Once per control period (the board's clock advances one period a step)."""
        k, self.k = self.k, self.k + 1
        if self.is_lost:
            return True
        if used:
            self.last_used_k = k
        elif self.timeout_s and (k - self.last_used_k) * self.dt_s > self.timeout_s + 1e-9:
            self.is_lost = True
        return self.is_lost


class SensorFloatController:
    """The float64 reference of the sensor-mode board. Its constants are the SI values of the
    board's parameter words (afsmc.firmware.convert.sensor_mode_words: the surface pressure
    in 0.1 mbar, the density in g/m^3, the gains in Q16, the curve in mN), as the state mode's
    open loop feeds the reference the SI values of the quantised words: the differences left
    are the arithmetic's."""

    name = "float"

    def __init__(self, scenario: Scenario) -> None:
        from afsmc.firmware import convert
        from afsmc.reference import FloatController

        w = convert.sensor_mode_words(scenario)
        self.prom = w.prom
        self.rho_g = w.density_g_m3 / 1000.0 * G
        self.p0 = w.surface_dmbar / 10.0
        self.filter = AlphaBeta(w.alpha_q16 / 65536.0, w.beta_q16 / 65536.0, w.dt_us * 1e-6,
                                w.meas_period_us * 1e-6, acc_lsb_m_s2=w.acc_lsb_q8 / 256.0 * 1e-6,
                                acc_offset_m_s2=w.acc_offset_um_s2 * 1e-6)
        if scenario.controller.law == "pid":
            from afsmc.pid import PidController

            self.afsmc = PidController(scenario)
        else:
            self.afsmc = FloatController(scenario)
        self.curve = ThrustCurve(us_fwd=w.us_fwd, n_fwd=tuple(n / 1000.0 for n in w.thrust_fwd_mN),
                                 us_rev=w.us_rev, n_rev=tuple(n / 1000.0 for n in w.thrust_rev_mN))
        self.count = w.thr_count
        self.f_min = w.f_min_uN * 1e-6
        self.health = HealthRules(w.health_timeout_us * 1e-6, w.health_gate_um * 1e-6,
                                  w.health_stuck_n, w.dt_us * 1e-6)

    def step_sensor(self, inp: SensorInput) -> SensorOutput:
        meas = None
        if inp.d1 != 0 and inp.d2 != 0:
            z_m = (compensate_float(self.prom, inp.d1, inp.d2) - self.p0) * 100.0 / self.rho_g
            if self.health.use(inp.d1, z_m, self.filter.initialised, self.filter.z_m):
                meas = z_m
        if self.health.lost(meas is not None):
            return SensorOutput(0.0, 1500.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        z, v, ok = self.filter.step(meas, inp.acc_raw)
        if not ok:
            return SensorOutput(0.0, 1500.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        o = self.afsmc.step(ControlInput(inp.t_s, z, v, inp.z_d_m, inp.z_d_dot_m_s, inp.z_d_ddot_m_s2))
        esc = inverse_us(self.curve, o.u_N, self.count, self.f_min)
        # the ESC takes whole microseconds (its interface, not the board's arithmetic): the
        # reference rounds as the board does, ties away from neutral
        esc = math.floor(esc + 0.5) if esc >= 1500.0 else math.ceil(esc - 0.5)
        return SensorOutput(o.u_N, float(esc), o.s_m_s, o.d_hat_N, o.K_N, z, v)

    def close(self) -> None:
        pass


# ------------------------------------------------------------------ the firmware in process

class SensorFixedController:
    """The board's sensor-mode step in process: ms5837_compensate -> ms5837_depth_um ->
    est_step -> afsmc_step -> thr_map (build/host/libafsmc_io.so and libafsmc.so), the order
    and the rules of firmware/board/board.c: a conversion the compensation refuses is no
    measurement; before the estimator's first measurement the thrust is 0 and the ESC
    neutral."""

    name = "fixed"

    def __init__(self, scenario: Scenario) -> None:
        import ctypes

        from afsmc.firmware import FixedController, convert, io_lib

        self._ct = ctypes
        self._convert = convert
        self.io = io_lib
        w = convert.sensor_mode_words(scenario)
        self.words = w
        self.lib = io_lib.load()
        self.prom = io_lib.prom_array(w.prom)
        if self.lib.ms5837_prom_check(self.prom, None) != 0:
            raise convert.ConversionError("sensor.prom: the board refuses the PROM (CRC)")
        self.depth_cfg = io_lib.DepthCfg()
        rc = self.lib.ms5837_depth_configure(ctypes.byref(self.depth_cfg), w.density_g_m3, w.surface_dmbar)
        if rc != 0:
            raise convert.ConversionError(f"ms5837_depth_configure refused: {io_lib.MS5837_STATUS[rc]}")
        self.est = io_lib.Estimator(io_lib.EstParams(w.alpha_q16, w.beta_q16, w.dt_us, w.meas_period_us,
                                                     w.acc_lsb_q8 * 256, w.acc_offset_um_s2))
        self.map = io_lib.ThrustMap(io_lib.thrust_params(w.us_fwd, w.thrust_fwd_mN, w.us_rev,
                                                         w.thrust_rev_mN, w.thr_count, w.f_min_uN))
        self.core = FixedController(scenario)
        self.health = io_lib.SensorHealth(w.health_timeout_us, w.health_gate_um, w.health_stuck_n)
        self.baro_rejected = 0
        self.refused = {"stuck": 0, "implausible": 0}
        self.lost = False
        self._est_valid, self._est_depth_um = False, 0
        self._t_us = 0
        self._res = io_lib.Ms5837Result()

    def step_raw(self, d1: int, d2: int, acc_raw: int | None, z_d_um: int, z_d_dot_um_s: int,
                 z_d_ddot_um_s2: int) -> tuple[int, int, int, int, object]:
        """(thrust_uN, esc_us, depth_um, velocity_um_s, core output or None)."""
        ct = self._ct
        meas = None
        now_us = self._t_us
        self._t_us += self.words.dt_us
        if self.lost:          # the board's FAILSAFE; in process no host re-arms it
            return 0, 1500, 0, 0, None
        if d1 != 0 or d2 != 0:
            rc = self.lib.ms5837_compensate(self.prom, d1, d2, ct.byref(self._res))
            if rc == 0:
                z = self.lib.ms5837_depth_um(ct.byref(self.depth_cfg), self._res.p_dmbar, None)
                verdict = self.health.check(d1, z, self._est_valid, self._est_depth_um)
                if verdict == "use":
                    meas = z
                elif verdict in self.refused:
                    self.refused[verdict] += 1
            else:
                self.baro_rejected += 1
        if self.health.lost(meas is not None, now_us):
            self.lost = True
            return 0, 1500, 0, 0, None
        z_um, v_um, ok = self.est.step(meas, acc_raw)
        self._est_valid, self._est_depth_um = bool(ok), z_um
        if not ok:
            return 0, 1500, 0, 0, None
        o = self.core.step_raw(self._convert.RawInput(z_um, v_um, z_d_um, z_d_dot_um_s, z_d_ddot_um_s2))
        esc, _ = self.map(o.thrust_uN)
        return int(o.thrust_uN), int(esc), z_um, v_um, o

    def step_sensor(self, inp: SensorInput) -> SensorOutput:
        c = self._convert
        u, esc, z_um, v_um, o = self.step_raw(inp.d1, inp.d2, inp.acc_raw, c.quantise(inp.z_d_m, c.UM),
                                              c.quantise(inp.z_d_dot_m_s, c.UM),
                                              c.quantise(inp.z_d_ddot_m_s2, c.UM))
        if o is None:
            return SensorOutput(0.0, 1500.0, 0.0, 0.0, 0.0, 0.0, 0.0, u_raw=0, esc_raw=1500)
        return SensorOutput(c.thrust_N(u), float(esc), c.s_m_s(o.s_q4), c.force_N(o.d_hat_uN),
                            c.force_N(o.k_uN), z_um / c.UM, v_um / c.UM, u_raw=u, esc_raw=esc)

    def sat_events(self) -> dict[str, int]:
        out = self.core.sat_events()
        out.update({f"estimator_{n}": int(self.est.state.sat_events[k])
                    for k, n in enumerate(("z", "v", "product"))})
        return out

    def close(self) -> None:
        pass


# ------------------------------------------------------------------ the loop

class SensorEmulator:
    """The board's sensors, from the plant's truth. With with_faults, the scenario's sensor
    faults act on the Bar30's conversions (afsmc.sensors.faults)."""

    def __init__(self, scenario: Scenario, with_faults: bool = False) -> None:
        sn = scenario.sensor
        self.sn = sn
        self.model = ms5837.Ms5837Model(prom=sn.prom, osr=sn.osr, noise_mbar=sn.noise_mbar,
                                        bias_mbar=sn.bias_mbar, drift_mbar_per_s=sn.drift_mbar_per_s,
                                        density_kg_m3=sn.water_density_kg_m3,
                                        surface_mbar=sn.surface_pressure_mbar,
                                        temperature_c=sn.temperature_c)
        baro_ss, acc_ss = np.random.SeedSequence(sn.seed).spawn(2)
        self.rng_baro = np.random.default_rng(baro_ss)
        self.rng_acc = np.random.default_rng(acc_ss)
        self.every = int(round(scenario.sim.control_rate_hz / sn.rate_hz))
        self.latency = sn.conversion_latency_s
        self.hist_t: list[float] = []
        self.hist_z: list[float] = []
        f = scenario.faults
        self.faults = BaroFaults(f.sensor, f.seed) if with_faults and f.sensor else None

    def record(self, t: float, z: float) -> None:
        self.hist_t.append(t)
        self.hist_z.append(z)
        if len(self.hist_t) > 4096:
            del self.hist_t[:2048], self.hist_z[:2048]

    def depth_at(self, t: float) -> float:
        ts, zs = self.hist_t, self.hist_z
        if t <= ts[0]:
            return zs[0]
        i = bisect.bisect_left(ts, t)
        if i >= len(ts):
            return zs[-1]
        t0, t1 = ts[i - 1], ts[i]
        return zs[i - 1] + (zs[i] - zs[i - 1]) * (t - t0) / (t1 - t0) if t1 > t0 else zs[i]

    def baro(self, k: int, t: float) -> tuple[int, int]:
        if k % self.every != 0:
            return 0, 0
        if self.faults is not None:
            return self.faults.convert(
                t, lambda: self.model.words(t, self.depth_at(t - self.latency), self.rng_baro),
                lambda s: self.model.words(t, self.depth_at(t - self.latency - s), self.rng_baro))
        return self.model.words(t, self.depth_at(t - self.latency), self.rng_baro)

    def accel(self, true_acc_m_s2: float) -> int | None:
        if not self.sn.accel:
            return None
        f = true_acc_m_s2 - G + self.sn.accel_bias_m_s2
        if self.sn.accel_noise_m_s2 > 0:
            f += float(self.rng_acc.normal(0.0, self.sn.accel_noise_m_s2))
        return int(max(-32768, min(32767, round(f / self.sn.accel_lsb_m_s2))))


def make_thruster(scenario: Scenario) -> Thruster:
    th = scenario.thruster
    return Thruster(kind=th.kind, count=th.count, tau_s=th.tau_s, yoerger_alpha=th.yoerger_alpha,
                    yoerger_c=th.yoerger_c, curve=curve_of(scenario), curve_error=th.curve_error)


def run_sensor_loop(scenario: Scenario, controller, progress=False, label=None,
                    sensor_faults: bool = False):
    """The closed loop in sensor mode; returns a Trace with the sensor-mode columns. With
    sensor_faults, the scenario's sensor faults act on the conversions (a SIL run: the board
    is there to judge them), counted in trace.sensor_faults_injected."""
    from afsmc.sim import Progress, Trace, _check_bounded

    sim = scenario.sim
    n = sim.control_steps
    h = sim.plant_dt_s
    disturbance = Disturbance(scenario.disturbance, sim.duration_s, h)
    plant = HeavePlant(scenario.plant.mass_kg, scenario.plant.drag_coeff, disturbance,
                       z_m=scenario.initial.depth_m, v_m_s=scenario.initial.velocity_m_s)
    thruster = make_thruster(scenario)
    vehicle = VehicleWithThrusters(plant, thruster)
    sensors = SensorEmulator(scenario, with_faults=sensor_faults)
    sensors.record(0.0, plant.z_m)
    names = ("t", "z", "z_d", "error", "velocity", "u", "s", "d_hat", "d", "K", "z_d_dot",
             "z_d_ddot", "depth_est", "velocity_est", "esc_us", "u_delivered", "d1", "d2", "acc_raw")
    cols = {c: np.empty(n) for c in names}
    u_raw: list[int] = []
    esc_raw: list[int] = []
    bar = Progress(n, label or f"{scenario.name} {controller.name}", sim.control_dt_s,
                   enabled=progress is not False)
    esc_prev = 1500.0
    t0 = time.perf_counter()
    for k in range(n):
        t = k * sim.control_dt_s
        z_d, z_d_dot, z_d_ddot = reference_at(scenario.reference, t)
        f_now = thruster.force(thruster.state, esc_prev)
        d1, d2 = sensors.baro(k, t)
        acc = sensors.accel(plant.acceleration(t, plant.v_m_s, f_now))
        out = controller.step_sensor(SensorInput(t, d1, d2, acc, z_d, z_d_dot, z_d_ddot))
        row = (t, plant.z_m, z_d, plant.z_m - z_d, plant.v_m_s, out.u_N, out.s_m_s, out.d_hat_N,
               disturbance(t), out.K_N, z_d_dot, z_d_ddot, out.depth_est_m, out.velocity_est_m_s,
               out.esc_us, 0.0, d1, d2, math.nan if acc is None else acc)
        for name, value in zip(names, row):
            cols[name][k] = value
        if out.u_raw is not None:
            u_raw.append(out.u_raw)
            esc_raw.append(out.esc_raw)
        delivered = 0.0
        try:
            for _ in range(sim.substeps):
                delivered += vehicle.step(out.esc_us, h)
                sensors.record(plant.t_s, plant.z_m)
        except (OverflowError, ValueError, ZeroDivisionError):
            plant.v_m_s = math.nan
        # the force the thrusters delivered over this period (mean of its plant steps' ends)
        cols["u_delivered"][k] = delivered / sim.substeps
        esc_prev = out.esc_us
        _check_bounded(scenario, t, plant.z_m - z_d, plant.v_m_s, out.u_N)
        if k % 50 == 49 or k == n - 1:
            bar.update(k + 1)
    wall = time.perf_counter() - t0
    extra = {c: cols.pop(c) for c in ("depth_est", "velocity_est", "esc_us", "u_delivered", "d1",
                                      "d2", "acc_raw")}
    trace = Trace(**cols, u_raw=u_raw, wall_s=wall)
    trace.sensor = extra
    trace.esc_raw = esc_raw
    if sensors.faults is not None:
        trace.sensor_faults_injected = dict(sensors.faults.injected)
    return trace


def sensor_inputs(trace) -> list[SensorInput]:
    """The words a sensor-mode run's controller got, back from its trace (for an open-loop
    comparison: both controllers fed the same words)."""
    x = trace.sensor
    out = []
    for k in range(trace.t.size):
        a = x["acc_raw"][k]
        out.append(SensorInput(float(trace.t[k]), int(x["d1"][k]), int(x["d2"][k]),
                               None if math.isnan(a) else int(a), float(trace.z_d[k]),
                               float(trace.z_d_dot[k]), float(trace.z_d_ddot[k])))
    return out
