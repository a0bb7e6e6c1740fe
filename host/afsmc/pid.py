"""The depth controller users run today, as a baseline: a float64 PID cascade in the style of
ArduSub's depth hold (position P -> velocity PI -> force), with the reference's rate and
acceleration fed forward and the integrator clamped and frozen while the output clamps
(anti-windup). It runs on the same inputs as the AFSMC (in sensor mode: the same estimator's
output), so the comparison is fair. Written from the cascade's equations:

    v_t = z_d' + kp_pos (z_d - z)
    e_v = v_t - z'
    I  <- clamp(I + ki_vel e_v dt, +-i_max)      (not while |u| clamps in e_v's direction)
    a   = z_d'' + kp_vel e_v + I
    u   = clamp(m^ a, +-u_max)

Signs: depth positive down, u positive down (the plant's m z'' = u - ...)."""

from __future__ import annotations

from afsmc.controller import ControlInput, ControlOutput
from afsmc.scenario import Scenario


class PidController:
    name = "pid"

    def __init__(self, scenario: Scenario) -> None:
        self.p = scenario.pid
        self.m = scenario.controller.mass_hat_kg
        self.dt = scenario.sim.control_dt_s
        self.i = 0.0
        self._clamped = 0     # sign of the last clamp (0: none)

    def step(self, inp: ControlInput) -> ControlOutput:
        p = self.p
        v_t = inp.z_d_dot_m_s + p.kp_pos * (inp.z_d_m - inp.z_m)
        e_v = v_t - inp.z_dot_m_s
        if not (self._clamped != 0 and (e_v > 0) == (self._clamped > 0)):
            self.i = max(-p.i_max_m_s2, min(p.i_max_m_s2, self.i + p.ki_vel * e_v * self.dt))
        a = inp.z_d_ddot_m_s2 + p.kp_vel * e_v + self.i
        u = self.m * a
        self._clamped = 1 if u > p.u_max_N else (-1 if u < -p.u_max_N else 0)
        u = max(-p.u_max_N, min(p.u_max_N, u))
        s = e_v  # no sliding variable: the rate error stands in the trace's s column
        return ControlOutput(u_N=u, s_m_s=-s, d_hat_N=self.m * self.i, K_N=0.0)

    def close(self) -> None:
        pass
