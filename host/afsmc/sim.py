"""The closed loop: scenario -> plant <-> controller -> trace.

The controller may be the float reference, the firmware in process, or the firmware behind a
link; the loop is the same. Every control period: sample the plant, ask the controller, hold
its thrust over the plant steps of that period (zero-order hold), record."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from afsmc.controller import ControlInput, Controller
from afsmc.disturbance import Disturbance
from afsmc.errors import UserError
from afsmc.plant import HeavePlant
from afsmc.plant import HeavePlant as _PlantBase
from afsmc.scenario import MAX_LENGTH_M, MAX_SPEED_M_S, Scenario, reference_at

TRACE_COLUMNS = ("t", "z", "z_d", "error", "velocity", "u", "s", "d_hat", "d", "K")


@dataclass
class Trace:
    """One row per control step, SI units; `u_raw` holds the firmware's raw thrust words."""

    t: np.ndarray
    z: np.ndarray
    z_d: np.ndarray
    error: np.ndarray
    velocity: np.ndarray
    u: np.ndarray
    s: np.ndarray
    d_hat: np.ndarray
    d: np.ndarray
    K: np.ndarray
    z_d_dot: np.ndarray
    z_d_ddot: np.ndarray
    u_raw: list[int] = field(default_factory=list)
    wall_s: float = 0.0
    # sensor mode only (afsmc.sensor_mode): depth_est, velocity_est, esc_us, u_delivered
    sensor: dict | None = None
    esc_raw: list[int] = field(default_factory=list)
    # sensor faults (SIL): conversions each kind acted on (afsmc.sensors.faults)
    sensor_faults_injected: dict[str, int] | None = None

    @property
    def error_dot(self) -> np.ndarray:
        return self.velocity - self.z_d_dot


class Progress:
    """Tells a person watching what is running and how long is left.

    On a terminal: one bar, redrawn in place. Elsewhere (a pipe, a log, CI): one plain line at
    least every 10 % of the run or every `every_s` seconds of wall time, whichever comes first,
    so that `make sil 2>&1 | cat` shows the run moving. Every line names the case, the
    simulated time, the wall time and the real-time factor. `enabled=False` silences it."""

    def __init__(self, total: int, label: str, dt_s: float = 0.002, enabled: bool | None = True,
                 stream=None, tty: bool | None = None, every_s: float = 10.0) -> None:
        self.total = max(total, 1)
        self.label = label
        self.dt_s = dt_s
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled is not False
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self.every_s = every_s
        self._t0 = time.perf_counter()
        self._last_line_t = self._t0
        self._next_pct = 10
        self._last_pct = -1

    def _text(self, done: int, wall: float) -> str:
        sim_t = done * self.dt_s
        total_t = self.total * self.dt_s
        rtf = sim_t / wall if wall > 0 else 0.0
        left = (total_t - sim_t) / rtf if rtf > 0 else float("nan")
        pct = 100 * done // self.total
        eta = f", ~{left:.0f} s left" if done < self.total and math.isfinite(left) else ""
        return (f"{self.label}: t = {sim_t:.1f}/{total_t:.1f} s ({pct:3d} %), wall {wall:.1f} s, "
                f"{rtf:.2f}x real time{eta}")

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        pct = 100 * done // self.total
        if self.tty:
            if pct == self._last_pct and done < self.total:
                return
            self._last_pct = pct
            bar = "#" * (pct // 4)
            self.stream.write(f"\r[{bar:<25}] {self._text(done, now - self._t0)}\x1b[K")
            if done >= self.total:
                self.stream.write("\n")
            self.stream.flush()
            return
        if pct >= self._next_pct or now - self._last_line_t >= self.every_s or done >= self.total:
            while self._next_pct <= pct:
                self._next_pct += 10
            self._last_line_t = now
            self.stream.write(f"afsmc: {self._text(done, now - self._t0)}\n")
            self.stream.flush()


def _check_bounded(scenario: Scenario, t: float, error_m: float, v_m_s: float, u_N: float) -> None:
    """The plant diverged: a state that is not finite, or one no vehicle reaches (faster than
    sound in water, an error beyond MAX_LENGTH_M), or a thrust that is not finite. One line."""
    if (math.isfinite(error_m) and math.isfinite(v_m_s) and math.isfinite(u_N)
            and abs(v_m_s) <= MAX_SPEED_M_S and abs(error_m) <= MAX_LENGTH_M):
        return
    raise UserError(f"{scenario.source}: the plant diverged at t = {t:.3f} s "
                    f"(error {error_m:.3g} m, z' = {v_m_s:.3g} m/s, u = {u_N:.3g} N; bounds "
                    f"{MAX_LENGTH_M:g} m, {MAX_SPEED_M_S:g} m/s): check plant.mass_kg, the gains "
                    f"and the rates")


def _c_stepper(scenario: Scenario, controller, disturbance, plant):
    """The controller's C stepper for afsmc.loop_kernel, or None for the Python loop: none
    offered, the kernel not built or not chosen (AFSMC_LOOP_KERNEL=python), a plant that is
    not the stock HeavePlant, a scenario the kernel does not do."""
    offer = getattr(controller, "c_stepper", None)
    if offer is None or HeavePlant is not _PlantBase or type(plant) is not _PlantBase:
        return None
    from afsmc import loop_kernel

    if loop_kernel.load() is None or not loop_kernel.supports(scenario, disturbance):
        return None
    return offer()


def run_closed_loop(scenario: Scenario, controller: Controller, progress: bool | None = False,
                    label: str | None = None, sensor_faults: bool = False) -> Trace:
    """Runs the scenario for its duration with `controller` in the loop. `progress`: False is
    silent, True or None reports on stderr (see Progress); `label` names the run there.
    A sensor-mode scenario runs afsmc.sensor_mode's loop (its controller answers raw sensor
    words); the state mode below is the paper's loop, unchanged."""
    if scenario.sensor_mode:
        from afsmc.sensor_mode import run_sensor_loop

        return run_sensor_loop(scenario, controller, progress, label, sensor_faults)
    sim = scenario.sim
    n = sim.control_steps
    h = sim.plant_dt_s
    disturbance = Disturbance(scenario.disturbance, sim.duration_s, h)
    plant = HeavePlant(scenario.plant.mass_kg, scenario.plant.drag_coeff, disturbance,
                       z_m=scenario.initial.depth_m, v_m_s=scenario.initial.velocity_m_s)
    names = TRACE_COLUMNS + ("z_d_dot", "z_d_ddot")
    rows: list[tuple] = []
    row_append = rows.append
    u_raw: list[int] = []
    raw_append = u_raw.append
    bar = Progress(n, label or f"{scenario.name} {controller.name}", sim.control_dt_s,
                   enabled=progress is not False)
    # The hot path: no per-step objects where the controller offers step_values() (a tuple
    # in, a tuple out); the plant's substeps in one call (HeavePlant.advance).
    step_values = getattr(controller, "step_values", None)
    advance = plant.advance
    if type(plant).step is not _PlantBase.step:  # a plant that redefines step(): its own steps
        def advance(u: float, h_s: float, n: int) -> None:
            for _ in range(n):
                plant.step(u, h_s)
    ref = scenario.reference
    # The C kernel (afsmc.loop_kernel) where the controller offers a C stepper (a link's
    # lockstep exchange) and the kernel does this scenario: the same operations, in C.
    stepper = _c_stepper(scenario, controller, disturbance, plant)
    if stepper is not None:
        from afsmc import loop_kernel

        t0 = time.perf_counter()
        table, u_raw, _t_step = loop_kernel.run(scenario, disturbance, plant, stepper, bar)
        wall = time.perf_counter() - t0
        cols = {name: np.ascontiguousarray(table[:, i]) for i, name in enumerate(names)}
        return Trace(**cols, u_raw=u_raw, wall_s=wall)
    dt = sim.control_dt_s
    substeps = sim.substeps
    isfinite = math.isfinite
    t0 = time.perf_counter()
    for k in range(n):
        t = k * dt
        z_d, z_d_dot, z_d_ddot = reference_at(ref, t)
        z = plant.z_m
        v = plant.v_m_s
        if step_values is not None:
            u_N, s_m_s, d_hat_N, K_N, raw = step_values(t, z, v, z_d, z_d_dot, z_d_ddot)
        else:
            out = controller.step(ControlInput(t_s=t, z_m=z, z_dot_m_s=v, z_d_m=z_d,
                                               z_d_dot_m_s=z_d_dot, z_d_ddot_m_s2=z_d_ddot))
            u_N, s_m_s, d_hat_N, K_N, raw = out.u_N, out.s_m_s, out.d_hat_N, out.K_N, out.u_raw
        row_append((t, z, z_d, z - z_d, v, u_N, s_m_s, d_hat_N, disturbance(t), K_N, z_d_dot,
                    z_d_ddot))
        if raw is not None:
            raw_append(raw)
        try:
            advance(u_N, h, substeps)
        except (OverflowError, ValueError, ZeroDivisionError):
            plant.v_m_s = math.nan
        e = plant.z_m - z_d
        v = plant.v_m_s
        if not (abs(v) <= MAX_SPEED_M_S and abs(e) <= MAX_LENGTH_M and isfinite(u_N)):
            _check_bounded(scenario, t, e, v, u_N)
        if k % 50 == 49 or k == n - 1:
            bar.update(k + 1)
    wall = time.perf_counter() - t0
    table = np.array(rows, dtype=float).reshape(len(rows), len(names))
    cols = {name: np.ascontiguousarray(table[:, i]) for i, name in enumerate(names)}
    return Trace(**cols, u_raw=u_raw, wall_s=wall)
