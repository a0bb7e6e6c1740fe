"""The board layer (firmware/board/) through its CAN adapter, in process (ctypes on
build/host/libthruster_board.so): the same C code as the board process, with no bus. Modes,
parameters, watchdog, thrust limits and drop counters; the vcan group repeats the essentials
over a real bus."""

from __future__ import annotations

import subprocess

import pytest

from afsmc.firmware import FixedController, convert
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop
from afsmc.controller import ControlOutput
from support import REPO_ROOT, boardlib
from afsmc.params import board_params_from_raw
from support.can_host import ID, M, CanHost
AFSMC_ERR_CENTRES = 12


@pytest.fixture(scope="module")
def lib():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), "board"], check=True, stdout=subprocess.DEVNULL)
    return boardlib.load()


class Host(CanHost):
    """Speaks the DBC to an in-process board."""

    def read(self, pname):
        return self.read_ack(pname)

    def configure(self, scenario):
        raw = convert.to_raw_params(scenario.controller, scenario.sim.control_rate_hz)
        for n, v in board_params_from_raw(raw).items():
            ack = self.write(n, v)
            assert ack["status"] == 0 and ack["value"] == v, (n, ack)

    def step(self, seq, t_us, raw):
        s = seq % 256
        self.send("SETPOINT_POS", z_d=raw.z_d_um, z_d_dot=raw.z_d_dot_um_s, seq=s)
        self.send("SETPOINT_ACC", z_d_ddot=raw.z_d_ddot_um_s2, seq=s, time=t_us % (1 << 32))
        fr = self.send("STATE", depth=raw.depth_um, velocity=raw.velocity_um_s, seq=s)
        th = self.decode(fr, "THRUST")
        return th[0] if th else None


class FrameController:
    name = "board-inprocess"

    def __init__(self, host):
        self.host, self.seq = host, 0

    def step(self, inp):
        th = self.host.step(self.seq, round(inp.t_s * 1e6), convert.quantise_input(inp))
        assert th is not None and th["seq"] == self.seq % 256
        self.seq += 1
        return ControlOutput(u_N=th["thrust"] / 1e6, s_m_s=0.0, d_hat_N=0.0, K_N=0.0,
                             u_raw=th["thrust"])

    def close(self):
        pass


@pytest.fixture
def scenario():
    return load_scenario("paper-known", [], 1.0)


@pytest.fixture
def armed(lib, scenario):
    h = Host(lib)
    h.configure(scenario)
    assert h.cmd(1)["result"] == 0
    return h


def raw(depth=0, vel=0, zd=0, zdd=0, zddd=0):
    return convert.RawInput(depth, vel, zd, zdd, zddd)


def test_lockstep_through_the_can_adapter_gives_the_fixed_controllers_thrust_words(lib, scenario):
    h = Host(lib)
    h.configure(scenario)
    assert h.cmd(1)["result"] == 0
    sil = run_closed_loop(scenario, FrameController(h))          # 500 steps, seq wraps
    ref = run_closed_loop(scenario, FixedController(scenario))
    assert len(sil.u_raw) == 500
    assert sil.u_raw == ref.u_raw


def test_thrust_is_zero_and_flagged_until_armed(lib):
    h = Host(lib)
    th = h.step(0, 0, raw(depth=100000))
    assert th["thrust"] == 0 and th["forced_zero"] == 1 and th["mode"] == 0


def test_out_of_range_parameter_write_is_refused_and_the_old_value_reported(lib):
    h = Host(lib)
    old = h.read("BRD_WDG_US")["value"]
    assert old == 20000  # default watchdog 20 ms
    ack = h.write("BRD_WDG_US", 999)  # below its 1000 us minimum
    assert ack["status"] == 2 and ack["value"] == old
    assert h.read("BRD_WDG_US")["value"] == old
    ack = h.write("CTL_MU", 65535)  # mu < 1
    assert ack["status"] == 2 and ack["value"] == 65536
    assert h.counters()["param_rejected"] == 2


def test_unknown_parameter_index_is_answered_unknown(lib):
    h = Host(lib)
    ack = h.decode(h.send("PARAM_WRITE", index=200, value=1), "PARAM_ACK")[0]
    assert ack["status"] == 1


def test_parameter_writes_are_refused_while_armed(armed):
    ack = armed.write("CTL_GAMMA", 0)
    assert ack["status"] == 3 and ack["value"] == round(150 * 65536)
    assert armed.cmd(2)["mode"] == 0  # disarm
    assert armed.write("CTL_GAMMA", 0)["status"] == 0


def test_arm_while_armed_answers_already_and_changes_nothing(armed):
    result = {str(n): int(i) for i, n in M["CMD_ACK"].get_signal_by_name("result").choices.items()}
    ack = armed.cmd(1)
    assert (ack["result"], ack["mode"]) == (result["ALREADY"], 1)


def test_arm_is_refused_when_the_core_refuses_the_configuration(lib):
    h = Host(lib)
    assert h.write("CTL_CENTRE_0", 100000)["status"] == 0  # above CENTRE_1: not increasing
    ack = h.cmd(1)
    assert ack["result"] == 1 and ack["detail"] == AFSMC_ERR_CENTRES and ack["mode"] == 0
    c = h.counters()
    assert c["cmd_rejected"] == 1 and c["mode"] == 0


def test_watchdog_trips_after_20ms_of_sample_time_without_a_state_and_needs_a_new_arm(armed):
    t = 0
    for k in range(5):
        th = armed.step(k, t, raw(zd=1000))
        assert th["mode"] == 1
        t += 2000
    last_sample_t = t - 2000
    # setpoints keep coming (the clock advances), state samples stop
    seq = 5
    tripped_at = None
    for k in range(20):
        fr = armed.send("SETPOINT_POS", z_d=1000, z_d_dot=0, seq=seq % 256)
        fr += armed.send("SETPOINT_ACC", z_d_ddot=0, seq=seq % 256, time=t)
        st = Host.decode(fr, "STATUS")
        if st and st[-1]["mode"] == 2:
            tripped_at = t
            break
        seq += 1
        t += 2000
    assert tripped_at is not None
    assert tripped_at - last_sample_t == 22000  # first time beyond 20 ms
    th = armed.step(seq + 1, t + 2000, raw(zd=1000))
    assert th["mode"] == 2 and th["thrust"] == 0 and th["forced_zero"] == 1
    c = armed.counters()
    assert c["watchdog_trips"] == 1 and c["mode"] == 2
    # a new sample alone does not recover; a new arm does
    th = armed.step(seq + 2, t + 4000, raw(zd=1000))
    assert th["mode"] == 2
    assert armed.cmd(1)["mode"] == 1
    th = armed.step(0, 0, raw(zd=1000))
    assert th["mode"] == 1 and th["forced_zero"] == 0 and th["thrust"] != 0


def test_watchdog_uses_the_monotonic_clock_in_realtime_mode(lib, scenario):
    h = Host(lib, lockstep=False)
    h.configure(scenario)
    h.b.tick(1_000_000)
    assert h.cmd(1)["result"] == 0
    h.step(0, 0, raw())
    h.b.tick(1_019_000)
    assert h.counters()["mode"] == 1
    h.b.tick(1_021_000)
    assert h.counters()["mode"] == 2


def test_board_thrust_limits_clamp_and_count(lib, scenario):
    h = Host(lib)
    h.configure(scenario)
    assert h.write("BRD_THR_MAX", 1_000_000)["status"] == 0   # +1 N
    assert h.write("BRD_THR_MIN", -1_000_000)["status"] == 0
    assert h.cmd(1)["result"] == 0
    fr = h.send("SETPOINT_POS", z_d=0, z_d_dot=0, seq=0)
    fr = h.send("SETPOINT_ACC", z_d_ddot=0, seq=0, time=0)
    fr = h.send("STATE", depth=-200000, velocity=0, seq=0)   # 0.2 m too shallow: push down
    th = Host.decode(fr, "THRUST")[0]
    tb = Host.decode(fr, "TELEM_B")[0]
    assert th["thrust"] == 1_000_000 and th["limited"] == 1 and tb["limit_events"] == 1


def test_inconsistent_thrust_limits_refuse_arm(lib):
    h = Host(lib)
    h.write("BRD_THR_MAX", -5)
    h.write("BRD_THR_MIN", 5)
    ack = h.cmd(1)
    assert ack["result"] == 1 and ack["detail"] == 100


def test_each_kind_of_bad_frame_is_dropped_counted_by_reason_and_control_goes_on(armed, scenario):
    ref = FixedController(scenario)
    good = [raw(depth=1000 * k, vel=50 * k, zd=900 * k) for k in range(6)]
    expect = [ref.step_raw(g).thrust_uN for g in good]
    got = [armed.step(0, 0, good[0])["thrust"], armed.step(1, 2000, good[1])["thrust"]]
    b = armed.b
    n_unknown = len(b.rx(0x123, b"\x01\x02")) + len(b.rx(0x180, bytes(8)))  # unknown, board's own id
    b.rx(ID["STATE"], bytes(8), extended=True)          # extended id
    b.rx(ID["STATE"], b"", remote=True)                 # remote frame
    assert n_unknown == 0
    for name in ("STATE", "SETPOINT_POS", "SETPOINT_ACC", "PARAM_WRITE", "PARAM_READ", "BOARD_CMD"):
        b.rx(ID[name], bytes(M[name].length + 1 if M[name].length < 8 else 7))   # wrong length
    oor = M["STATE"].encode({"depth": 0, "velocity": 6_000_000, "seq": 2}, scaling=False, strict=False)
    assert b.rx(ID["STATE"], oor) == []                  # out of range: no step
    assert armed.step(1, 2000, good[5]) is None          # repeated seq 1 (setpoint and state)
    assert armed.step(0, 0, good[5]) is None             # stale seq 0
    armed.send("SETPOINT_ACC", z_d_ddot=0, seq=9, time=2000)   # second half without its first
    got.append(armed.step(2, 4000, good[2])["thrust"])
    got.append(armed.step(3, 6000, good[3])["thrust"])
    c = armed.counters()
    assert c["drop_unknown_id"] == 4
    assert c["drop_bad_length"] == 6
    assert c["drop_out_of_range"] == 1
    assert c["drop_repeated_seq"] == 3   # SETPOINT_POS, SETPOINT_ACC, STATE of seq 1
    assert c["drop_stale_seq"] == 3      # the same three of seq 0
    assert c["drop_unpaired"] == 1
    assert c["mode"] == 1
    assert got == expect[:4]             # the bad frames changed nothing


def test_a_resent_lockstep_step_is_answered_again_without_a_second_step(armed):
    """A host that lost the THRUST sends the step's three frames again (issue 9): the setpoint
    halves are dropped as repeated, the identical STATE is answered with the same THRUST and
    no step; a repeated STATE with other words gets no answer."""
    first = armed.step(0, 0, raw(depth=1000, vel=50))
    again = armed.step(0, 0, raw(depth=1000, vel=50))
    assert again == first and again["step"] == 1
    assert armed.step(0, 0, raw(depth=1001, vel=50)) is None
    nxt = armed.step(1, 2000, raw(depth=1000, vel=50))
    assert nxt["seq"] == 1 and nxt["step"] == 2
    c = armed.counters()
    assert c["drop_repeated_seq"] == 6   # two resends x (POS, ACC, STATE)


def test_a_lost_state_is_taken_when_the_step_is_resent(armed, scenario):
    ref = FixedController(scenario)
    r0 = raw(depth=1000, vel=50, zd=900)
    s = 0
    armed.send("SETPOINT_POS", z_d=r0.z_d_um, z_d_dot=r0.z_d_dot_um_s, seq=s)
    armed.send("SETPOINT_ACC", z_d_ddot=r0.z_d_ddot_um_s2, seq=s, time=0)   # STATE lost
    th = armed.step(0, 0, r0)                                               # the resend
    assert th["thrust"] == ref.step_raw(r0).thrust_uN and th["step"] == 1
