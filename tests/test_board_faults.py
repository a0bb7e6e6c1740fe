"""The board's side of faults, in process (no bus, no socket): the lockstep sim clock
(SIM_TIME / AFSMC_SIM_TIME) runs the watchdog when no sample comes and never goes back; CAN
error frames are counted and bus-off is link loss; and the regressions of what fuzzing found
(tests/fuzz/regressions): a repeated sample never gets a FAILSAFE board's old thrust, and ARM
refuses board limits that lie outside the core's clamp."""

from __future__ import annotations

import subprocess

import pytest

from support import REPO_ROOT, boardlib
from support.can_host import CMD, ID, CanHost

ERR_PROT, ERR_BUSOFF, ERR_RESTARTED = 0x008, 0x040, 0x100
DISARMED, ARMED, FAILSAFE = 0, 1, 2


@pytest.fixture(scope="module")
def lib():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), "board"], check=True, stdout=subprocess.DEVNULL)
    return boardlib.load()


class Host(CanHost):
    def arm(self):
        return self.cmd(CMD["ARM"])

    def step(self, seq: int, t_us: int, depth: int = 200_000):
        self.send("SETPOINT_POS", z_d=0, z_d_dot=0, seq=seq % 256)
        self.send("SETPOINT_ACC", z_d_ddot=0, seq=seq % 256, time=t_us)
        return self.send("STATE", depth=depth, velocity=0, seq=seq % 256)

    def status(self):
        fr = self.b.rx(ID["BOARD_CMD"], bytes([CMD["STATUS_REQUEST"]]))
        return self.decode(fr, "STATUS")[0]

    def sim_time(self, t_us: int):
        return self.send("SIM_TIME", time=t_us)


def test_sim_time_trips_the_watchdog_on_board_time_when_no_sample_comes(lib):
    h = Host(lib)
    h.arm()
    h.step(0, 1_000_000)
    h.sim_time(1_020_000)                       # exactly the watchdog's 20 ms: still armed
    assert h.status()["mode"] == ARMED
    fr = h.sim_time(1_020_001)
    st = h.decode(fr, "STATUS")[0]              # the mode change is announced at once
    assert st["mode"] == FAILSAFE and st["fault_watchdog"] == 1 and st["board_time"] == 1_020_001
    assert h.counters()["watchdog_trips"] == 1


def test_sim_time_never_moves_the_clock_back_and_a_late_setpoint_does_not_either(lib):
    h = Host(lib)
    h.arm()
    h.step(0, 1_000_000)
    h.sim_time(1_010_000)
    h.sim_time(1_004_000)                        # older: ignored
    assert h.status()["board_time"] == 1_010_000
    h.step(1, 1_002_000)                          # a delayed sample, stamped before the clock
    st = h.status()
    assert st["board_time"] == 1_010_000 and st["mode"] == ARMED
    h.sim_time(1_030_001)                         # 20 ms + 1 after the delayed sample arrived
    assert h.status()["mode"] == FAILSAFE


def test_sim_time_before_the_first_setpoint_after_arm_sets_nothing(lib):
    h = Host(lib)
    h.arm()
    h.sim_time(5_000_000)
    assert h.status()["mode"] == ARMED and h.status()["board_time"] == 0


def test_error_frames_are_counted_and_bus_off_is_link_loss(lib):
    h = Host(lib)
    h.arm()
    h.step(0, 1_000_000)
    h.b.rx_error(ERR_PROT)
    h.b.rx_error(ERR_PROT)
    c = h.counters()
    assert (c["bus_errors"], c["bus_off"], c["link_lost"], c["mode"]) == (2, 0, 0, ARMED)
    assert c["drop_unknown_id"] == 0              # no longer counted as an unknown frame
    fr = h.b.rx_error(ERR_BUSOFF)
    st = h.decode(fr, "STATUS")[0]
    assert st["mode"] == FAILSAFE and st["fault_bus_off"] == 1 and st["fault_watchdog"] == 0
    th = h.decode(h.step(1, 1_002_000), "THRUST")[0]
    assert th["forced_zero"] == 1 and th["thrust"] == 0
    h.b.rx_error(ERR_RESTARTED)
    st = h.status()
    assert st["fault_bus_off"] == 0 and st["mode"] == FAILSAFE   # only a new ARM leaves it
    c = h.counters()
    assert (c["bus_errors"], c["bus_off"], c["link_lost"]) == (4, 1, 1)
    assert h.arm()["result"] == 0 and h.status()["mode"] == ARMED


def test_bus_off_while_disarmed_is_counted_but_changes_no_mode(lib):
    h = Host(lib)
    h.b.rx_error(ERR_BUSOFF)
    c = h.counters()
    assert (c["bus_off"], c["link_lost"], c["mode"]) == (1, 0, DISARMED)


def test_a_repeated_state_after_failsafe_gets_a_forced_zero_thrust_not_the_old_one(lib):
    """Fuzzing finding (tests/fuzz/regressions/can/republished-thrust-in-failsafe): the
    lockstep resend path answered a FAILSAFE board's repeated STATE with the last ARMED
    THRUST, a non-zero thrust from a board in failsafe."""
    h = Host(lib)
    h.arm()
    first = h.decode(h.step(0, 1_000_000), "THRUST")[0]
    assert first["thrust"] != 0 and first["mode"] == ARMED
    h.sim_time(1_030_000)                                      # watchdog: FAILSAFE
    again = h.send("STATE", depth=200_000, velocity=0, seq=0)  # the host resends step 0
    th = h.decode(again, "THRUST")[0]
    assert (th["seq"], th["thrust"], th["forced_zero"], th["mode"]) == (0, 0, 1, FAILSAFE)
    assert h.decode(again, "TELEM_A") == []


def test_a_refused_arm_keeps_the_lockstep_answer_to_a_repeated_state(lib):
    """Only an ARM that succeeds forgets the last arming's output; a refused one leaves the
    board as it was, and a resent STATE is answered as before (thrust zero in FAILSAFE)."""
    h = Host(lib)
    h.arm()
    h.step(0, 1_000_000)
    h.sim_time(1_030_000)                                      # watchdog: FAILSAFE
    assert h.write("BRD_THR_MIN", 1)["status"] == 0            # min > max (0): ARM refused
    assert h.write("BRD_THR_MAX", 0)["status"] == 0
    ack = h.decode(h.b.rx(ID["BOARD_CMD"], bytes([1])), "CMD_ACK")[0]
    assert ack["result"] == 1 and ack["mode"] == FAILSAFE
    th = h.decode(h.send("STATE", depth=200_000, velocity=0, seq=0), "THRUST")
    assert [(t["seq"], t["thrust"], t["forced_zero"], t["mode"]) for t in th] == [(0, 0, 1, FAILSAFE)]


def test_a_repeated_state_while_armed_still_gets_the_same_thrust_again(lib):
    h = Host(lib)
    h.arm()
    first = h.decode(h.step(0, 1_000_000), "THRUST")[0]
    again = h.decode(h.send("STATE", depth=200_000, velocity=0, seq=0), "THRUST")[0]
    assert again == first


@pytest.mark.parametrize("name, value", [("BRD_THR_MIN", 500_000_001), ("BRD_THR_MAX", -500_000_001)])
def test_arm_refuses_board_limits_outside_the_cores_clamp(lib, name, value):
    """Fuzzing finding (tests/fuzz/regressions/params/board-limits-outside-core-limit): a
    board limit beyond the core's +-CTL_THR_LIM clamped u to beyond the thruster's range."""
    h = Host(lib)
    if name == "BRD_THR_MIN":
        h.write("BRD_THR_MAX", 600_000_000)
    else:
        h.write("BRD_THR_MIN", -600_000_000)
    assert h.write(name, value)["status"] == 0
    ack = h.arm()
    assert ack["result"] == 1 and ack["detail"] == 101 and h.status()["mode"] == DISARMED
    h.write(name, 500_000_000 if name == "BRD_THR_MIN" else -500_000_000)  # at the edge: taken
    assert h.arm()["result"] == 0
