"""Fixed-point firmware against the float64 reference on the two paper scenarios, with the
bounds this implementation reaches (the issue's goals are 1 mN open loop and 1 % closed
loop; the thresholds here are tighter, with a margin of about 5x over the measured values)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from afsmc.commands.compare import compare
from afsmc.scenario import load_scenario

SCENARIOS = ("paper-known", "paper-uncertain")


@pytest.fixture(scope="module", params=SCENARIOS)
def result(request):
    res, _ = compare(load_scenario(request.param))
    return res


def test_open_loop_thrust_difference_is_below_a_tenth_of_a_millinewton(result):
    # measured: 3.2e-6 N (known), 2.1e-5 N (uncertain: mu = 1.1 is quantised to Q16)
    assert result["open_loop"]["max_abs_du_N"] <= 1e-4
    assert result["open_loop"]["rms_du_N"] <= 3e-5


def test_open_loop_snr_of_thrust_is_above_110_dB(result):
    assert result["open_loop"]["snr_u_dB"] >= 110.0


def test_open_loop_s_differs_only_by_the_q4_output_rounding(result):
    # s is computed in Q24 and reported in Q4: at most 1/2 LSB = 1/32 um/s
    assert result["open_loop"]["max_abs_ds"] <= 1.0 / 32.0 * 1e-6 + 1e-12


def test_open_loop_disturbance_estimate_tracks_the_float_adaptation(result):
    assert result["open_loop"]["max_abs_ddhat_N"] <= 5e-6


def test_closed_loop_rms_error_matches_float_within_1e_4(result):
    assert result["closed_loop"]["rms_error_rel_diff"] <= 1e-4


def test_closed_loop_late_max_error_matches_float_within_1e_3(result):
    assert result["closed_loop"]["max_error_late_rel_diff"] <= 1e-3


def test_no_firmware_variable_saturates_on_the_paper_runs(result):
    assert result["saturation_events"] == 0
    for loop in ("open_loop", "closed_loop"):
        assert all(v == 0 for v in result["saturation_events_by_variable"][loop].values())


def test_every_issue_goal_is_met(result):
    assert all(g["met"] for g in result["goals"].values()), result["goals"]


def test_compare_command_writes_json_and_overlay_figures(tmp_path):
    out = tmp_path / "cmp"
    proc = subprocess.run([sys.executable, "-m", "afsmc.cli", "compare", "paper-known",
                           "--duration", "4", "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "compare.json").read_text())
    for key in ("max_abs_du_N", "rms_du_N", "snr_u_dB", "max_abs_ds", "max_abs_ddhat_N"):
        assert isinstance(data["open_loop"][key], float)
    for key in ("rms_error_float_m", "rms_error_fixed_m", "rms_error_rel_diff",
                "max_error_late_rel_diff"):
        assert isinstance(data["closed_loop"][key], float)
    assert data["saturation_events"] == 0 and data["duration_s"] == 4.0
    for png in ("compare_open_loop_u.png", "compare_closed_loop.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads(proc.stdout.splitlines()[0])["goals_met"] is True


def test_compare_refuses_tanh_with_a_one_line_error(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "afsmc.cli", "compare", "paper-known",
                           "--set", "controller.smoothing=tanh", "--duration", "1",
                           "--out", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "tanh" in proc.stderr and "Traceback" not in proc.stderr
