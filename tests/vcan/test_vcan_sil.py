"""SIL over SocketCAN: `afsmc sil --transport vcan` end to end, lockstep bit-identity with the
in-process fixed-point run, the bus log, realtime mode's timer, clean shutdown."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import can
import pytest

from afsmc.firmware import FixedController
from afsmc.metrics import u_sha256
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop
from afsmc.transport.base import arm
from support import REPO_ROOT
from afsmc.transport.vcan import frame_ids, load_dbc

ID = frame_ids()  # message name -> CAN identifier, from the DBC

DURATION = 4.0  # 2000 lockstep steps: seq wraps several times; a few seconds in the VM


def afsmc_sil(out, *extra):
    cmd = [sys.executable, "-m", "afsmc.cli", "sil", "paper-known", "--transport", "vcan",
           "--duration", str(DURATION), "--out", str(out), "--no-figures", "--no-vm", "--no-reference", *extra]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=REPO_ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads((out / "metrics.json").read_text()), r


def test_lockstep_sil_over_vcan_is_bit_identical_to_the_in_process_fixed_run_and_logged_to_bus_log(vcan0, artifacts):
    metrics, r = afsmc_sil(artifacts / "sil", "--lockstep")
    scenario = load_scenario("paper-known", [], DURATION)
    ref = run_closed_loop(scenario, FixedController(scenario))
    assert metrics["transport"] == "vcan"
    assert metrics["control_steps"] == len(ref.u_raw) == 2000
    assert metrics["u_sha256"] == u_sha256(ref.u_raw)
    c = metrics["board"]["counters"]
    assert all(v == 0 for k, v in c.items() if k.startswith("drop_")), c
    assert metrics["board"]["exit_status"] == 0
    print(f"lockstep over vcan: realtime factor {metrics['realtime_factor']:.3f} "
          f"({metrics['control_steps']} steps in {metrics['wall_s']:.1f} s)")
    log = artifacts / "sil" / "bus.log"
    lines = log.read_text().splitlines()
    assert lines[0].startswith("(") and " vcan0 " in lines[0]  # "(timestamp) vcan0 ID#DATA"
    # `cantools decode` (its CLI) reads the log with the DBC: configuration and the first steps
    head = "\n".join(lines[:400]) + "\n"
    dec = subprocess.run([sys.executable, "-m", "cantools", "decode",
                          str(REPO_ROOT / "build" / "generated" / "thruster_board.dbc")],
                         input=head, capture_output=True, text=True, timeout=600)
    assert dec.returncode == 0, dec.stderr
    for name in ("PARAM_WRITE(", "PARAM_ACK(", "CMD_ACK(", "STATE(", "THRUST(", "TELEM_B("):
        assert name in dec.stdout, name
    assert sum(" 100#" in x for x in lines) == metrics["control_steps"]   # every STATE logged
    db = load_dbc()
    words = [db.decode_message(ID["THRUST"], m.data, scaling=False)["thrust"]
             for m in can.LogReader(str(log)) if m.arbitration_id == ID["THRUST"]]
    assert u_sha256(words) == metrics["u_sha256"]   # the log holds every thrust word


def test_a_whole_sil_run_with_figures_exits_cleanly_where_the_guest_ran_it(vcan0, artifacts):
    """The run `make sil` does (figures, the reference digest, the closing table), then the
    interpreter's exit: a crash after the results were written (issue 8: `Segmentation fault`
    after the figures, exit status 139) must fail here, with the faulthandler's stack."""
    out = artifacts / "sil-figures"
    cmd = [sys.executable, "-m", "afsmc.cli", "sil", "paper-known", "--transport", "vcan",
           "--duration", str(DURATION), "--out", str(out), "--no-vm"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=REPO_ROOT,
                       env={**os.environ, "PYTHONFAULTHANDLER": "1"})
    assert r.returncode == 0, f"exit status {r.returncode}\n{r.stdout}\n{r.stderr}"
    for bad in ("Segmentation fault", "Fatal Python error", "Traceback", "Warning"):
        assert bad not in r.stderr + r.stdout, r.stderr
    for fig in ("depth.png", "control.png", "error.png", "disturbance.png"):
        assert (out / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", fig
    row = [line for line in r.stdout.splitlines() if line.startswith("paper-known ")]
    assert len(row) == 1 and row[0].split()[-2:] == ["yes", "ok"], r.stdout


def test_realtime_mode_steps_on_the_500hz_timer_and_reports_its_jitter(vcan0, artifacts):
    metrics, _ = afsmc_sil(artifacts / "rt", "--realtime")
    t = metrics["board"]["timing"]
    assert metrics["sil_mode"] == "realtime"
    assert metrics["board"]["mode_at_end"] == "ARMED"
    assert 0 < t["jitter_max_s"] < 0.065 and t["jitter_mean_s"] <= t["jitter_max_s"]
    assert t["exec_max_s"] > 0
    # paced by the wall clock: never faster than real time (slower where the host cannot keep
    # up, as in the emulated VM; the board's timer keeps its 500 Hz regardless)
    assert metrics["realtime_factor"] <= 1.05
    print(f"realtime over vcan: wake-up lateness max {t['jitter_max_s'] * 1e6:.0f} us, mean "
          f"{t['jitter_mean_s'] * 1e6:.0f} us, exec max {t['exec_max_s'] * 1e6:.0f} us, "
          f"overruns {t['overruns']}, late replies {metrics['board']['late_replies']}")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_disarms_publishes_a_final_status_and_exits_zero(board, sig):
    link = board.link
    for name, value in (("CTL_PERIOD", 2000),):
        assert link.param_write(name, value).status == "OK"
    arm(link)
    board.proc.proc.send_signal(sig)
    got = link.wait_for({"STATUS"}, 5.0, match=lambda d: d["mode"] == "DISARMED")
    assert got is not None, "no final STATUS with mode DISARMED"
    assert board.proc.proc.wait(5) == 0
    assert "stopped" in board.proc.stderr_text()


def test_sensor_mode_lockstep_over_vcan_gives_the_in_process_thrust_and_esc_words(vcan0, artifacts):
    """Issue 11: SENSOR_BARO + SENSOR_IMU out, THRUST + ESC back; the same words as the
    in-process sensor-mode run (the board's modules composed on the host)."""
    from afsmc.commands.common import make_controller
    from afsmc.metrics import compute_metrics

    sets = ['sensor.kind="ms5837"', "sensor.accel=true", "sensor.accel_noise_m_s2=0.02"]
    metrics, _ = afsmc_sil(artifacts / "sil-sensor", "--lockstep",
                           *[x for s in sets for x in ("--set", s)])
    scenario = load_scenario("paper-known", sets, DURATION)
    ref = compute_metrics(run_closed_loop(scenario, make_controller("fixed", scenario)), scenario,
                          "fixed", "inprocess")
    assert metrics["mode"] == "sensor" and metrics["control_steps"] == 2000
    assert metrics["u_sha256"] == ref["u_sha256"]
    assert metrics["esc_sha256"] == ref["esc_sha256"]
    c = metrics["board"]["counters"]
    assert all(v == 0 for k, v in c.items() if k.startswith("drop_")), c
