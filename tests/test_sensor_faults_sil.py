"""Sensor faults in SIL over MAVLink/UDP (no VM needed): the Bar30's conversions are faulted
before the link, the board judges them (protocol/FAULTS.md), and metrics.json's faults object
says what was injected, what the board counted, when it failed safe and when the host
re-armed it. Deterministic: the same scenario gives the same thrust words. The link faults
work in the sensor mode too, alone or with the sensor faults.""" 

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


LINK = ("--fault", "loss=0.02", "--fault", "delay=1:1", "--fault", "duplicate=0.02",
        "--fault", "reorder=0.02", "--fault", "corrupt=0.02", "--fault", "outage=1:0.1")


def test_link_faults_in_the_sensor_mode_are_deterministic_for_a_seed(built, tmp_path):
    """The injector speaks the sensor samples too (AFSMC_SENSOR_SAMPLE out, AFSMC_THRUST and
    its AFSMC_ESC back as one reply): the same seed, the same faults and thrust words."""
    a = _sil(tmp_path / "a", *LINK, "--seed", "7")
    b = _sil(tmp_path / "b", *LINK, "--seed", "7")
    c = _sil(tmp_path / "c", *LINK, "--seed", "8")
    fa, fb = a["faults"], b["faults"]
    assert a["u_sha256"] == b["u_sha256"] and c["u_sha256"] != a["u_sha256"]
    assert fa["injected"] == fb["injected"] and fa["board_counted"] == fb["board_counted"]
    assert fa["injected"] != c["faults"]["injected"]
    assert set(fa["injected"]) == {"loss", "delay", "duplicate", "reorder", "corrupt", "outage"}
    # the injector predicted every reply the board sent, and the host's CRC caught every
    # corrupted one
    assert fa["host"]["replies_unexpected"] == 0 and fa["host"]["corrupt_undetected"] == 0
    assert fa["host"]["corrupt_caught_by_crc"] == fa["injected"]["corrupt"]["from_board"] > 0
    # the outage: the board's watchdog, not its sensor check (0.2 s), trips 22 ms after the
    # last sample that reached it (at the latest 0.998 s: with the delays and losses here it
    # came at 0.996 s), at most 20 ms into it; the policy re-arms
    assert fa["failsafe"]["after_last_sample_s"] == [pytest.approx(0.022, abs=1e-9)]
    assert fa["failsafe"]["board_time_s"] == [pytest.approx(1.018, abs=1e-9)]
    assert fa["board_counted"]["watchdog_trips"] == 1 and fa["board_counted"]["sensor_lost"] == 0
    assert fa["rearms"] == 1 and a["board"]["mode_at_end"] == "ARMED"


def test_the_board_counts_duplicated_sensor_samples_as_repeats_and_steps_once_each(built, tmp_path):
    m = _sil(tmp_path, "--fault", "duplicate=0.05@to_board", "--seed", "4")
    f = m["faults"]
    dups = f["injected"]["duplicate"]["to_board"]
    assert dups > 50
    assert f["board_counted"]["drop_repeated_seq"] == dups
    # one step per sample, but for the first 10 periods: forced zero until the estimator
    # starts from the second conversion (20 ms), which agrees with the held first one
    assert f["board_counted"]["steps"] == 3 * 500 - 10
    assert f["host"]["replies_expected"] == 3 * 500 + dups   # a repeat is answered again
    assert f["host"]["esc_stale_ignored"] == dups             # the second answer is not news
    assert f["board_counted"]["baro_stuck"] == f["board_counted"]["sensor_lost"] == 0


def test_corrupted_sensor_samples_never_step_the_board(built, tmp_path):
    m = _sil(tmp_path, "--fault", "corrupt=0.05", "--seed", "3")
    f = m["faults"]
    inj = f["injected"]["corrupt"]
    assert inj["to_board"] > 50 and inj["from_board"] > 50
    c = f["board_counted"]
    # every intact sample was answered (the injector's prediction, met), no corrupted one was
    assert f["host"]["replies_expected"] == 3 * 500 - inj["to_board"]
    assert c["steps"] <= 3 * 500 - inj["to_board"] - 10
    # refused by the board's parser: a bad CRC, or garbage bytes when a flip hit the framing
    assert 0 < c["link_rx_bad_crc"] <= inj["to_board"] and c["link_rx_garbage"] > 0
    assert f["host"]["corrupt_caught_by_crc"] == inj["from_board"]
    # a lost sample is a conversion the board did not get: never 10 in a row here
    assert c["sensor_lost"] == 0 and c["baro_implausible"] == 0


def test_in_an_outage_the_sensor_mode_esc_holds_then_the_thrust_is_neutral(built, tmp_path):
    _sil(tmp_path, "--fault", "outage=1:0.1", "--fault", "esc_hold_s=0.01", "--fault", "rearm=never")
    import numpy as np

    tr = np.loadtxt(tmp_path / "trace.csv", delimiter=",", skiprows=1)
    t, u = tr[:, 0], tr[:, 5]
    last = u[np.isclose(t, 0.998)][0]            # the last command, received at 0.998 s
    held = u[(t > 0.999) & (t < 1.0079)]
    assert last != 0.0 and np.all(held == last)  # held for 10 ms after it (5 periods)
    assert np.all(u[t >= 1.0079] == 0.0)         # then neutral; FAILSAFE replies after: zero


def test_sensor_and_link_faults_mix_in_one_run(built, tmp_path):
    m = _sil(tmp_path, "--fault", "sensor_off=1:0.5", "--fault", "loss=0.01", "--seed", "2")
    f = m["faults"]
    assert f["injected"]["sensor"] == {"sensor_off": 25} and f["injected"]["loss"]["to_board"] > 0
    assert f["board_counted"]["sensor_lost"] >= 1 and f["rearms"] >= 1
    assert m["board"]["mode_at_end"] == "ARMED"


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
