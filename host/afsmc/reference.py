"""The float64 reference AFSMC: Eqs. 17, 18, 9, 10 and 13 of Bessa, Dutra & Kreuzer (2008),
written straight from the paper. It is what the fixed-point firmware is judged against, so
it shares no code with it.

Per control step, in this order (the firmware follows the same order):
  z~ = z - z_d,  z~' = z' - z_d',  s = z~' + lambda z~
  Psi = fuzzy memberships of s (Eq. 9 partition),  d^ = D^ . Psi
  a_r = z_d'' - lambda z~'
  K   = m^ mu eta + varsigma z'^2 + delta + |d^| + m^ (mu - 1) |a_r|         (Eq. 18)
  u   = c^ z'|z'| + d^ + m^ a_r - K sat(s / phi)                            (Eq. 17, 13)
  D^ <- D^ - gamma s Psi dt     (Eq. 10, explicit Euler, in the force form's sign: Eq. 10 is
                                 written for a controller that subtracts d^, Eq. 17 adds it,
                                 so the sign flips; with the other sign the estimate runs away)
gamma = 0 leaves D^ at zero: the classical sliding mode controller.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from afsmc.controller import ControlInput, ControlOutput
from afsmc.scenario import ControllerParams, Scenario


def memberships(s: float, centers: Sequence[float]) -> list[float]:
    """Triangles in the interior, shoulders at both ends; each triangle's feet on its
    neighbours' centres, so at most two are non-zero and they sum to one."""
    n = len(centers)
    w = [0.0] * n
    if s <= centers[0]:
        w[0] = 1.0
        return w
    if s >= centers[-1]:
        w[-1] = 1.0
        return w
    for r in range(n - 1):
        lo, hi = centers[r], centers[r + 1]
        if lo <= s < hi:
            w[r] = (hi - s) / (hi - lo)
            w[r + 1] = 1.0 - w[r]
            return w
    raise AssertionError("unreachable: centres are strictly increasing")


def sat(x: float) -> float:
    return max(-1.0, min(1.0, x))


class FloatController:
    """AFSMC in float64. `FloatController(scenario)`; gamma = 0 gives the classical SMC."""

    def __init__(self, scenario: Scenario | ControllerParams, dt_s: float | None = None) -> None:
        if isinstance(scenario, Scenario):
            self.p = scenario.controller
            self.dt_s = scenario.sim.control_dt_s if dt_s is None else dt_s
        else:
            if dt_s is None:
                raise ValueError("dt_s is required with bare ControllerParams")
            self.p = scenario
            self.dt_s = dt_s
        self.name = "float"
        self._smooth = sat if self.p.smoothing == "sat" else math.tanh
        self.D = [0.0] * len(self.p.centers)

    def step(self, inp: ControlInput) -> ControlOutput:
        p = self.p
        e = inp.z_m - inp.z_d_m
        e_dot = inp.z_dot_m_s - inp.z_d_dot_m_s
        s = e_dot + p.lambda_ * e
        psi = memberships(s, p.centers)
        d_hat = sum(D * w for D, w in zip(self.D, psi))
        a_r = inp.z_d_ddot_m_s2 - p.lambda_ * e_dot
        v = inp.z_dot_m_s
        K = (p.mass_hat_kg * p.mu * p.eta + p.drag_bound * v * v + p.delta_N + abs(d_hat)
             + p.mass_hat_kg * (p.mu - 1.0) * abs(a_r))
        u = p.drag_hat * v * abs(v) + d_hat + p.mass_hat_kg * a_r - K * self._smooth(s / p.phi)
        if p.gamma != 0.0:
            g = p.gamma * s * self.dt_s
            self.D = [D - g * w for D, w in zip(self.D, psi)]
        return ControlOutput(u_N=u, s_m_s=s, d_hat_N=d_hat, K_N=K)

    def close(self) -> None:
        pass
