"""`afsmc sil --fault ...` over MAVLink/UDP (no VM needed): the fault injector is
deterministic, the board's watchdog trips within its time of board time in an outage, the
re-arm policy recovers (or, "never", does not), the ESC holds then goes to neutral, and what
the injector did is what the board counted (corruption caught by the CRC, duplicates as
repeats, delayed signed frames as replays). The fault-free path stays the plain lockstep one."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from support.sil_run import mavlink_sil

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


@pytest.fixture(scope="module")
def built():
    subprocess.run(["make", "-s", "build/host/thruster-board", "mavlink-python"], cwd=ROOT, check=True)


def _sil(out: Path, *args: str, duration: str = "4", ok: bool = True) -> dict:
    return mavlink_sil(out, "paper-known", *args, duration=duration, ok=ok)


def _trace(out: Path) -> np.ndarray:
    return np.loadtxt(out / "trace.csv", delimiter=",", skiprows=1)


def test_the_same_seed_gives_the_same_u_sha256_and_another_seed_another(built, tmp_path):
    args = ("--fault", "loss=0.03", "--fault", "delay=1:1", "--fault", "duplicate=0.02",
            "--fault", "reorder=0.02", "--fault", "corrupt=0.02", "--fault", "outage=2:0.1")
    a = _sil(tmp_path / "a", *args, "--seed", "7")
    b = _sil(tmp_path / "b", *args, "--seed", "7")
    c = _sil(tmp_path / "c", *args, "--seed", "8")
    assert a["u_sha256"] == b["u_sha256"] and a["faults"]["injected"] == b["faults"]["injected"]
    assert c["u_sha256"] != a["u_sha256"]
    assert a["faults"]["host"]["replies_unexpected"] == 0


def test_an_outage_trips_the_watchdog_within_its_time_and_the_policy_rearms(built, tmp_path):
    m = _sil(tmp_path, "--fault", "outage=2:0.1", "--fault", "rearm=after_link_s:0.1")
    f = m["faults"]
    # the last sample reached the board at 1.998 s; the watchdog (20 ms) trips on the first
    # board-time tick past it: 22 ms after that sample, 20 ms into the outage
    assert f["failsafe"]["after_last_sample_s"] == [pytest.approx(0.022, abs=1e-9)]
    assert f["failsafe"]["board_time_s"] == [pytest.approx(2.020, abs=1e-9)]
    assert f["failsafe"]["entries_seen"] == 1 and f["failsafe"]["board_watchdog_trips"] == 1
    assert f["rearms"] == 1 and m["board"]["mode_at_end"] == "ARMED"
    # seen FAILSAFE at the first reply after the outage (2.1 s), re-armed 0.1 s of replies later
    ev = {e["event"]: e["t_s"] for e in f["events"]}
    assert ev["failsafe_seen"] == pytest.approx(2.1) and ev["rearmed"] == pytest.approx(2.2, abs=0.003)
    assert f["injected"]["outage"]["to_board"] == 50
    w = f["windows"][0]
    assert (w["kind"], w["start_s"], w["end_s"]) == ("outage", 2.0, 2.1)
    assert w["max_error_after_m"] > w["max_error_during_m"] > 0


def test_with_rearm_never_the_board_stays_in_failsafe_and_the_thrust_at_zero(built, tmp_path):
    m = _sil(tmp_path, "--fault", "outage=2:0.1", "--fault", "rearm=never")
    f = m["faults"]
    assert f["rearms"] == 0 and m["board"]["mode_at_end"] == "FAILSAFE"
    tr = _trace(tmp_path)
    t, u = tr[:, 0], tr[:, 5]
    assert np.all(u[t >= 2.1] == 0.0)                  # FAILSAFE replies: forced zero
    assert f["failsafe"]["time_s"] == pytest.approx(4.0 - 2.1, abs=0.003)


def test_the_esc_holds_the_last_command_for_its_hold_time_then_goes_to_neutral(built, tmp_path):
    m = _sil(tmp_path, "--fault", "outage=2:0.1", "--fault", "esc_hold_s=0.01",
             "--fault", "rearm=never")
    tr = _trace(tmp_path)
    t, u = tr[:, 0], tr[:, 5]
    last = u[np.isclose(t, 1.998)][0]            # the last command, received at 1.998 s
    held = u[(t > 1.999) & (t < 2.0079)]
    assert last != 0 and np.all(held == last) and held.size == 4   # 2.000 .. 2.006
    assert np.all(u[(t > 2.0079) & (t < 2.1)] == 0.0)              # neutral from 1.998 + 0.010
    assert m["faults"]["host"]["esc_hold_steps"] == 4 and m["faults"]["config"]["esc_hold_s"] == 0.01


def test_corruption_is_caught_by_the_crc_both_ways(built, tmp_path):
    m = _sil(tmp_path, "--fault", "corrupt=0.05", "--seed", "3")
    f = m["faults"]
    inj = f["injected"]["corrupt"]
    assert inj["to_board"] > 50 and inj["from_board"] > 50
    c = f["board_counted"]
    # every corrupted sample was refused by the board's parser (a bad CRC, or garbage bytes
    # when the flip hit the framing): none of them stepped, every intact one did
    assert c["steps"] == 4 * 500 - inj["to_board"]
    assert 0 < c["link_rx_bad_crc"] <= inj["to_board"] and c["link_rx_garbage"] > 0
    assert f["host"]["corrupt_caught_by_crc"] == inj["from_board"]
    assert f["host"]["corrupt_undetected"] == 0


def test_duplicates_are_repeats_the_board_answers_without_stepping(built, tmp_path):
    m = _sil(tmp_path, "--fault", "duplicate=0.05@to_board", "--seed", "4")
    f = m["faults"]
    dups = f["injected"]["duplicate"]["to_board"]
    assert dups > 50
    assert f["board_counted"]["drop_repeated_seq"] == dups
    assert f["board_counted"]["steps"] == 4 * 500            # one step per sample
    assert f["host"]["esc_stale_ignored"] == dups             # the second answer is not news


def test_signed_delayed_frames_are_refused_as_replays_and_the_model_knows(built, tmp_path):
    m = _sil(tmp_path, "--fault", "delay=0:1@to_board", "--signing-key", "a5" * 32, "--seed", "5")
    f = m["faults"]
    # a sample overtaken by a newer signed frame (the next step's sim time) is a replay
    assert f["board_counted"]["link_rx_replay"] > 100
    assert f["host"]["replies_unexpected"] == 0


def test_a_board_reset_is_noticed_reconfigured_and_rearmed(built, tmp_path):
    m = _sil(tmp_path, "--fault", "board_reset=2", "--fault", "rearm=after_link_s:0.05")
    f = m["faults"]
    assert f["board_resets"] == 1 and f["disarmed_seen"] == 1
    assert f["reconfigures"] == 1 and f["rearms"] == 1
    assert m["board"]["mode_at_end"] == "ARMED"
    assert (tmp_path / "board-restart1.stderr").exists()


def test_a_faults_table_without_a_fault_keeps_the_plain_lockstep_path(built, tmp_path):
    plain = _sil(tmp_path / "plain")
    seeded = _sil(tmp_path / "seeded", "--seed", "7", "--fault", "rearm=never")
    assert "faults" not in seeded and seeded["u_sha256"] == plain["u_sha256"]


def test_faults_in_realtime_that_need_the_lockstep_are_refused_with_the_reason(built, tmp_path):
    # (loss, burst_loss, delay in ms, duplicate and outage run in realtime: test_faults_realtime.py)
    r = _sil(tmp_path, "--realtime", "--fault", "corrupt=0.1", ok=False)
    assert "faults corrupt are injected in lockstep only" in r["stderr"]


def test_bus_off_on_a_link_without_a_bus_is_refused(built, tmp_path):
    r = _sil(tmp_path, "--fault", "bus_off=1:0.1", ok=False)
    assert "a CAN fault" in r["stderr"]


def test_a_faulted_run_draws_the_error_plot_with_its_fault_windows(built, tmp_path):
    r = subprocess.run([PY, "-m", "afsmc.cli", "sil", "paper-known", "--transport", "mavlink-udp",
                        "--duration", "3", "--out", str(tmp_path), "--fault", "outage=1:0.1"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    png = tmp_path / "error_faults.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert (tmp_path / "error.png").exists()
