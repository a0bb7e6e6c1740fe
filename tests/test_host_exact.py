"""The host package on small cases whose answers are known by hand: the closed loop's
bookkeeping (what the trace records at each control time, the zero-order hold over the plant
steps), the metrics on synthetic traces, the disturbance and the reference at given times,
and the scenario validation's edges."""

from __future__ import annotations

import copy
import hashlib
import math
import tomllib
from fractions import Fraction

import numpy as np
import pytest

from afsmc.controller import ControlInput, ControlOutput
from afsmc.disturbance import Disturbance
from afsmc.errors import ScenarioError
from afsmc.metrics import compute_metrics, late_window, remark1_region
from afsmc.reference import FloatController, memberships, sat
from afsmc.scenario import (ConstantDisturbance, CosineReference, SineDisturbance,
                            StepDisturbance, parse_scenario, reference_at)
from afsmc.sim import Trace, run_closed_loop
from afsmc.plant import HeavePlant
from importlib import resources

BASE = tomllib.loads((resources.files("afsmc") / "scenarios" / "paper-known.toml").read_text())


def scenario(**changes):
    """paper-known with dotted-key changes, e.g. scenario(**{"sim.duration_s": 1.0})."""
    data = copy.deepcopy(BASE)
    for key, value in changes.items():
        node = data
        *path, last = key.split(".")
        for p in path:
            node = node.setdefault(p, {})
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
    return parse_scenario(data, "test.toml")


# ---------------------------------------------------------------- the closed loop


class Scripted:
    """Answers a given thrust per step and records what it was asked."""

    name = "scripted"

    def __init__(self, thrusts):
        self.thrusts = list(thrusts)
        self.inputs = []

    def step(self, inp):
        self.inputs.append(inp)
        u = self.thrusts[len(self.inputs) - 1]
        return ControlOutput(u_N=u, s_m_s=0.5 * u, d_hat_N=0.25 * u, K_N=2.0 * u, u_raw=int(u))

    def close(self):
        pass


def _free_fall_scenario(n_steps=6, **extra):
    """No drag, mass 2 kg, a constant reference: the plant is z'' = (u - d) / m, which RK4
    integrates exactly (a quadratic in t over each step)."""
    return scenario(**{"sim.duration_s": n_steps / 500.0, "plant.mass_kg": 2.0,
                       "plant.drag_coeff": 0.0, "reference": {"kind": "constant", "depth_m": 0.25},
                       "disturbance.components": [], "initial.depth_m": 0.0,
                       "initial.velocity_m_s": 0.0, **extra})


def test_loop_holds_each_thrust_over_two_plant_steps_and_records_the_state_before_it():
    sc = _free_fall_scenario()
    thrusts = [4.0, -2.0, 0.0, 6.0, 1.0, 3.0]
    ctl = Scripted(thrusts)
    tr = run_closed_loop(sc, ctl)
    dt = Fraction(1, 500)
    z, v = Fraction(0), Fraction(0)
    for k, u in enumerate(thrusts):
        assert tr.t[k] == pytest.approx(float(k * dt), abs=1e-15)
        assert tr.z[k] == pytest.approx(float(z), abs=1e-15)
        assert tr.velocity[k] == pytest.approx(float(v), abs=1e-15)
        inp = ctl.inputs[k]
        assert (inp.t_s, inp.z_m, inp.z_dot_m_s) == (tr.t[k], tr.z[k], tr.velocity[k])
        a = Fraction(u) / 2
        z, v = z + v * dt + a * dt * dt / 2, v + a * dt
    assert list(tr.u) == thrusts and tr.u_raw == [int(u) for u in thrusts]
    assert list(tr.s) == [0.5 * u for u in thrusts]
    assert list(tr.d_hat) == [0.25 * u for u in thrusts]
    assert list(tr.K) == [2.0 * u for u in thrusts]
    assert list(tr.z_d) == [0.25] * 6
    assert tr.error == pytest.approx([float(x) - 0.25 for x in tr.z], abs=1e-15)
    assert list(tr.z_d_dot) == [0.0] * 6 and list(tr.z_d_ddot) == [0.0] * 6


def test_loop_records_d_at_the_control_time_not_a_plant_step_later():
    """A 3 N step at t = 10.5 ms, between two control samples (10 and 12 ms) and just after
    the plant step at 10 ms: the trace's d is 0 at 10 ms and 3 N from 12 ms."""
    sc = _free_fall_scenario(n_steps=8, **{"disturbance.components": [
        {"kind": "step", "time_s": 0.0105, "amplitude_N": 3.0}]})
    tr = run_closed_loop(sc, Scripted([0.0] * 8))
    assert list(tr.d) == [0.0] * 6 + [3.0, 3.0]
    # and the plant felt it from 10.5 ms on: z'' = -d / m = -1.5 m/s^2
    assert tr.velocity[5] == 0.0 and tr.velocity[6] < 0.0


def test_loop_feeds_the_controller_the_reference_at_each_control_time():
    sc = _free_fall_scenario(n_steps=4, reference={"kind": "cosine", "amplitude_m": 0.5,
                                                   "omega_rad_s": 2.0})
    ctl = Scripted([0.0] * 4)
    tr = run_closed_loop(sc, ctl)
    for k, inp in enumerate(ctl.inputs):
        t = k / 500.0
        assert inp.z_d_m == pytest.approx(0.5 * (1 - math.cos(2 * t)), abs=1e-15)
        assert inp.z_d_dot_m_s == pytest.approx(1.0 * math.sin(2 * t), abs=1e-15)
        assert inp.z_d_ddot_m_s2 == pytest.approx(2.0 * math.cos(2 * t), abs=1e-15)
        assert tr.z_d_dot[k] == inp.z_d_dot_m_s and tr.z_d_ddot[k] == inp.z_d_ddot_m_s2


def test_plant_acceleration_is_u_minus_drag_minus_d_over_m():
    p = HeavePlant(4.0, 10.0, lambda t: 2.0 + t)
    assert p.acceleration(1.0, -0.5, 7.0) == pytest.approx((7.0 + 10.0 * 0.25 - 3.0) / 4.0)
    assert p.acceleration(0.0, 0.5, 7.0) == pytest.approx((7.0 - 10.0 * 0.25 - 2.0) / 4.0)


# ---------------------------------------------------------------- disturbance and reference


def test_disturbance_components_at_given_times():
    comps = (SineDisturbance(2.0, 0.25, 0.5), StepDisturbance(1.0, -3.0),
             StepDisturbance(2.0, 0.5), ConstantDisturbance(0.75), ConstantDisturbance(-0.25))
    d = Disturbance(comps, 10.0, 1e-3)
    for t in (0.0, 0.999, 1.0, 1.5, 2.0, 3.0):
        want = 2.0 * math.sin(2 * math.pi * 0.25 * t + 0.5) + 0.5
        want += -3.0 if t >= 1.0 else 0.0
        want += 0.5 if t >= 2.0 else 0.0
        assert d(t) == pytest.approx(want, abs=1e-15), t


def test_reference_at_given_times():
    ref = CosineReference(0.5, math.pi / 10)
    assert reference_at(ref, 0.0) == (0.0, 0.0, pytest.approx(0.5 * (math.pi / 10) ** 2))
    z, zd, zdd = reference_at(ref, 5.0)                    # a quarter period
    assert z == pytest.approx(0.5) and zd == pytest.approx(0.05 * math.pi)
    assert zdd == pytest.approx(0.0, abs=1e-17)
    z, zd, zdd = reference_at(ref, 10.0)                   # half a period
    assert z == pytest.approx(1.0) and zd == pytest.approx(0.0, abs=1e-16)
    assert zdd == pytest.approx(-0.5 * (math.pi / 10) ** 2)


# ---------------------------------------------------------------- the float reference


def test_reference_partition_weights_by_hand():
    c = (-5e-3, -1e-3, -0.5e-3, 0.0, 0.5e-3, 1e-3, 5e-3)
    assert memberships(-1.0, c) == [1.0, 0, 0, 0, 0, 0, 0]
    assert memberships(-5e-3, c) == [1.0, 0, 0, 0, 0, 0, 0]
    assert memberships(5e-3, c) == [0, 0, 0, 0, 0, 0, 1.0]
    assert memberships(2e-3, c)[5:] == pytest.approx([0.75, 0.25])
    assert memberships(-4e-3, c)[:2] == pytest.approx([0.75, 0.25])
    assert memberships(0.0, c)[3] == 1.0
    assert (sat(-2.0), sat(-0.25), sat(0.5), sat(3.0)) == (-1.0, -0.25, 0.5, 1.0)


def test_reference_adapts_against_s_and_uses_the_old_estimate_in_u():
    sc = scenario(**{"controller.mu": 1.0})
    ctl = FloatController(sc)
    # z~ = 0, z~' = 2 mm/s: s = 2e-3 (weights 0.75, 0.25 on sets 5 and 6), a_r = -1.2e-3
    out = ctl.step(ControlInput(0.0, 0.1, 0.002, 0.1, 0.0, 0.0))
    assert out.d_hat_N == 0.0
    assert out.K_N == pytest.approx(50 * 0.1 + 5.0)
    assert out.u_N == pytest.approx(250 * 4e-6 + 50 * -1.2e-3 - 10.0 * 0.2)
    g = 150 * 2e-3 * 0.002
    assert ctl.D == pytest.approx([0, 0, 0, 0, 0, -0.75 * g, -0.25 * g])
    out2 = ctl.step(ControlInput(0.002, 0.1, 0.002, 0.1, 0.0, 0.0))
    dh = -0.75 * g * 0.75 - 0.25 * g * 0.25
    assert out2.d_hat_N == pytest.approx(dh)
    assert out2.K_N == pytest.approx(10.0 + abs(dh))
    assert out2.u_N == pytest.approx(250 * 4e-6 + dh + 50 * -1.2e-3 - (10.0 + abs(dh)) * 0.2)


def test_reference_k_has_the_mu_and_varsigma_terms():
    sc = scenario(**{"controller.mu": 1.5, "controller.drag_bound": 20.0, "controller.gamma": 0.0})
    ctl = FloatController(sc)
    out = ctl.step(ControlInput(0.0, 0.0, -0.1, 0.0, 0.0, 0.3))     # z~' = -0.1, a_r = 0.36
    assert out.K_N == pytest.approx(50 * 1.5 * 0.1 + 20 * 0.01 + 5.0 + 50 * 0.5 * 0.36)
    assert ctl.D == [0.0] * 7


# ---------------------------------------------------------------- metrics on synthetic traces


def _trace(t, error, u, velocity=None, z_d_dot=None, d_hat=None, d=None, u_raw=()):
    n = len(t)
    z = np.zeros(n)
    arr = lambda x: np.asarray(x if x is not None else [0.0] * n, dtype=float)  # noqa: E731
    return Trace(t=arr(t), z=z, z_d=z, error=arr(error), velocity=arr(velocity), u=arr(u),
                 s=z, d_hat=arr(d_hat), d=arr(d), K=z, z_d_dot=arr(z_d_dot), z_d_ddot=z,
                 u_raw=list(u_raw), wall_s=0.5)


def test_metrics_of_a_four_sample_trace():
    sc = scenario(**{"sim.duration_s": 1.0})
    tr = _trace(t=[0.0, 0.25, 0.5, 0.75], error=[0.003, -0.004, 0.002, -0.001],
                u=[1.0, -2.0, 3.0, 3.0], d_hat=[0.0, 5.0, 1.0, 2.0], d=[9.0, 0.0, 0.0, -1.0])
    m = compute_metrics(tr, sc, "ctl", "inprocess")
    assert m["control_steps"] == 4 and m["duration_s"] == 1.0
    assert m["rms_error_m"] == pytest.approx(math.sqrt((9 + 16 + 4 + 1) / 4) * 1e-3, rel=1e-12)
    assert m["max_error_m"] == pytest.approx(0.004, rel=1e-12)
    assert m["max_error_late_m"] == pytest.approx(0.002, rel=1e-12)       # t >= 0.5 s only
    assert m["rms_u_N"] == pytest.approx(math.sqrt((1 + 4 + 9 + 9) / 4), rel=1e-12)
    assert m["max_abs_u_N"] == 3.0
    assert m["u_total_variation_N_per_s"] == pytest.approx((3 + 5 + 0) / 1.0, rel=1e-12)
    assert m["rms_dhat_error_N"] == pytest.approx(math.sqrt((1 + 9) / 2), rel=1e-12)
    assert m["rms_d_N"] == pytest.approx(math.sqrt((0 + 1) / 2), rel=1e-12)
    assert m["wall_s"] == 0.5 and m["realtime_factor"] == pytest.approx(2.0)
    assert (m["scenario"], m["controller"], m["transport"], m["gamma"]) == (
        "paper-known", "ctl", "inprocess", 150.0)
    assert "u_sha256" not in m


def test_total_variation_is_per_second_of_the_run():
    sc = scenario(**{"sim.duration_s": 4.0})
    tr = _trace(t=[0.0, 1.0, 2.0, 3.0], error=[0.0] * 4, u=[0.0, -1.0, 1.0, -1.0])
    assert compute_metrics(tr, sc, "c", "t")["u_total_variation_N_per_s"] == pytest.approx(5 / 4)


def test_metrics_with_a_given_wall_time_and_raw_words():
    sc = scenario(**{"sim.duration_s": 1.0})
    tr = _trace(t=[0.0, 0.5], error=[0.0, 0.0], u=[0.0, 0.0], u_raw=[1, -1])
    m = compute_metrics(tr, sc, "c", "t", wall_s=0.25)
    assert m["wall_s"] == 0.25 and m["realtime_factor"] == pytest.approx(4.0)
    # int32 little-endian words 1 and -1
    assert m["u_sha256"] == hashlib.sha256(bytes([1, 0, 0, 0, 255, 255, 255, 255])).hexdigest()
    assert compute_metrics(tr, sc, "c", "t", wall_s=0.0)["realtime_factor"] == math.inf


def test_late_window_is_the_second_half_from_its_first_sample():
    tr = _trace(t=[0.0, 0.499, 0.5, 0.9], error=[0] * 4, u=[0] * 4)
    assert list(late_window(tr, 1.0)) == [False, False, True, True]


@pytest.mark.parametrize("edot,entered,entry,exits", [
    # 2 phi = 0.02 m/s; |z~'| = 1.5 phi is inside the region (not inside |z~'| <= phi)
    ([0.03, 0.015, -0.019, 0.021, 0.0], True, 0.25, 1),
    ([0.03, 0.02, -0.02, 0.0201, 0.0], True, 0.25, 1),         # the edge 2 phi is inside
    ([0.015, 0.015, 0.015, 0.015, 0.015], True, 0.0, 0),
    ([0.03, 0.03, 0.03, 0.03, 0.03], False, None, 0),
])
def test_remark1_region_on_z_tilde_dot(edot, entered, entry, exits):
    sc = scenario()                                   # phi = 0.01, lambda = 0.6
    tr = _trace(t=[0.0, 0.25, 0.5, 0.75, 1.0], error=[0.001] * 5, u=[0.0] * 5, velocity=edot)
    r = remark1_region(tr, sc)
    assert r == {"remark1_entered": entered, "remark1_entry_s": entry, "remark1_exits": exits}


def test_remark1_region_on_z_tilde_and_the_velocity_error():
    """|z~| <= phi / lambda = 1/60 m; z~' is the velocity minus z_d'."""
    sc = scenario()
    lim = 0.01 / 0.6
    tr = _trace(t=[0.0, 0.25, 0.5, 0.75], error=[0.02, -lim, lim * 0.999, -0.017], u=[0.0] * 4,
                velocity=[0.0, 0.5, 0.5, 0.5], z_d_dot=[0.0, 0.5, 0.49, 0.5])
    r = remark1_region(tr, sc)
    assert r == {"remark1_entered": True, "remark1_entry_s": 0.25, "remark1_exits": 1}


# ---------------------------------------------------------------- scenario validation edges


@pytest.mark.parametrize("key,value,needle", [
    ("controller.centers", [-5e-3, -1e-3, -1e-3, 0.0, 0.5e-3, 1e-3, 5e-3], "strictly increasing"),
    ("controller.centers", [-5e-3, -1e-3, -0.5e-3, 0.0, 0.5e-3, 5e-3, 5e-3], "strictly increasing"),
    ("controller.centers", [0.0, 0.0], "strictly increasing"),
    ("controller.centers", [1e-3, 0.0], "strictly increasing"),
    ("controller.centers", [0.0], "at least 2"),
    ("sim.duration_s", 100000.001, "<= 100000"),
    ("sim.duration_s", 150000.0, "<= 100000"),
    ("sim.duration_s", 0.00199, r"shorter than one control period \(0.002 s\), got 0.00199"),
    ("sim.duration_s", 0.0, "must be > 0"),
    ("sim.plant_rate_hz", 0, "must be > 0"),
    ("sim.control_rate_hz", 0, "must be > 0"),
    ("sim.control_rate_hz", 300, "whole multiple"),
    ("plant.mass_kg", 0.0, "must be > 0"),
    ("plant.drag_coeff", -1e-9, "must be >= 0"),
    ("controller.mass_hat_kg", 0.0, "must be > 0"),
    ("controller.drag_hat", -1e-9, "must be >= 0"),
    ("controller.mu", 0.9999, "must be >= 1"),
    ("controller.drag_bound", -1e-9, "must be >= 0"),
    ("controller.delta_N", -1e-9, "must be >= 0"),
    ("controller.eta", -1e-9, "must be >= 0"),
    ("controller.gamma", -1e-9, "must be >= 0"),
    ("controller.lambda", 0.0, "must be > 0"),
    ("controller.phi", 0.0, "must be > 0"),
    ("controller.smoothing", "sign", "unknown smoothing"),
    ("controller.gamma", True, "expected a number"),
    ("sim.plant_rate_hz", 1000.0, "expected an integer"),
    ("disturbance.components", [{"kind": "sine", "amplitude_N": 1.0, "frequency_hz": -1e-9}],
     "must be >= 0"),
    ("disturbance.components", [{"kind": "noise", "std_N": -1e-9, "cutoff_hz": 1.0, "seed": 1}],
     "must be >= 0"),
    ("disturbance.components", [{"kind": "noise", "std_N": 1.0, "cutoff_hz": 0.0, "seed": 1}],
     "must be > 0"),
    ("controller.lambda", 9.99e-7, "must be within 1e-06 .. 1e\\+06"),
    ("controller.phi", 9.99e-10, "must be within 1e-09 .. 1e\\+06"),
    ("sim.duration_s", 20000.002, "more than 2e\\+07"),
])
def test_scenario_refuses_just_beyond_each_bound(key, value, needle):
    with pytest.raises(ScenarioError, match=needle) as exc:
        scenario(**{key: value})
    assert key.split(".")[0] in str(exc.value)


@pytest.mark.parametrize("key,value", [
    ("controller.centers", [-1e-9, 0.0]),
    ("controller.centers", [0.0, 5e-324]),
    ("sim.duration_s", 20000.0),                        # 2e7 plant steps: the longest run
    ("sim.duration_s", 0.002),                          # exactly one control period
    ("sim.control_rate_hz", 1000),
    ("sim.control_rate_hz", 250),
    ("plant.drag_coeff", 0.0),
    ("controller.drag_hat", 0.0),
    ("controller.mu", 1.0),
    ("controller.drag_bound", 0.0),
    ("controller.delta_N", 0.0),
    ("controller.eta", 0.0),
    ("controller.gamma", 0.0),
    ("controller.lambda", 1e-6),                        # the hardening bounds (issue 9)
    ("controller.phi", 1e-9),
    ("controller.smoothing", "tanh"),
    ("controller.smoothing", None),                     # default: sat
    ("disturbance.components", [{"kind": "sine", "amplitude_N": 1.0, "frequency_hz": 0.0}]),
    ("disturbance.components", [{"kind": "noise", "std_N": 0.0, "cutoff_hz": 1e-9, "seed": 1}]),
])
def test_scenario_accepts_each_bound_itself(key, value):
    sc = scenario(**{key: value})
    if key == "sim.duration_s":
        assert sc.sim.duration_s == value and sc.sim.control_steps == round(value * 500)
    if key == "controller.smoothing":
        assert sc.controller.smoothing == (value or "sat")
    if key == "controller.centers":
        assert sc.controller.centers == tuple(value)


def test_scenario_rates_give_the_substeps_and_periods():
    sc = scenario(**{"sim.plant_rate_hz": 2000, "sim.control_rate_hz": 250, "sim.duration_s": 0.5})
    assert sc.sim.substeps == 8 and sc.sim.control_steps == 125
    assert sc.sim.plant_dt_s == 1 / 2000 and sc.sim.control_dt_s == 1 / 250


def test_initial_depth_defaults_to_the_reference_start():
    sc = scenario(**{"initial.depth_m": None, "reference": {"kind": "constant", "depth_m": 3.5}})
    assert sc.initial.depth_m == 3.5 and sc.initial.velocity_m_s == 0.0


def test_metrics_of_an_empty_trace_are_zero():
    sc = scenario(**{"sim.duration_s": 1.0})
    m = compute_metrics(_trace(t=[], error=[], u=[]), sc, "c", "t")
    for key in ("rms_error_m", "max_error_m", "max_error_late_m", "rms_u_N", "max_abs_u_N",
                "u_total_variation_N_per_s", "rms_dhat_error_N", "rms_d_N"):
        assert m[key] == 0.0, key
    assert m["control_steps"] == 0 and m["remark1_entered"] is False


def test_late_window_metrics_of_a_trace_that_ends_before_it_are_zero():
    sc = scenario(**{"sim.duration_s": 10.0})
    tr = _trace(t=[0.0, 1.0], error=[0.5, -0.25], u=[2.0, -1.0], d_hat=[1.0, 1.0])
    m = compute_metrics(tr, sc, "c", "t")
    assert m["max_error_late_m"] == 0.0 and m["rms_dhat_error_N"] == 0.0
    assert m["max_error_m"] == 0.5 and m["max_abs_u_N"] == 2.0


def test_rk4_step_on_a_state_dependent_ode_is_the_fourth_order_taylor_polynomial():
    """z'' = -z: for a linear system one RK4 step is exp(hA) cut after h^4, here
    z1 = c z0 + s v0, v1 = c v0 - s z0 with c = 1 - h^2/2 + h^4/24, s = h - h^3/6."""
    from afsmc.plant import rk4_step

    for h in (0.1, 0.25, -0.2):
        for z0, v0 in ((1.0, 0.0), (1.0, 0.5), (-0.3, 2.0)):
            c, s = 1 - h**2 / 2 + h**4 / 24, h - h**3 / 6
            z, v = rk4_step(lambda t, z, v: (v, -z), 0.0, z0, v0, h)
            assert z == pytest.approx(c * z0 + s * v0, abs=1e-14)
            assert v == pytest.approx(c * v0 - s * z0, abs=1e-14)
    # time enters at t, t + h/2 and t + h: z' = t from z(1) = 0 is exactly (t^2 - 1) / 2
    z, v = rk4_step(lambda t, z, v: (t, 0.0), 1.0, 0.0, 5.0, 0.5)
    assert (z, v) == (pytest.approx(0.5 * (1.5**2 - 1.0)), 5.0)


def test_plant_state_has_fixed_fields():
    p = HeavePlant(1.0, 0.0, lambda t: 0.0)
    with pytest.raises(AttributeError):
        p.velocity = 1.0                     # a typo of v_m_s is an error, not a new field


def test_noise_disturbance_is_the_documented_filtered_sequence_interpolated():
    """y0 = w0, y_k = a y_(k-1) + sqrt(1 - a^2) w_k on a grid of half the plant step, with
    a = exp(-2 pi f_c dt) and w the seed's standard normal stream; d = std y, linear between
    grid points."""
    from afsmc.scenario import NoiseDisturbance

    d = Disturbance((NoiseDisturbance(2.0, 5.0, 7),), 1.0, 1e-3)
    dt = 5e-4
    a = math.exp(-2 * math.pi * 5.0 * dt)
    g = math.sqrt(1 - a * a)
    w = np.random.default_rng(7).standard_normal(4)
    y0 = w[0]
    y1 = a * y0 + g * w[1]
    y2 = a * y1 + g * w[2]
    assert d(0.0) == pytest.approx(2 * y0, abs=1e-12)
    assert d(dt) == pytest.approx(2 * y1, abs=1e-12)
    assert d(2 * dt) == pytest.approx(2 * y2, abs=1e-12)
    assert d(0.5 * dt) == pytest.approx(y0 + y1, abs=1e-12)
    assert d(0.25 * dt) == pytest.approx(2 * (0.75 * y0 + 0.25 * y1), abs=1e-12)
    assert math.isfinite(d(1.0 + 1e-3))                  # the last RK4 stage of a run


@pytest.mark.parametrize("key", [
    "sim.duration_s", "sim.plant_rate_hz", "sim.control_rate_hz", "plant.mass_kg",
    "plant.drag_coeff", "controller.mass_hat_kg", "controller.drag_hat", "controller.mu",
    "controller.drag_bound", "controller.delta_N", "controller.lambda", "controller.eta",
    "controller.phi", "controller.gamma", "controller.centers", "reference.amplitude_m",
    "reference.omega_rad_s"])
def test_scenario_refuses_each_missing_required_key_by_name(key):
    with pytest.raises(ScenarioError, match="missing required key") as exc:
        scenario(**{key: None})
    assert key in str(exc.value)


@pytest.mark.parametrize("table", ["sim", "plant", "controller", "reference"])
def test_scenario_refuses_each_missing_required_table(table):
    with pytest.raises(ScenarioError, match="missing required table"):
        scenario(**{table: None})


def test_scenario_optional_keys_take_their_defaults():
    sc = scenario(**{"controller.smoothing": None, "initial.velocity_m_s": None,
                     "disturbance": None, "description": None})
    assert sc.controller.smoothing == "sat" and sc.initial.velocity_m_s == 0.0
    assert sc.disturbance == () and sc.description == ""


def test_scenario_values_are_frozen():
    import dataclasses as dc

    sc = scenario()
    for part, field in ((sc, "name"), (sc.sim, "duration_s"), (sc.plant, "mass_kg"),
                        (sc.controller, "gamma"), (sc.reference, "amplitude_m"),
                        (sc.disturbance[0], "amplitude_N"), (sc.initial, "depth_m")):
        with pytest.raises(dc.FrozenInstanceError):
            setattr(part, field, 1.0)


def test_sine_disturbance_phase_defaults_to_zero():
    sc = scenario(**{"disturbance.components": [
        {"kind": "sine", "amplitude_N": 2.0, "frequency_hz": 0.5}]})
    assert sc.disturbance[0].phase_rad == 0.0
    assert Disturbance(sc.disturbance, 1.0, 1e-3)(0.5) == pytest.approx(2.0 * math.sin(0.5 * math.pi))


def test_float_reference_needs_a_period_with_bare_parameters():
    sc = scenario()
    with pytest.raises(ValueError, match="dt_s"):
        FloatController(sc.controller)
    ctl = FloatController(sc.controller, dt_s=0.004)
    assert ctl.dt_s == 0.004 and FloatController(sc).dt_s == 0.002
    assert FloatController(sc, dt_s=0.01).dt_s == 0.01


# ---------------------------------------------------------------- the SI <-> raw conversion


def test_parameter_conversion_accepts_exactly_the_int32_range():
    from afsmc.firmware import ConversionError, convert

    assert convert._param("x", -2147.483648, 1e6) == -(1 << 31)
    assert convert._param("x", 2147.483647, 1e6) == (1 << 31) - 1
    for v in (2147.4836475, -2147.4836485, 1e300):
        with pytest.raises(ConversionError, match="outside the firmware format"):
            convert._param("x", v, 1e6)
    with pytest.raises(ConversionError, match="not finite"):
        convert._param("x", math.inf, 1e6)


@pytest.mark.parametrize("rate,us", [(500, 2000), (3, 333333), (2e6 / 3, 2), (1e6, 1), (1, 1_000_000),
                                     (1.0e6 / 1_000_000.4, 1_000_000), (2.5e6, None), (0.999999, None)])
def test_control_period_is_the_rounded_period_within_1_us_to_1_s(rate, us):
    from afsmc.firmware import ConversionError, convert

    if us is None:
        with pytest.raises(ConversionError, match="1..1000000 us"):
            convert.control_period_us(rate)
    else:
        assert convert.control_period_us(rate) == us


def test_raw_output_words_to_si():
    from afsmc.firmware import convert

    assert convert.d_hat_q32_N((1 << 32) * 10**6) == 1.0
    assert convert.d_hat_q32_N(-(1 << 31) * 10**6) == -0.5
    assert convert.thrust_N(-2_500_000) == -2.5 and convert.force_N(1) == 1e-6
    assert convert.s_m_s(16) == 1e-6


def test_a_trace_without_raw_words_or_wall_time_has_none():
    z = np.zeros(1)
    tr = Trace(t=z, z=z, z_d=z, error=z, velocity=z, u=z, s=z, d_hat=z, d=z, K=z, z_d_dot=z,
               z_d_ddot=z)
    assert tr.u_raw == [] and tr.wall_s == 0.0


@pytest.mark.parametrize("bad", ["z", "v"])
def test_closed_loop_stops_when_either_plant_state_is_not_finite(monkeypatch, bad):
    import afsmc.sim as sim
    from afsmc.errors import UserError

    class Diverging(sim.HeavePlant):
        def step(self, u_N, h_s):
            super().step(u_N, h_s)
            if self.steps >= 4:
                if bad == "z":
                    self.z_m = math.inf
                else:
                    self.v_m_s = math.nan

    monkeypatch.setattr(sim, "HeavePlant", Diverging)
    with pytest.raises(UserError, match="diverged at t = 0.002 s"):
        run_closed_loop(_free_fall_scenario(n_steps=10), Scripted([0.0] * 10))


def test_set_overrides_reach_any_depth_and_name_a_scalar_in_the_way():
    from afsmc.errors import UserError
    from afsmc.scenario import apply_overrides

    assert apply_overrides({}, ["x.y.z=1", "x.w=2", "v='a'"]) == {"x": {"y": {"z": 1}, "w": 2},
                                                                  "v": "a"}
    with pytest.raises(UserError, match=r": 'x' is not a table"):   # the part looked up in 1.0
        apply_overrides({"sim": {"duration_s": 1.0}}, ["sim.duration_s.x.y=1"])
    with pytest.raises(UserError, match=r"'sim.duration_s' is not a table"):
        apply_overrides({"sim": {"duration_s": 1.0}}, ["sim.duration_s.x=1"])


def test_reference_adapts_with_gamma_one():
    from afsmc.controller import ControlInput as CI

    sc = scenario(**{"controller.gamma": 1.0})
    ctl = FloatController(sc)
    ctl.step(CI(0.0, 0.1, 0.002, 0.1, 0.0, 0.0))           # s = 2e-3: sets 5 and 6
    g = 1.0 * 2e-3 * 0.002
    assert ctl.D == pytest.approx([0, 0, 0, 0, 0, -0.75 * g, -0.25 * g])


def test_raw_words_are_frozen():
    import dataclasses as dc

    from afsmc.firmware.convert import RawInput

    r = RawInput(1, 2, 3, 4, 5)
    with pytest.raises(dc.FrozenInstanceError):
        r.depth_um = 0
    assert r.as_tuple() == (1, 2, 3, 4, 5)


@pytest.mark.parametrize("kind,key", [("noise", "seed"), ("noise", "std_N"), ("noise", "cutoff_hz"),
                                      ("sine", "amplitude_N"), ("sine", "frequency_hz"),
                                      ("step", "time_s"), ("step", "amplitude_N"),
                                      ("constant", "value_N")])
def test_scenario_refuses_a_disturbance_component_without_a_required_key(kind, key):
    full = {"noise": {"std_N": 1.0, "cutoff_hz": 1.0, "seed": 1},
            "sine": {"amplitude_N": 1.0, "frequency_hz": 1.0},
            "step": {"time_s": 1.0, "amplitude_N": 1.0}, "constant": {"value_N": 1.0}}[kind]
    comp = {"kind": kind, **{k: v for k, v in full.items() if k != key}}
    with pytest.raises(ScenarioError, match="missing required key") as exc:
        scenario(**{"disturbance.components": [comp]})
    assert f"disturbance.components[0].{key}" in str(exc.value)


def test_a_scenario_file_is_read_by_path_whatever_its_name(tmp_path):
    import tomllib as _t  # noqa: F401
    from afsmc.errors import UserError
    from afsmc.scenario import load_scenario

    text = (resources.files("afsmc") / "scenarios" / "paper-known.toml").read_text()
    p = tmp_path / "case.txt"                      # an existing file without .toml
    p.write_text(text)
    assert load_scenario(str(p)).controller.gamma == 150.0
    with pytest.raises(UserError, match="cannot read scenario"):
        load_scenario(str(tmp_path / "missing.toml"))
    with pytest.raises(UserError, match="cannot read scenario"):
        load_scenario(str(tmp_path / "dir" / "missing"))   # a "/" makes it a path
    with pytest.raises(UserError, match="unknown scenario"):
        load_scenario("no-such-bundled-name")


# ---------------------------------------------------------------- the hardening bounds (issue 9)


@pytest.mark.parametrize("changes", [
    {"sim.control_rate_hz": 10_000, "sim.plant_rate_hz": 10_000},    # a 100 us period
    {"sim.control_rate_hz": 1, "sim.plant_rate_hz": 100_000},
    {"initial.depth_m": 1.0e5},
    {"reference": {"kind": "constant", "depth_m": 1.0e5}, "initial.depth_m": 0.0},
    {"controller.mu": 1.0e3},
    {"controller.eta": 1.0e6},
    {"controller.mass_hat_kg": 1.0e7},
    {"controller.gamma": 1.0e12},
    {"controller.phi": 1.0e6},
    {"disturbance.components": [{"kind": "noise", "std_N": 1.0, "cutoff_hz": 1.0,
                                 "seed": 2**64 - 1}]},
])
def test_scenario_accepts_each_hardening_bound_itself(changes):
    sc = scenario(**{"sim.duration_s": 1.0, **changes})
    assert sc.sim.duration_s == 1.0


@pytest.mark.parametrize("changes,key,needle", [
    ({"sim.control_rate_hz": 10_001, "sim.plant_rate_hz": 20_002}, "sim.control_rate_hz",
     "must be <= 10000 Hz"),
    ({"sim.control_rate_hz": 1, "sim.plant_rate_hz": 100_001}, "sim.plant_rate_hz",
     "must be <= 100000 Hz, got 100001"),
    ({"initial.depth_m": 100_000.5}, "initial.depth_m", "100000"),
    ({"reference": {"kind": "constant", "depth_m": 100_000.5}, "initial.depth_m": 0.0},
     "reference.depth_m", "100000"),
    ({"controller.mu": 1000.5}, "controller.mu", r"must be within 1 \.\. 1000, got 1000.5"),
    ({"controller.eta": 1_000_000.5}, "controller.eta", r"must be within 0 \.\. 1e\+06"),
    ({"controller.mass_hat_kg": 10_000_001.0}, "controller.mass_hat_kg", r"within 1e-09 \.\. 1e\+07"),
    ({"controller.gamma": 1.000001e12}, "controller.gamma", r"within 0 \.\. 1e\+12"),
    ({"controller.phi": 1_000_000.5}, "controller.phi", r"within 1e-09 \.\. 1e\+06"),
    ({"disturbance.components": [{"kind": "noise", "std_N": 1.0, "cutoff_hz": 1.0,
                                  "seed": 2**64}]}, "seed", "seed"),
])
def test_scenario_refuses_just_beyond_each_hardening_bound(changes, key, needle):
    with pytest.raises(ScenarioError, match=needle) as exc:
        scenario(**{"sim.duration_s": 1.0, **changes})
    assert key in str(exc.value)


def test_a_long_value_is_cut_to_60_characters_in_the_error():
    """repr([1.0] * 30) is 150 characters: the message shows its first 57 and '...'."""
    with pytest.raises(ScenarioError) as exc:
        scenario(**{"controller.gamma": [1.0] * 30})
    want = "expected a number, got list [" + "1.0, " * 11 + "1..."
    assert str(exc.value).endswith(want), str(exc.value)


def test_a_toml_integer_too_long_to_read_names_pythons_reason(tmp_path):
    """tomllib raises ValueError for an integer of more than 4300 digits: one line, with
    Python's own reason (not just the exception's name)."""
    from afsmc.errors import UserError
    from afsmc.scenario import load_scenario

    f = tmp_path / "huge.toml"
    f.write_text("name = 'x'\n[sim]\nduration_s = " + "9" * 5000 + "\n")
    with pytest.raises(UserError) as exc:
        load_scenario(str(f))
    msg = str(exc.value)
    assert "\n" not in msg and "not valid TOML: " in msg
    assert "Exceeds the limit (4300 digits) for integer string conversion" in msg, msg


def test_a_number_given_as_an_integer_is_read_as_a_float():
    sc = scenario(**{"sim.duration_s": 2, "controller.gamma": 150})
    assert type(sc.sim.duration_s) is float and sc.sim.duration_s == 2.0
    assert type(sc.controller.gamma) is float and sc.controller.gamma == 150.0


def test_an_integer_too_large_for_a_float64_is_refused_in_one_line():
    """10^400 (401 digits) has no float64: a ScenarioError naming the key and its length."""
    with pytest.raises(ScenarioError, match="number too large for a float64, got an integer "
                                            "of 401 digits") as exc:
        scenario(**{"controller.gamma": 10**400})
    assert "controller.gamma" in str(exc.value)


def test_an_unknown_key_is_named_as_is_up_to_60_characters_then_quoted_and_cut():
    k60, k61 = "k" * 60, "k" * 61
    with pytest.raises(ScenarioError) as exc:
        scenario(**{f"sim.{k60}": 1})
    assert f"sim.{k60}: unknown key" in str(exc.value)
    with pytest.raises(ScenarioError) as exc:
        scenario(**{f"sim.{k61}": 1})
    assert f"sim.'{k60}': unknown key" in str(exc.value)


def test_reference_omega_is_at_most_1e4_rad_s():
    ref = {"kind": "cosine", "amplitude_m": 0.1}
    sc = scenario(**{"reference": {**ref, "omega_rad_s": 1.0e4}})
    assert sc.reference.omega_rad_s == 1.0e4
    with pytest.raises(ScenarioError, match="reference.omega_rad_s"):
        scenario(**{"reference": {**ref, "omega_rad_s": 10_000.5}})


def test_an_override_value_may_itself_hold_an_equals_sign():
    """--set KEY=VALUE splits at the first '=': 'a=b' is not a TOML literal, so it is taken
    as the bare string 'a=b'."""
    from afsmc.scenario import parse_override

    assert parse_override("name=a=b") == (["name"], "a=b")
    assert parse_override("controller.gamma = 2") == (["controller", "gamma"], 2)


# ---------------------------------------------------------------- the divergence bounds


@pytest.mark.parametrize("edge,raises", [
    ({"v": 1500.0}, False), ({"v": -1500.0}, False), ({"e": 1.0e5}, False), ({"e": -1.0e5}, False),
    ({"v": math.nextafter(1500.0, math.inf)}, True), ({"e": math.nextafter(1.0e5, math.inf)}, True),
])
def test_a_state_at_exactly_the_speed_or_length_bound_runs_on_and_just_beyond_it_stops(
        monkeypatch, edge, raises):
    """The bounds are MAX_SPEED_M_S = 1500 m/s (sound in water) and MAX_LENGTH_M = 1e5 m of
    error, both inclusive: the closed loop refuses only a state beyond them."""
    import afsmc.sim as sim
    from afsmc.errors import UserError

    class AtTheEdge(sim.HeavePlant):
        def step(self, u_N, h_s):
            super().step(u_N, h_s)
            if self.steps >= 4:                    # from the second control step on
                self.v_m_s = edge.get("v", 0.0)
                self.z_m = 0.25 + edge.get("e", 0.0)  # the reference is the constant 0.25 m

    monkeypatch.setattr(sim, "HeavePlant", AtTheEdge)
    if raises:
        with pytest.raises(UserError, match="diverged at t = 0.002 s"):
            run_closed_loop(_free_fall_scenario(n_steps=6), Scripted([0.0] * 6))
    else:
        tr = run_closed_loop(_free_fall_scenario(n_steps=6), Scripted([0.0] * 6))
        assert tr.t.size == 6 and tr.velocity[-1] == edge.get("v", 0.0)
        assert tr.error[-1] == edge.get("e", 0.0)


# ---------------------------------------------------------------- sensor-mode metrics


def test_sensor_mode_metrics_of_a_six_sample_trace():
    """t200-bar30's curve: zero thrust from 1464 to 1532 us inclusive (the dead band's edges
    have zero thrust), so the dead-band time counts those samples at 2 ms each."""
    from afsmc.metrics import law_of, sensor_metrics
    from afsmc.scenario import load_scenario

    sc = load_scenario("t200-bar30", [], 0.012)          # late: t >= 6 ms
    assert sc.sim.control_dt_s == 0.002
    t = [0.0, 0.002, 0.004, 0.006, 0.008, 0.010]
    z = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    tr = _trace(t=t, error=[0.0] * 6, u=[0.0, 1.0, 2.0, -1.0, 0.0, 4.0],
                velocity=[0.0, 0.0, 0.0, 0.1, -0.1, 0.2])
    tr.z = z
    tr.sensor = {"depth_est": np.array([9.0, 9.0, 9.0, 1.003, 0.996, 1.0]),
                 "velocity_est": np.array([5.0, 5.0, 5.0, 0.1, 0.1, 0.2]),
                 "esc_us": np.array([1500.0, 1464.0, 1463.0, 1532.0, 1533.0, 1900.0]),
                 "u_delivered": np.array([0.0, 0.0, 2.0, -1.0, 3.0, 4.0])}
    tr.esc_raw = [1500, 1464, 1463, 1532, 1533, 1900]
    m = sensor_metrics(tr, sc)
    assert m["mode"] == "sensor"
    assert m["rms_depth_estimate_error_m"] == pytest.approx(math.sqrt((9e-6 + 16e-6) / 3), rel=1e-9)
    assert m["rms_velocity_estimate_error_m_s"] == pytest.approx(math.sqrt(0.04 / 3), rel=1e-9)
    # |steps| 36 + 1 + 69 + 1 + 367 = 474 us over 0.012 s
    assert m["esc_us_total_variation_per_s"] == pytest.approx(474 / 0.012, rel=1e-12)
    assert m["time_in_deadband_s"] == pytest.approx(3 * 0.002, rel=1e-12)   # 1500, 1464, 1532
    assert m["rms_thrust_tracking_error_N"] == pytest.approx(math.sqrt((1 + 9) / 6), rel=1e-12)
    assert m["esc_sha256"] == hashlib.sha256(b"".join(
        w.to_bytes(2, "little") for w in tr.esc_raw)).hexdigest()
    full = compute_metrics(tr, sc, "fixed", "inprocess")
    assert full["law"] == law_of(sc) == "afsmc" and full["time_in_deadband_s"] == m["time_in_deadband_s"]


@pytest.mark.parametrize("changes,law", [
    ({}, "afsmc"), ({"controller.law": "smc"}, "smc"), ({"controller.gamma": 0.0}, "smc"),
    ({"controller.law": "smc", "controller.gamma": 5.0}, "smc"),
])
def test_the_law_that_ran_is_smc_by_name_or_by_a_zero_gamma(changes, law):
    from afsmc.metrics import law_of

    assert law_of(scenario(**changes)) == law
