"""The float64 reference controller, checked against the paper's equations by hand."""

from __future__ import annotations

import math
import random

import pytest

from afsmc.controller import ControlInput
from afsmc.metrics import compute_metrics
from afsmc.reference import FloatController, memberships
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop

CENTERS = (-5e-3, -1e-3, -0.5e-3, 0.0, 0.5e-3, 1e-3, 5e-3)


def test_partition_has_at_most_two_memberships_summing_to_one():
    rng = random.Random(1)
    points = [rng.uniform(-8e-3, 8e-3) for _ in range(2000)] + list(CENTERS) + [-1.0, 1.0]
    for s in points:
        w = memberships(s, CENTERS)
        assert sum(1 for x in w if x != 0.0) <= 2
        assert sum(w) == pytest.approx(1.0, abs=1e-15)
        assert all(0.0 <= x <= 1.0 for x in w)


def test_partition_is_one_at_each_centre_and_a_shoulder_beyond_the_ends():
    for r, c in enumerate(CENTERS):
        assert memberships(c, CENTERS)[r] == 1.0
    assert memberships(-0.1, CENTERS)[0] == 1.0 and memberships(0.1, CENTERS)[-1] == 1.0
    assert memberships(0.25e-3, CENTERS)[3:5] == pytest.approx([0.5, 0.5])


def test_first_step_matches_eqs_17_and_18_by_hand():
    sc = load_scenario("paper-uncertain")
    c = sc.controller
    ctl = FloatController(sc)
    inp = ControlInput(t_s=0.0, z_m=0.102, z_dot_m_s=0.3, z_d_m=0.1, z_d_dot_m_s=0.299,
                       z_d_ddot_m_s2=0.04)
    e, ed = 0.002, 0.001
    s = ed + c.lambda_ * e
    a_r = 0.04 - c.lambda_ * ed
    K = c.mass_hat_kg * c.mu * c.eta + c.drag_bound * 0.09 + c.delta_N + c.mass_hat_kg * (c.mu - 1) * abs(a_r)
    u = c.drag_hat * 0.09 + c.mass_hat_kg * a_r - K * min(1.0, s / c.phi)
    out = ctl.step(inp)
    assert out.s_m_s == pytest.approx(s, rel=1e-12)
    assert out.K_N == pytest.approx(K, rel=1e-12) and out.d_hat_N == 0.0
    assert out.u_N == pytest.approx(u, rel=1e-12)
    # Adaptation: s = 2.2e-3 lies between 1e-3 and 5e-3 (weights 0.7, 0.3), D^ moves against s.
    w5, w6 = (5e-3 - s) / 4e-3, (s - 1e-3) / 4e-3
    g = c.gamma * s * sc.sim.control_dt_s
    assert ctl.D[5] == pytest.approx(-g * w5) and ctl.D[6] == pytest.approx(-g * w6)
    assert ctl.D[:5] == [0.0] * 5


def test_gamma_zero_never_adapts():
    sc = load_scenario("paper-known", ["controller.gamma=0"])
    ctl = FloatController(sc)
    for k in range(100):
        ctl.step(ControlInput(k * 0.002, 0.01 * k, 0.1, 0.0, 0.0, 0.0))
    assert ctl.D == [0.0] * 7


def test_tanh_smoothing_tracks_like_sat():
    runs = {}
    for smoothing in ("sat", "tanh"):
        sc = load_scenario("paper-known", [f"controller.smoothing={smoothing!r}".replace("'", '"')], 40.0)
        runs[smoothing] = compute_metrics(run_closed_loop(sc, FloatController(sc)), sc, "float", "inprocess")
    assert runs["tanh"]["remark1_exits"] == 0
    assert runs["tanh"]["max_error_late_m"] < 2.0 * runs["sat"]["max_error_late_m"]
    assert runs["tanh"]["max_error_late_m"] != runs["sat"]["max_error_late_m"]
    assert math.isfinite(runs["tanh"]["rms_u_N"])
