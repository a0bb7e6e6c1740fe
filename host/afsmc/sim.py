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

    @property
    def error_dot(self) -> np.ndarray:
        return self.velocity - self.z_d_dot


class Progress:
    """A one-line progress bar on a terminal; silent otherwise (logs, CI, pipes)."""

    def __init__(self, total: int, label: str, enabled: bool | None = None) -> None:
        self.total = total
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._last = -1

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        pct = 100 * done // max(self.total, 1)
        if pct != self._last:
            self._last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r{self.label} [{bar:<25}] {pct:3d}%")
            if done >= self.total:
                sys.stderr.write("\n")
            sys.stderr.flush()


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


def run_closed_loop(scenario: Scenario, controller: Controller, progress: bool | None = False) -> Trace:
    """Runs the scenario for its duration with `controller` in the loop."""
    sim = scenario.sim
    n = sim.control_steps
    h = sim.plant_dt_s
    disturbance = Disturbance(scenario.disturbance, sim.duration_s, h)
    plant = HeavePlant(scenario.plant.mass_kg, scenario.plant.drag_coeff, disturbance,
                       z_m=scenario.initial.depth_m, v_m_s=scenario.initial.velocity_m_s)
    cols = {c: np.empty(n) for c in TRACE_COLUMNS + ("z_d_dot", "z_d_ddot")}
    u_raw: list[int] = []
    bar = Progress(n, f"{scenario.name} {controller.name}", progress)
    t0 = time.perf_counter()
    for k in range(n):
        t = k * sim.control_dt_s
        z_d, z_d_dot, z_d_ddot = reference_at(scenario.reference, t)
        inp = ControlInput(t_s=t, z_m=plant.z_m, z_dot_m_s=plant.v_m_s, z_d_m=z_d,
                           z_d_dot_m_s=z_d_dot, z_d_ddot_m_s2=z_d_ddot)
        out = controller.step(inp)
        row = (t, plant.z_m, z_d, plant.z_m - z_d, plant.v_m_s, out.u_N, out.s_m_s,
               out.d_hat_N, disturbance(t), out.K_N, z_d_dot, z_d_ddot)
        for name, value in zip(cols, row):
            cols[name][k] = value
        if out.u_raw is not None:
            u_raw.append(out.u_raw)
        try:
            for _ in range(sim.substeps):
                plant.step(out.u_N, h)
        except (OverflowError, ValueError, ZeroDivisionError):
            plant.v_m_s = math.nan
        _check_bounded(scenario, t, plant.z_m - z_d, plant.v_m_s, out.u_N)
        if k % 500 == 0 or k == n - 1:
            bar.update(k + 1)
    wall = time.perf_counter() - t0
    return Trace(**cols, u_raw=u_raw, wall_s=wall)
