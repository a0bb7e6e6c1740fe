"""The closed loop's C kernel (afsmc.loop_kernel, issue 15) computes exactly what afsmc.sim's
Python loop computes: the same trace bit for bit and the same thrust words (the paper cases'
u_sha256) in process, the same datagrams on the wire over MAVLink/UDP (every
AFSMC_STATE_SAMPLE byte for byte, every AFSMC_THRUST payload), d(t) of every component kind
and both references; the kernel's CRC is MAVLink's; without the kernel the Python loop runs."""

from __future__ import annotations

import ctypes
import json
import random
from pathlib import Path

import numpy as np
import pytest

from afsmc import loop_kernel
from afsmc.errors import UserError
from afsmc.firmware import convert
from afsmc.firmware.controller import FixedController
from afsmc.metrics import u_sha256
from afsmc.params import board_params_from_raw
from afsmc.scenario import load_scenario
from afsmc.sim import TRACE_COLUMNS, run_closed_loop
from afsmc.transport import mavlink_dialect as md
from afsmc.transport.base import (LinkController, configure_and_arm, find_board_binary,
                                  start_board)
from afsmc.transport.mavlink_udp import MavlinkUdpLink, check_frame, crc_mcrf4xx

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = json.loads((ROOT / "tests/data/golden_outputs.json").read_text())
COLS = TRACE_COLUMNS + ("z_d_dot", "z_d_ddot")

pytestmark = pytest.mark.skipif(loop_kernel.load() is None,
                                reason="build/host/libafsmc_loop.so not built (make firmware)")


def _golden_sha(name: str) -> str:
    return GOLDEN["closed_loop"][name]["u_sha256"]


def _table(trace) -> bytes:
    return np.stack([getattr(trace, c) for c in COLS]).tobytes()


class Spy:
    """A controller's c_stepper, recorded (the kernel really ran)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.name = inner.name
        self.stepper = None
        self.step = inner.step
        if hasattr(inner, "step_values"):
            self.step_values = inner.step_values

    def c_stepper(self):
        self.stepper = self.inner.c_stepper()
        return self.stepper


def _both(scenario, make, monkeypatch):
    """(trace with the kernel, trace with the Python loop)."""
    spy = Spy(make())
    fast = run_closed_loop(scenario, spy)
    assert spy.stepper is not None, "the kernel did not run"
    monkeypatch.setenv(loop_kernel.ENV_VAR, "python")
    spy2 = Spy(make())
    slow = run_closed_loop(scenario, spy2)
    assert spy2.stepper is None
    monkeypatch.delenv(loop_kernel.ENV_VAR)
    return fast, slow


@pytest.mark.parametrize("name", ["paper-known", "paper-uncertain"])
def test_in_process_kernel_is_the_python_loop_and_keeps_the_paper_u_sha256(name, monkeypatch):
    sc = load_scenario(name, [])
    fast, slow = _both(sc, lambda: FixedController(sc), monkeypatch)
    assert fast.u_raw == slow.u_raw
    assert _table(fast) == _table(slow)
    assert u_sha256(fast.u_raw) == _golden_sha(name)


SCENARIO = """
name = "kernel-kinds"
[sim]
duration_s = 6.0
plant_rate_hz = 1500
control_rate_hz = 500
[plant]
mass_kg = 52.0
drag_coeff = 260.0
[controller]
mass_hat_kg = 50.0
drag_hat = 250.0
mu = 1.1
drag_bound = 25.0
delta_N = 5.0
lambda = 0.6
eta = 0.1
phi = 0.01
gamma = 150.0
centers = [-5.0e-3, -1.0e-3, -0.5e-3, 0.0, 0.5e-3, 1.0e-3, 5.0e-3]
smoothing = "sat"
[reference]
{reference}
[disturbance]
components = [
  {{ kind = "sine", amplitude_N = 5.0, frequency_hz = 0.1, phase_rad = 0.3 }},
  {{ kind = "sine", amplitude_N = 2.0, frequency_hz = 1.3, phase_rad = 0.0 }},
  {{ kind = "step", time_s = 2.0005, amplitude_N = -4.0 }},
  {{ kind = "constant", value_N = 1.25 }},
  {{ kind = "noise", std_N = 1.5, cutoff_hz = 3.0, seed = 7 }},
]
[initial]
depth_m = 0.1
velocity_m_s = -0.05
"""


@pytest.mark.parametrize("reference", ['kind = "constant"\ndepth_m = 0.4',
                                       'kind = "cosine"\namplitude_m = 0.5\nomega_rad_s = 0.7'])
def test_every_disturbance_kind_and_both_references(reference, tmp_path, monkeypatch):
    p = tmp_path / "kinds.toml"
    p.write_text(SCENARIO.format(reference=reference))
    sc = load_scenario(str(p), [])
    assert sc.sim.substeps == 3
    fast, slow = _both(sc, lambda: FixedController(sc), monkeypatch)
    assert fast.u_raw == slow.u_raw
    assert _table(fast) == _table(slow)


def test_a_diverging_plant_stops_both_loops_with_the_same_error(tmp_path, monkeypatch):
    p = tmp_path / "kinds.toml"
    p.write_text(SCENARIO.format(reference='kind = "constant"\ndepth_m = 0.4')
                 .replace("mass_kg = 52.0", "mass_kg = 0.0005"))
    sc = load_scenario(str(p), [])
    errors = []
    for env in (None, "python"):
        if env:
            monkeypatch.setenv(loop_kernel.ENV_VAR, env)
        with pytest.raises(UserError) as e:
            run_closed_loop(sc, FixedController(sc))
        errors.append(str(e.value))
    assert "diverged" in errors[0] and errors[0] == errors[1]


def test_without_the_library_the_python_loop_runs(monkeypatch):
    sc = load_scenario("paper-known", ["sim.duration_s=1.0"])
    monkeypatch.setenv(loop_kernel.ENV_VAR, "/nonexistent/libafsmc_loop.so")
    loop_kernel.reset()
    try:
        spy = Spy(FixedController(sc))
        tr = run_closed_loop(sc, spy)
        assert spy.stepper is None and len(tr.u_raw) == 500
    finally:
        monkeypatch.delenv(loop_kernel.ENV_VAR)
        loop_kernel.reset()
    assert loop_kernel.load() is not None


def test_kernel_crc_is_mavlinks():
    lib = loop_kernel.load()
    rng = random.Random(3)
    for n in list(range(0, 70)) + [255, 300, 4096]:
        data = bytes(rng.randrange(256) for _ in range(n))
        assert lib.mk_crc(data, n) == crc_mcrf4xx(data), n


def _tlog_frames(path: Path) -> list[bytes]:
    b = path.read_bytes()
    i, out = 0, []
    while i < len(b):
        i += 8
        assert b[i] == 0xFD
        n = 10 + b[i + 1] + 2 + (13 if b[i + 2] & 1 else 0)
        out.append(b[i:i + n])
        i += n
    return out


def _run_mavlink(sc, out: Path) -> tuple:
    binary = find_board_binary()
    out.mkdir(parents=True, exist_ok=True)
    link = MavlinkUdpLink(log_path=out / "link.tlog")
    proc = start_board(link, binary, "lockstep", out / "board.stderr", 10.0)
    try:
        raw = convert.to_raw_params(sc.controller, sc.sim.control_rate_hz)
        configure_and_arm(link, board_params_from_raw(raw))
        ctl = LinkController(link, "lockstep", control_dt_s=sc.sim.control_dt_s)
        spy = Spy(ctl)
        trace = run_closed_loop(sc, spy)
        state = (ctl.seq, ctl.last_mode, ctl.stale_setpoints, ctl._tel, link.bad_rx)
    finally:
        link.close()
        proc.stop()
    return trace, spy.stepper is not None, state, _tlog_frames(out / "link.tlog")


@pytest.mark.parametrize("name", ["paper-known", "paper-uncertain"])
def test_mavlink_kernel_sends_the_same_bytes_and_gets_the_same_u_sha256(name, tmp_path,
                                                                        monkeypatch):
    sc = load_scenario(name, ["sim.duration_s=4.0"])
    fast, used, st_fast, f_fast = _run_mavlink(sc, tmp_path / "c")
    assert used, "the kernel did not run"
    monkeypatch.setenv(loop_kernel.ENV_VAR, "python")
    slow, used, st_slow, f_slow = _run_mavlink(sc, tmp_path / "py")
    assert not used
    assert fast.u_raw == slow.u_raw
    assert _table(fast) == _table(slow)
    assert st_fast == st_slow and st_fast[0] == 2000 and st_fast[4] == 0
    d = md.load()
    mid = lambda f: f[7] | f[8] << 8 | f[9] << 16
    sample, thrust = d.MAVLINK_MSG_ID_AFSMC_STATE_SAMPLE, d.MAVLINK_MSG_ID_AFSMC_THRUST
    # the host's frames byte for byte but the MAVLink sequence number (where the run starts
    # it depends on the configuration's resends) and so the CRC, which must be right and the
    # sequence number consecutive; the board's replies by payload (their sequence number
    # also counts its wall-clock heartbeats)
    mine = [[f for f in fs if mid(f) == sample] for fs in (f_fast, f_slow)]
    assert len(mine[0]) == len(mine[1]) == 2000
    crc_extra = d.MAVLink_afsmc_state_sample_message.crc_extra
    for frames in mine:
        s0 = frames[0][4]
        assert [f[4] for f in frames] == [(s0 + i) % 256 for i in range(len(frames))]
        assert all(check_frame(f, crc_extra, None) is not None for f in frames)
    strip = lambda f: f[:4] + f[5:-2]
    assert [strip(f) for f in mine[0]] == [strip(f) for f in mine[1]]
    pay = lambda fs: [f[10:10 + f[1]] for f in fs if mid(f) == thrust]
    assert pay(f_fast) == pay(f_slow) and len(pay(f_fast)) == 2000
    # and the in-process run's words: a lockstep run is transparent
    inproc = run_closed_loop(sc, FixedController(sc))
    assert fast.u_raw == inproc.u_raw


def test_a_board_that_does_not_answer_is_the_same_link_error_on_both_paths(tmp_path,
                                                                            monkeypatch):
    import signal

    from afsmc.transport.base import LinkError

    sc = load_scenario("paper-known", ["sim.duration_s=1.0"])
    msgs = []
    for env in (None, "python"):
        if env:
            monkeypatch.setenv(loop_kernel.ENV_VAR, env)
        link = MavlinkUdpLink(log_path=tmp_path / f"{env}.tlog")
        proc = start_board(link, find_board_binary(), "lockstep", tmp_path / "board.stderr", 10.0)
        try:
            raw = convert.to_raw_params(sc.controller, sc.sim.control_rate_hz)
            configure_and_arm(link, board_params_from_raw(raw))
            ctl = LinkController(link, "lockstep", reply_timeout_s=0.5,
                                 control_dt_s=sc.sim.control_dt_s)
            proc.proc.send_signal(signal.SIGSTOP)
            with pytest.raises(LinkError) as e:
                run_closed_loop(sc, ctl)
            msgs.append(str(e.value))
            assert ctl.seq == 0 and link.datagrams_tx >= 2
        finally:
            proc.proc.send_signal(signal.SIGCONT)
            link.close()
            proc.stop()
    assert "no thrust reply to sample seq 0 within 0.5 s (2 tries)" in msgs[0]
    assert msgs[0] == msgs[1]


def test_the_bindings_struct_mirrors_have_the_c_structs_sizes_and_a_wrong_one_is_refused():
    from afsmc.transport.mavlink_udp import _MkCtx

    lib = loop_kernel.load()
    assert lib.lk_sizeof_run() == ctypes.sizeof(loop_kernel.LkRun)
    assert lib.mk_sizeof_ctx() == ctypes.sizeof(_MkCtx)
    with pytest.raises(RuntimeError, match="LkRun is 8 bytes.*make firmware"):
        loop_kernel.check_mirror(8, loop_kernel.LkRun, "libafsmc_loop.so")
