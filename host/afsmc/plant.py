"""Heave dynamics of the vehicle (Eq. 16): m z'' + c z'|z'| + d(t) = u, depth positive down,
integrated with classical fourth-order Runge-Kutta. The thrust u is held constant over a
step (zero-order hold from the controller); d is evaluated at the stage times."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

Derivative = Callable[[float, float, float], tuple[float, float]]


def rk4_step(f: Derivative, t: float, z: float, v: float, h: float) -> tuple[float, float]:
    """One classical RK4 step of the 2-state system (z, v)' = f(t, z, v)."""
    k1z, k1v = f(t, z, v)
    k2z, k2v = f(t + 0.5 * h, z + 0.5 * h * k1z, v + 0.5 * h * k1v)
    k3z, k3v = f(t + 0.5 * h, z + 0.5 * h * k2z, v + 0.5 * h * k2v)
    k4z, k4v = f(t + h, z + h * k3z, v + h * k3v)
    return (z + h / 6.0 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z),
            v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v))


@dataclass(slots=True)
class HeavePlant:
    """Vehicle heave state and parameters; `step` advances by one plant period."""

    mass_kg: float
    drag_coeff: float
    disturbance: Callable[[float], float]
    z_m: float = 0.0
    v_m_s: float = 0.0
    t_s: float = 0.0
    steps: int = 0

    def acceleration(self, t: float, v: float, u: float) -> float:
        return (u - self.drag_coeff * v * abs(v) - self.disturbance(t)) / self.mass_kg

    def step(self, u_N: float, h_s: float) -> None:
        def f(t: float, _z: float, v: float) -> tuple[float, float]:
            return v, self.acceleration(t, v, u_N)

        self.z_m, self.v_m_s = rk4_step(f, self.t_s, self.z_m, self.v_m_s, h_s)
        self.steps += 1
        self.t_s = self.steps * h_s  # no drift from summing h over a long run
