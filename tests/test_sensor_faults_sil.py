"""Sensor faults in SIL over MAVLink/UDP (no VM needed): the Bar30's conversions are faulted
before the link, the board judges them (protocol/FAULTS.md), and metrics.json's faults object
says what was injected, what the board counted, when it failed safe and when the host
re-armed it. Deterministic: the same scenario gives the same thrust words."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from support.sil_run import mavlink_sil

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def built():
    subprocess.run(["make", "-s", "build/host/thruster-board", "mavlink-python"], cwd=ROOT, check=True)


def _sil(out: Path, *args: str, ok: bool = True) -> dict:
    return mavlink_sil(out, "t200-bar30", *args, duration="3", ok=ok)


def test_a_dead_sensor_fails_the_board_safe_on_time_and_the_host_rearms_it(built, tmp_path):
    a = _sil(tmp_path / "a", "--fault", "sensor_off=1:0.5")
    f = a["faults"]
    # conversions every 20 ms: 25 of them in [1.0, 1.5) do not come
    assert f["injected"] == {"sensor": {"sensor_off": 25}}
    # the last used at 0.98 s; lost on the first step more than 0.2 s after it
    assert f["failsafe"]["at_s"][0] == pytest.approx(1.182, abs=1e-9)
    assert f["rearm_at_s"][0] == pytest.approx(1.282, abs=1e-9)       # rearm after 0.1 s
    # re-armed while the sensor is still dead, the board is lost again 0.2 s later, ...
    assert f["failsafe"]["entries_seen"] == f["board_counted"]["sensor_lost"] == len(f["rearm_at_s"])
    assert f["board_counted"]["baro_stuck"] == f["board_counted"]["baro_implausible"] == 0
    assert a["board"]["mode_at_end"] == "ARMED" and a["board"]["faults"]["sensor"] is False
    w = f["windows"][0]
    assert w["kind"] == "sensor_off" and w["recover_s"] is not None
    b = _sil(tmp_path / "b", "--fault", "sensor_off=1:0.5")
    assert b["u_sha256"] == a["u_sha256"] and b["faults"]["failsafe"] == f["failsafe"]


def test_a_stuck_sensor_is_refused_after_its_repeats_and_never_rearms_into_its_stale_word(
        built, tmp_path):
    m = _sil(tmp_path, "--fault", "sensor_stuck=1:1", "--fault", "rearm=after_link_s:0.1")
    f = m["faults"]
    assert f["injected"] == {"sensor": {"sensor_stuck": 50}}
    c = f["board_counted"]
    # the window's conversions repeat the one at 0.98 s: the 24th repeat (1.46 s) is refused,
    # and so is every one after it that the board steps on, re-arms or not:
    #   1.44 s the last used -> 1.46 .. 1.64 refused (10) -> lost at 1.642 (> 0.2 s)
    #   FAILSAFE (no step) until the re-arm at 1.742; the timeout counts from its first step,
    #   1.744 -> 1.76 .. 1.94 refused (10) -> lost at 1.946 -> re-armed at 2.046, the sensor live
    assert f["failsafe"]["at_s"] == pytest.approx([1.642, 1.946], abs=1e-9)
    assert f["rearm_at_s"] == pytest.approx([1.742, 2.046], abs=1e-9)
    assert (c["baro_stuck"], c["sensor_lost"], c["baro_implausible"]) == (20, 2, 0)
    assert f["windows"][0]["recover_s"] is not None


def test_link_faults_are_refused_in_the_sensor_mode_with_the_reason(tmp_path):
    r = _sil(tmp_path, "--fault", "loss=0.01", ok=False)
    assert "link faults (loss) are not injected in the sensor mode" in r["stderr"]


def test_garbage_words_cost_exactly_what_a_dead_sensor_costs(built, tmp_path):
    """Every garbled conversion is refused (by the compensation, the gate, or held for a
    confirmation that never comes), so the thrust words are those of a sensor that gave
    nothing in the window: no garbage reached the controller."""
    g = _sil(tmp_path / "g", "--fault", "sensor_garbage=1:0.5")
    off = _sil(tmp_path / "off", "--fault", "sensor_off=1:0.5")
    c = g["faults"]["board_counted"]
    assert c["baro_rejected"] + c["baro_implausible"] > 0 and c["baro_stuck"] == 0
    assert g["faults"]["failsafe"]["at_s"] == off["faults"]["failsafe"]["at_s"]
    assert g["u_sha256"] == off["u_sha256"]
