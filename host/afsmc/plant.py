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

    def advance(self, u_N: float, h_s: float, n: int) -> None:
        """`n` calls of step(u_N, h_s), with the same floating-point operations in the same
        order (the hot path of the closed loop): rk4_step and acceleration written out in
        local variables. The stage z values, which f ignores, are not formed; d(t + h/2),
        which the second and third stages both ask for, is evaluated once (d is a function
        of t alone). On an exception the state is that after the last whole step, as with
        step()."""
        m = self.mass_kg
        c = self.drag_coeff
        dist = self.disturbance
        u = u_N
        h = h_s
        hh = 0.5 * h
        h6 = h / 6.0
        z = self.z_m
        v = self.v_m_s
        t = self.t_s
        steps = self.steps
        try:
            for _ in range(n):
                k1v = (u - c * v * abs(v) - dist(t)) / m
                dm = dist(t + hh)
                v2 = v + hh * k1v
                k2v = (u - c * v2 * abs(v2) - dm) / m
                v3 = v + hh * k2v
                k3v = (u - c * v3 * abs(v3) - dm) / m
                v4 = v + h * k3v
                k4v = (u - c * v4 * abs(v4) - dist(t + h)) / m
                z, v = (z + h6 * (v + 2.0 * v2 + 2.0 * v3 + v4),
                        v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v))
                steps += 1
                t = steps * h
        finally:
            self.z_m = z
            self.v_m_s = v
            self.t_s = t
            self.steps = steps
