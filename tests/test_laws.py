"""The baseline and the comparison of laws (issue 11): the float64 PID cascade (afsmc.pid)
against hand-worked steps, controller.law, `afsmc laws` writing its table, JSON and figure,
and the bundled t200-bar30 scenario."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from afsmc.commands.common import make_controller
from afsmc.controller import ControlInput
from afsmc.errors import ScenarioError, UserError
from afsmc.pid import PidController
from afsmc.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def pid(*overrides: str) -> PidController:
    return PidController(load_scenario("paper-known", ['controller.law="pid"', *overrides]))


def test_pid_step_by_hand_position_p_then_velocity_pi_then_force():
    # kp_pos 3, kp_vel 6, ki_vel 3, m^ 50: z = 0.01 below z_d = 0 at rest:
    # v_t = 3 (0 - 0.01) = -0.03; e_v = -0.03; I = 3 (-0.03) 0.002 = -1.8e-4;
    # a = 6 (-0.03) - 1.8e-4 = -0.18018; u = 50 a = -9.009 N (up)
    c = pid()
    o = c.step(ControlInput(0.0, 0.01, 0.0, 0.0, 0.0, 0.0))
    assert o.u_N == pytest.approx(-9.009)
    # the reference's rate and acceleration are fed forward: on the trajectory, u = m^ z_d''
    c = pid()
    o = c.step(ControlInput(0.0, 0.2, 0.1, 0.2, 0.1, 0.05))
    assert o.u_N == pytest.approx(50 * 0.05)


def test_pid_integrator_is_clamped_and_frozen_while_the_force_clamps():
    c = pid("pid.u_max_N=5.0", "pid.i_max_m_s2=0.2")
    for _ in range(5000):  # far below the target: a saturated demand
        o = c.step(ControlInput(0.0, 1.0, 0.0, 0.0, 0.0, 0.0))
    assert o.u_N == -5.0
    assert abs(c.i) < 0.2  # frozen before the clamp: anti-windup
    c2 = pid("pid.i_max_m_s2=0.2")
    for _ in range(20000):
        c2.step(ControlInput(0.0, 0.001, 0.0, 0.0, 0.0, 0.0))
    assert c2.i == pytest.approx(-0.2)  # the clamp itself


def test_law_keys_are_validated_and_pid_is_float_only():
    with pytest.raises(ScenarioError, match="unknown law 'lqr'"):
        load_scenario("paper-known", ['controller.law="lqr"'])
    with pytest.raises(ScenarioError, match="pid.kp_pos"):
        load_scenario("paper-known", ["pid.kp_pos=0"])
    s = load_scenario("paper-known", ['controller.law="pid"'])
    with pytest.raises(UserError, match="float64 baseline"):
        make_controller("fixed", s)
    smc = make_controller("float", load_scenario("paper-known", ['controller.law="smc"']))
    assert smc.p.gamma == 0.0


def test_bundled_t200_bar30_is_the_sensor_mode_on_the_papers_vehicle():
    s = load_scenario("t200-bar30")
    assert s.sensor_mode and s.sensor.osr == 4096 and s.sensor.rate_hz == 50 and s.sensor.accel
    assert (s.thruster.kind, s.thruster.tau_s, s.thruster.count) == ("first-order", 0.1, 2)
    assert (s.plant.mass_kg, s.plant.drag_coeff) == (50.0, 250.0)


def test_afsmc_laws_writes_its_table_json_and_figure(tmp_path):
    out = tmp_path / "laws"
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "laws", "t200-bar30", "--duration", "6",
                        "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr + r.stdout
    data = json.loads((out / "laws.json").read_text())
    assert [(x["law"], x["controller"]) for x in data["laws"]] == [("afsmc", "fixed"), ("smc", "fixed"),
                                                                 ("pid", "float")]
    for x in data["laws"]:
        assert x["rms_error_m"] < 0.05 and "esc_us_total_variation_per_s" in x
    md = (out / "laws.md").read_text()
    assert "| AFSMC | fixed |" in md and "| PID | float |" in md
    assert (out / "laws.png").stat().st_size > 10_000


def test_afsmc_compare_t200_bar30_meets_its_closed_loop_goals(tmp_path):
    # the goal on the bundled scenario: closed-loop rms_error_rel_diff <= 1 %, no
    # saturation (measured 0.35 % over the full 100 s; 30 s here)
    out = tmp_path / "cmp"
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "compare", "t200-bar30", "--duration", "30",
                        "--out", str(out), "--no-figures"], cwd=ROOT, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr + r.stdout
    c = json.loads((out / "compare.json").read_text())
    assert c["mode"] == "sensor"
    assert c["closed_loop"]["rms_error_rel_diff"] <= 0.01, c["closed_loop"]
    assert c["saturation_events"] == 0
    assert all(g["met"] for g in c["goals"].values()), c["goals"]
