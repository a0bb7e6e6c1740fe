"""`afsmc sil --transport mavlink-udp`: lockstep over MAVLink/UDP is transparent (the same
u_sha256 as the in-process fixed-point run, unsigned and signed), it writes the same outputs as
`afsmc sim` plus link.tlog, and pymavlink's mavlogdump.py reads that log."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
BINDIR = Path(sys.executable).parent


@pytest.fixture(scope="module")
def built():
    subprocess.run(["make", "-s", "build/host/thruster-board", "mavlink-python"], cwd=ROOT, check=True)


def _afsmc(*args: str) -> dict:
    r = subprocess.run([PY, "-m", "afsmc.cli", *args], cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr + r.stdout
    out = Path(args[args.index("--out") + 1])
    return json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def fixed_run(tmp_path_factory, built):
    out = tmp_path_factory.mktemp("fixed")
    return _afsmc("sim", "paper-uncertain", "--controller", "fixed", "--duration", "20",
                  "--no-figures", "--out", str(out))


def test_lockstep_sil_over_mavlink_has_the_in_process_u_sha256(fixed_run, tmp_path):
    m = _afsmc("sil", "paper-uncertain", "--transport", "mavlink-udp", "--duration", "20",
               "--no-figures", "--out", str(tmp_path))
    assert m["transport"] == "mavlink-udp" and m["sil_mode"] == "lockstep"
    assert m["u_sha256"] == fixed_run["u_sha256"]
    assert m["rms_error_m"] == fixed_run["rms_error_m"]
    for f in ("metrics.json", "trace.csv", "link.tlog"):
        assert (tmp_path / f).stat().st_size > 0
    assert m["board"]["exit_status"] == 0
    assert m["board"]["counters"]["steps"] == 20 * 500
    assert m["board"]["counters"]["link_rx_bad_crc"] == 0


def test_unpinned_lockstep_sil_busy_polls_both_sides_and_stays_transparent(fixed_run, tmp_path):
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one CPU here: an unpinned run does not busy-poll (spin_us_for)")
    m = _afsmc("sil", "paper-uncertain", "--transport", "mavlink-udp", "--duration", "20",
               "--no-pin", "--no-figures", "--out", str(tmp_path))
    sched = m["scheduling"]
    assert (sched["pinned_cpu"], sched["spin_us"]) == (None, 50)
    assert m["u_sha256"] == fixed_run["u_sha256"]
    assert m["board"]["counters"]["steps"] == 20 * 500
    # the host's count: its C exchange polled, and the board answered while it did
    assert sched["host_spin"]["caught"] > 0, sched
    # the board's own count: its spins were caught (the host answered while it polled)
    line = next(x for x in (tmp_path / "board.stderr").read_text().splitlines()
                if "lockstep spin 50 us:" in x)
    caught = int(line.split("caught ", 1)[1].split(",")[0])
    assert caught > 0, line


def test_pinned_lockstep_sil_does_not_busy_poll(built, tmp_path):
    m = _afsmc("sil", "paper-uncertain", "--transport", "mavlink-udp", "--duration", "2",
               "--no-figures", "--no-reference", "--out", str(tmp_path))
    assert m["scheduling"]["spin_us"] == 0 and m["scheduling"]["pinned_cpu"] is not None
    assert "host_spin" not in m["scheduling"]
    assert "lockstep spin" not in (tmp_path / "board.stderr").read_text()


def test_signed_lockstep_sil_is_transparent_too(fixed_run, tmp_path):
    m = _afsmc("sil", "paper-uncertain", "--transport", "mavlink-udp", "--duration", "20",
               "--signing-key", "a5" * 32, "--no-figures", "--out", str(tmp_path))
    assert m["u_sha256"] == fixed_run["u_sha256"]
    assert m["board"]["counters"]["link_rx_unsigned"] == 0
    assert m["board"]["counters"]["link_rx_bad_signature"] == 0


def test_link_tlog_is_read_by_mavlogdump(built, tmp_path):
    _afsmc("sil", "paper-known", "--transport", "mavlink-udp", "--duration", "1",
           "--no-figures", "--out", str(tmp_path))
    tlog = tmp_path / "link.tlog"
    tool = BINDIR / "mavlogdump.py"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # standard messages with pymavlink's default dialect
    r = subprocess.run([PY, str(tool), "--types", "PARAM_VALUE,COMMAND_ACK,PARAM_SET", str(tlog)],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    assert "PARAM_VALUE" in r.stdout and "COMMAND_ACK" in r.stdout and "CTL_MASS_HAT" in r.stdout
    # the dialect's own messages, with the dialect the build placed beside pymavlink's
    r = subprocess.run([PY, str(tool), "--dialect", "afsmc_board", "--types", "AFSMC_THRUST",
                        str(tlog)], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if "AFSMC_THRUST" in ln]
    assert len(lines) == 500 and "seq : 499" in lines[-1]


def test_realtime_sil_over_mavlink_keeps_wall_clock_pace_and_reports_jitter(built, tmp_path):
    m = _afsmc("sil", "paper-known", "--transport", "mavlink-udp", "--realtime", "--duration", "2",
               "--no-figures", "--out", str(tmp_path))
    assert m["sil_mode"] == "realtime"
    assert 0.8 < m["realtime_factor"] < 1.05
    b = m["board"]
    assert b["mode_at_end"] == "ARMED" and b["counters"]["watchdog_trips"] == 0
    assert b["counters"]["steps"] >= 900  # 1000 periods of 2 ms
    assert b["late_replies"] < 100
    assert 0 < b["timing"]["jitter_mean_s"] < 2e-3
