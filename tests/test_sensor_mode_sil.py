"""The sensor mode across the MAVLink/UDP link in lockstep: the board process, configured with
BRD_MODE = 1 and the sensor parameters by `afsmc sil`, fed AFSMC_SENSOR_SAMPLE, answers
AFSMC_THRUST and AFSMC_ESC whose words are bit-identical to the in-process sensor-mode run
(u_sha256 and esc_sha256). The vcan leg is tests/vcan/test_vcan_sil.py."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from afsmc.commands.common import make_controller
from afsmc.metrics import compute_metrics
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop

ROOT = Path(__file__).resolve().parents[1]
SETS = ["--set", 'sensor.kind="ms5837"', "--set", "sensor.accel=true",
        "--set", "sensor.accel_noise_m_s2=0.02"]
DURATION = 3.0


@pytest.fixture(scope="module")
def in_process():
    s = load_scenario("paper-known", [a for a in SETS if a != "--set"], DURATION)
    tr = run_closed_loop(s, make_controller("fixed", s))
    return compute_metrics(tr, s, "fixed", "inprocess")


def _sil(tmp_path: Path, *extra: str) -> dict:
    subprocess.run(["make", "-s", "build/host/thruster-board", "mavlink-python"], cwd=ROOT, check=True)
    out = tmp_path / "sil"
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "sil", "paper-known", *SETS,
                        "--transport", "mavlink-udp", "--duration", str(DURATION), "--out", str(out),
                        "--no-figures", "--no-reference", *extra],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr + r.stdout
    return json.loads((out / "metrics.json").read_text())


def test_sensor_mode_over_mavlink_gives_the_in_process_thrust_and_esc_words(in_process, tmp_path):
    m = _sil(tmp_path)
    assert m["mode"] == "sensor" and m["control_steps"] == 1500
    assert m["u_sha256"] == in_process["u_sha256"]
    assert m["esc_sha256"] == in_process["esc_sha256"]
    c = m["board"]["counters"]
    assert all(v == 0 for k, v in c.items() if k.startswith("drop_")), c


def test_the_in_process_sensor_run_changes_with_the_words(in_process):
    # the digests above mean something: another estimator gain gives other words
    s = load_scenario("paper-known", [a for a in SETS if a != "--set"] + ["estimator.alpha=0.2"], DURATION)
    other = compute_metrics(run_closed_loop(s, make_controller("fixed", s)), s, "fixed", "inprocess")
    assert other["u_sha256"] != in_process["u_sha256"] and other["esc_sha256"] != in_process["esc_sha256"]


def test_the_sensor_mode_refuses_the_realtime_link_mode(tmp_path):
    subprocess.run(["make", "-s", "build/host/thruster-board"], cwd=ROOT, check=True)
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "sil", "paper-known", *SETS,
                        "--transport", "mavlink-udp", "--realtime", "--duration", "1",
                        "--out", str(tmp_path / "rt"), "--no-figures", "--no-reference"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "lockstep only" in r.stderr + r.stdout
