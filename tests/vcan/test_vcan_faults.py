"""Faults over SocketCAN (issue 12): the injector on the vcan link is deterministic, a
corrupted frame is an error frame on the bus that the board reads with its error mask and
counts, a lost setpoint half is an unpaired drop, an outage trips the watchdog within its time
of board time, and bus-off is link loss the re-arm policy recovers from; in the sensor mode a
dead depth sensor is a FAILSAFE the board reports in its CAN frames (STATUS, COUNTERS_D)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from support import REPO_ROOT

DURATION = "3"


def afsmc_sil(out, *extra, scenario="paper-known"):
    cmd = [sys.executable, "-m", "afsmc.cli", "sil", scenario, "--transport", "vcan",
           "--duration", DURATION, "--out", str(out), "--no-figures", "--no-vm", *extra]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=REPO_ROOT)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return json.loads((out / "metrics.json").read_text())


FAULTS = ("--fault", "loss=0.02", "--fault", "corrupt=0.01", "--fault", "delay=0:1",
          "--fault", "outage=1:0.1", "--seed", "7")


def test_faults_over_vcan_are_deterministic_and_what_the_board_counted(vcan0, artifacts):
    a = afsmc_sil(artifacts / "fa", *FAULTS)
    b = afsmc_sil(artifacts / "fb", *FAULTS)
    assert a["u_sha256"] == b["u_sha256"]
    f = a["faults"]
    assert f["injected"] == b["faults"]["injected"] and f["failsafe"] == b["faults"]["failsafe"]
    inj, c = f["injected"], f["board_counted"]
    # each corrupted frame (either way) put one error frame on the bus, the board read them all
    assert c["bus_errors"] == inj["corrupt"]["to_board"] + inj["corrupt"]["from_board"] > 0
    assert c["bus_off"] == 0 and c["link_lost"] == 0
    assert c["drop_unpaired"] > 0                       # a lost setpoint half
    assert f["host"]["replies_unexpected"] == 0
    fs = f["failsafe"]
    assert fs["after_last_sample_s"] == [pytest.approx(0.022, abs=1e-9)]
    # the last sample that reached the board came at the latest at 0.998 s (what was still in
    # flight when the outage began is lost too): the trip at most 20 ms into the outage
    assert len(fs["board_time_s"]) == 1 and fs["board_time_s"][0] <= 1.020 + 1e-9
    assert f["rearms"] == 1 and a["board"]["mode_at_end"] == "ARMED"


def test_bus_off_is_link_loss_and_the_policy_rearms_after_the_restart(vcan0, artifacts):
    m = afsmc_sil(artifacts / "busoff", "--fault", "bus_off=1:0.05", "--fault",
                  "rearm=after_link_s:0.1")
    f = m["faults"]
    c = f["board_counted"]
    assert (c["bus_off"], c["link_lost"], c["watchdog_trips"]) == (1, 1, 0)
    assert c["bus_errors"] == 2                           # bus-off, then restarted
    assert f["failsafe"]["entries_seen"] == 1 and f["rearms"] == 1
    assert m["board"]["mode_at_end"] == "ARMED" and m["board"]["faults"]["bus_off"] is False
    ev = [e["event"] for e in f["events"]]
    assert ev.index("bus_off") < ev.index("bus_restarted") < ev.index("failsafe_seen") < ev.index("rearmed")


def test_a_board_reset_over_vcan_is_noticed_reconfigured_and_rearmed(vcan0, artifacts):
    m = afsmc_sil(artifacts / "reset", "--fault", "board_reset=1.5", "--fault",
                  "rearm=after_link_s:0.05")
    f = m["faults"]
    assert (f["board_resets"], f["disarmed_seen"], f["reconfigures"], f["rearms"]) == (1, 1, 1, 1)
    assert m["board"]["mode_at_end"] == "ARMED"
    assert f["injected"]["board_reset"] == {"both": 1}
    assert (artifacts / "reset" / "board-restart1.stderr").exists()


def test_a_dead_sensor_over_vcan_fails_safe_on_time_and_is_counted_in_the_can_frames(vcan0, artifacts):
    m = afsmc_sil(artifacts / "sensor-off", "--fault", "sensor_off=1:0.5", scenario="t200-bar30")
    f = m["faults"]
    assert f["injected"] == {"sensor": {"sensor_off": 25}}
    # the last conversion used at 0.98 s, lost on the first step more than 0.2 s after it
    assert f["failsafe"]["at_s"][0] == pytest.approx(1.182, abs=1e-9)
    assert f["board_counted"]["sensor_lost"] == f["failsafe"]["entries_seen"] == f["rearms"] >= 1
    assert m["board"]["mode_at_end"] == "ARMED" and m["board"]["faults"]["sensor"] is False


SENSOR_LINK = ("--fault", "loss=0.02", "--fault", "corrupt=0.01", "--fault", "outage=1:0.1",
               "--seed", "7")


def test_link_faults_over_vcan_in_the_sensor_mode_are_deterministic_and_what_the_board_counted(
        vcan0, artifacts):
    """The injector on the sensor mode's frames (SETPOINT_POS, SETPOINT_ACC, SENSOR_BARO when
    a conversion ended, SENSOR_IMU the trigger; back THRUST and its ESC as one reply)."""
    a = afsmc_sil(artifacts / "sfa", *SENSOR_LINK, scenario="t200-bar30")
    b = afsmc_sil(artifacts / "sfb", *SENSOR_LINK, scenario="t200-bar30")
    assert a["u_sha256"] == b["u_sha256"]
    f = a["faults"]
    inj, c = f["injected"], f["board_counted"]
    assert inj == b["faults"]["injected"] and c == b["faults"]["board_counted"]
    # each corrupted frame (either way) put one error frame on the bus, the board read them all
    assert c["bus_errors"] == inj["corrupt"]["to_board"] + inj["corrupt"]["from_board"] > 0
    # a lost setpoint half, or a SENSOR_BARO whose SENSOR_IMU was lost
    assert c["drop_unpaired"] > 0 and c["bus_off"] == 0 and c["link_lost"] == 0
    assert f["host"]["replies_unexpected"] == 0
    fs = f["failsafe"]
    assert fs["after_last_sample_s"] == [pytest.approx(0.022, abs=1e-9)]
    assert len(fs["board_time_s"]) == 1 and fs["board_time_s"][0] <= 1.020 + 1e-9
    assert c["watchdog_trips"] == 1 and c["sensor_lost"] == 0
    assert f["rearms"] == 1 and a["board"]["mode_at_end"] == "ARMED"
