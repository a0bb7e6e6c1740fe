"""The sensor mode of the loop (issue 11): the scenario's [sensor], [estimator] and
[thruster] tables, validated key by key; the loop with the float64 reference and with the
firmware's modules in process; its metrics. The state mode (the paper's cases) is untouched:
tests/test_golden_outputs.py holds its digests."""

from __future__ import annotations

import numpy as np
import pytest

from afsmc.commands.common import make_controller
from afsmc.errors import ScenarioError
from afsmc.metrics import compute_metrics
from afsmc.scenario import load_scenario
from afsmc.sensors import ms5837
from afsmc.sim import run_closed_loop

SENSOR = ['sensor.kind="ms5837"']


def scenario(*overrides: str, duration: float | None = None):
    return load_scenario("paper-known", [*SENSOR, *overrides], duration)


def test_state_mode_is_the_default_and_refuses_the_sensor_mode_tables():
    s = load_scenario("paper-known")
    assert not s.sensor_mode and s.sensor is None and s.thruster is None
    with pytest.raises(ScenarioError, match=r"estimator: only used in sensor mode"):
        load_scenario("paper-known", ["estimator.alpha=0.2"])
    with pytest.raises(ScenarioError, match=r"sensor.osr: only used in sensor mode"):
        load_scenario("paper-known", ['sensor.kind="state"', "sensor.osr=4096"])


def test_sensor_mode_defaults_are_a_bar30_at_50_hz_and_two_t200s():
    s = scenario()
    assert (s.sensor.rate_hz, s.sensor.osr, s.sensor.prom) == (50.0, 4096, ms5837.DEFAULT_PROM)
    assert s.sensor.conversion_latency_s == pytest.approx(8.22e-3)
    assert (s.thruster.kind, s.thruster.tau_s, s.thruster.count) == ("first-order", 0.1, 2)
    assert (s.estimator.alpha, s.estimator.beta) == (0.3, 0.04)


@pytest.mark.parametrize("override,key,message", [
    ('sensor.kind="bar100"', "sensor.kind", "unknown kind 'bar100'"),
    ("sensor.foo=1", "sensor.foo", "unknown key"),
    ("sensor.osr=1000", "sensor.osr", "must be one of 256, 512"),
    ("sensor.rate_hz=300", "sensor.rate_hz", "whole multiple of the sensor rate"),
    ("sensor.rate_hz=0", "sensor.rate_hz", "must be > 0"),
    ("sensor.rate_hz=100", "sensor.rate_hz", "less than the two conversions"),
    ("sensor.rate_hz=25", None, None),
    ("sensor.osr=8192", "sensor.rate_hz", None),
    ("sensor.noise_mbar=-1", "sensor.noise_mbar", "must be >= 0"),
    ("sensor.latency_s=0.5", "sensor.latency_s", "one sensor period"),
    ("sensor.water_density_kg_m3=1500", "sensor.water_density_kg_m3", "900 .. 1100"),
    ("sensor.temperature_c=99", "sensor.temperature_c", "-20 .. 85"),
    ("sensor.prom=[1, 2, 3]", "sensor.prom", "7 PROM words"),
    ("sensor.prom=[37697, 34982, 36352, 20328, 22354, 26646, 26146]", "sensor.prom", None),
    ("sensor.prom=[41792, 34982, 36352, 20328, 22354, 26646, 26146]", "sensor.prom", "CRC mismatch"),
    ("sensor.prom=[37696, 34982, 36352, 20328, 22354, 26646, 70000]", "sensor.prom[6]", "16-bit word"),
    ('sensor.accel="yes"', "sensor.accel", "expected true or false"),
    ("sensor.accel_lsb_m_s2=0", "sensor.accel_lsb_m_s2", "1e-6 .. 0.1"),
    ("estimator.alpha=0", "estimator.alpha", "(0, 1]"),
    ("estimator.beta=2.5", "estimator.beta", "stability triangle"),
    ("estimator.gain=1", "estimator.gain", "unknown key"),
    ('thruster.kind="magic"', "thruster.kind", "unknown kind 'magic'"),
    ("thruster.tau_s=0", "thruster.tau_s", "must be > 0"),
    ("thruster.count=9", "thruster.count", "1..8"),
    ("thruster.curve_error=2.0", "thruster.curve_error", "0.5 .. 1.5"),
    ("thruster.curve_us=[1100, 1900]", "thruster.curve_N", "12 values for 2 widths"),
    ("thruster.curve_N=[-40.2, -30.1, -18.5, -9.1, -2.5, 0, 0, 3.4, 3.0, 23.9, 38.7, 51.5]",
     "thruster.curve_N[8]", "not monotonic"),
    ("thruster.curve_N=[-40.2, -30.1, -18.5, -9.1, -2.5, 0, 1, 3.4, 12.0, 23.9, 38.7, 51.5]",
     "thruster.curve_N", "dead band's edges"),
])
def test_bad_sensor_estimator_and_thruster_keys_are_refused_by_name(override, key, message):
    if key is None:
        scenario(override)  # accepted
        return
    with pytest.raises(ScenarioError) as exc:
        scenario(override)
    assert exc.value.key == key, str(exc.value)
    if message:
        assert message in exc.value.problem, str(exc.value)


def _run(kind: str, *overrides: str, duration: float = 20.0):
    s = scenario(*overrides, duration=duration)
    c = make_controller(kind, s)
    tr = run_closed_loop(s, c)
    return s, tr, compute_metrics(tr, s, kind, "inprocess")


def test_fixed_and_float_sensor_loops_agree_and_track_with_the_accelerometer():
    s, tf, mf = _run("float", "sensor.accel=true")
    _, tx, mx = _run("fixed", "sensor.accel=true")
    assert abs(mx["rms_error_m"] - mf["rms_error_m"]) <= 0.05 * mf["rms_error_m"]
    assert mx["rms_error_m"] < 5e-3 and mx["rms_depth_estimate_error_m"] < 2e-3
    assert mx["law"] == "afsmc" and mx["mode"] == "sensor"
    assert {"u_sha256", "esc_sha256"} <= set(mx)


def test_fixed_sensor_loop_is_deterministic_and_the_seed_matters():
    _, _, a = _run("fixed", "sensor.accel=true", duration=4.0)
    _, _, b = _run("fixed", "sensor.accel=true", duration=4.0)
    _, _, c = _run("fixed", "sensor.accel=true", "sensor.seed=2", duration=4.0)
    assert a["u_sha256"] == b["u_sha256"] and a["esc_sha256"] == b["esc_sha256"]
    assert a["u_sha256"] != c["u_sha256"]


def test_esc_commands_stay_in_range_and_jump_the_dead_band():
    _, tr, m = _run("fixed", "sensor.accel=true", duration=10.0)
    esc = np.array(tr.esc_raw)
    assert esc.min() >= 1100 and esc.max() <= 1900
    assert not np.any((esc > 1464) & (esc < 1532) & (esc != 1500))
    # no thrust: neutral and the dead band's edges themselves (zero thrust on the curve)
    assert m["time_in_deadband_s"] == pytest.approx(0.002 * np.count_nonzero((esc >= 1464) & (esc <= 1532)))


def test_the_delivered_force_lags_the_command_by_the_thruster_tau():
    _, lag, m_lag = _run("fixed", "sensor.accel=true", duration=10.0)
    _, _, m_ideal = _run("fixed", "sensor.accel=true", 'thruster.kind="ideal"', duration=10.0)
    assert m_lag["rms_thrust_tracking_error_N"] > 5 * m_ideal["rms_thrust_tracking_error_N"]
    # ideal: the only difference is the ESC's 1 us resolution and the held command
    assert m_ideal["rms_thrust_tracking_error_N"] < 0.5


def test_a_conversion_reaches_the_board_every_tenth_period_at_50_hz():
    from afsmc.sensor_mode import SensorEmulator
    s = scenario()
    em = SensorEmulator(s)
    em.record(0.0, 1.0)
    got = [em.baro(k, k * 0.002) != (0, 0) for k in range(40)]
    assert got == [k % 10 == 0 for k in range(40)]
    d1, d2 = em.baro(0, 0.0)
    p = ms5837.compensate(s.sensor.prom, d1, d2)[1] / 10
    # 1 m of sea water: 100.5 mbar over the surface, with OSR 4096's ~0.28 mbar noise
    assert p == pytest.approx(1013.25 + 1025 * 9.80665 / 100, abs=1.5)
