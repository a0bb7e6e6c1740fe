"""The board's verdicts on its depth sensor, over its CAN adapter, in process: a stuck or an
implausible conversion never reaches the estimator (the ESC frame's baro_used), each is
counted (COUNTERS_E), and a sensor that gives nothing usable for SNS_TMO_US of board time
takes the board to FAILSAFE (thrust zero, the ESC neutral, STATUS.fault_sensor,
COUNTERS_D.sensor_lost) until the next ARM. protocol/FAULTS.md states the rules."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from afsmc.sensor_mode import SensorEmulator
from support import boardlib
from support.can_host import CanHost
from test_board_edges import REPO_ROOT
from test_board_sensor_mode import configure, scenario

ARMED, FAILSAFE = 1, 2


@pytest.fixture(scope="module")
def lib():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), "board"], check=True, stdout=subprocess.DEVNULL)
    return boardlib.load()


class Board(CanHost):
    """A sensor-mode board at 500 Hz, stepped with a setpoint of 1 m; words from the
    scenario's noise-free Bar30 model at a given depth."""

    def __init__(self, lib, **params: int) -> None:
        super().__init__(lib)
        self.sc = scenario("sensor.noise_mbar=0.0")
        configure(self, self.sc)
        for name, value in params.items():
            assert self.write(name, value)["status"] == 0, name
        self.model = SensorEmulator(self.sc).model
        self.rng = np.random.default_rng(0)
        self.k = 0
        assert self.cmd(1)["result"] == 0

    def words(self, depth_m: float) -> tuple[int, int]:
        return self.model.words(self.k * 0.002, depth_m, self.rng)

    def step(self, words: tuple[int, int] | None):
        """One period at board time k * 2 ms: (THRUST, ESC) as decoded."""
        seq, t_us = self.k & 0xFF, self.k * 2000
        self.send("SETPOINT_POS", z_d=1_000_000, z_d_dot=0, seq=seq)
        self.send("SETPOINT_ACC", z_d_ddot=0, seq=seq, time=t_us)
        if words is not None:
            assert self.send("SENSOR_BARO", d1=words[0], d2=words[1], seq=seq) == []
        fr = self.send("SENSOR_IMU", acc_z=0, seq=seq, acc_valid=0)
        self.k += 1
        return self.decode(fr, "THRUST")[0], self.decode(fr, "ESC")[0]

    def status(self):
        fr = self.b.rx(0x080, bytes([3]))            # STATUS_REQUEST
        return self.decode(fr, "STATUS")[0]


def test_a_sensor_that_stops_converting_is_lost_after_its_timeout_and_the_board_fails_safe(lib):
    h = Board(lib)
    used = []
    for k in range(51):                  # conversions every 20 ms up to t = 100 ms, then none
        th, esc = h.step(h.words(1.0 + 1e-4 * k) if k % 10 == 0 else None)
        used.append(esc["baro_used"])
    assert used[0] == 0 and sum(used) == 5          # the first held to confirm the next
    for _ in range(51, 151):             # up to t = 300 ms: 200 ms since the last one used
        th, esc = h.step(None)
    assert th["mode"] == ARMED and h.status()["fault_sensor"] == 0
    th, esc = h.step(None)               # 302 ms: beyond the timeout
    assert (th["mode"], th["forced_zero"], th["thrust"], esc["esc"]) == (FAILSAFE, 1, 0, 1500)
    st = h.status()
    assert (st["mode"], st["fault_sensor"], st["fault_watchdog"]) == (FAILSAFE, 1, 0)
    c = h.counters()
    # 100 periods with no conversion are no refused conversions
    assert (c["sensor_lost"], c["baro_rejected"], c["baro_stuck"], c["baro_implausible"]) == (1, 0, 0, 0)
    th, esc = h.step(h.words(1.0))       # a conversion does not undo it: only ARM does
    assert (th["mode"], th["thrust"], esc["baro_used"]) == (FAILSAFE, 0, 0)
    assert h.cmd(1)["result"] == 0
    st = h.status()
    assert (st["mode"], st["fault_sensor"]) == (ARMED, 0) and h.counters()["sensor_lost"] == 1


def test_stuck_and_implausible_conversions_never_reach_the_estimator_and_are_counted(lib):
    h = Board(lib)
    for k in range(3):                   # live words: the first held, then used
        th, esc = h.step(h.words(1.0 + 1e-3 * k))
        assert esc["baro_used"] == (k > 0)
    stuck = h.words(1.005)
    got = [h.step(stuck)[1]["baro_used"] for _ in range(30)]
    # the 25th time it came, it had repeated the word before it 24 times (SNS_STUCK_N)
    assert "".join(map(str, got)) == "1" * 24 + "0" * 6
    c = h.counters()
    assert (c["baro_stuck"], c["baro_implausible"], c["baro_rejected"]) == (6, 0, 0)
    th, esc = h.step(h.words(1.0 + 0.5 + 0.01))     # 0.5 m gate: 0.51 m off the estimate
    assert esc["baro_used"] == 0 and th["mode"] == ARMED
    th, esc = h.step(h.words(1.004))
    assert esc["baro_used"] == 1
    c = h.counters()
    assert (c["baro_stuck"], c["baro_implausible"]) == (6, 1)


def test_garbage_right_after_arm_never_initialises_the_depth(lib):
    """The first conversion after ARM has no estimate to be judged against: it is held, and
    only a next one within the gate of it starts the estimator. Garbled words (depths far
    apart) keep the thrust at zero, whatever they say."""
    h = Board(lib)
    rng = np.random.default_rng(5)
    for _ in range(20):
        depth = float(rng.uniform(5.0, 250.0))
        th, esc = h.step(h.words(depth))
        assert (esc["baro_used"], th["thrust"], th["forced_zero"]) == (0, 0, 1)
    assert h.counters()["baro_implausible"] == 19


def test_the_esc_frame_says_saturated_exactly_when_the_force_is_beyond_the_curves_end(lib):
    # the default curve ends at 2 x 40.2 N in reverse; 1 m off the setpoint the core asks far
    # more (the gate widened so that the 1 m step is taken)
    h = Board(lib, SNS_GATE_UM=5_000_000)
    h.step(h.words(1.0))
    th, esc = h.step(h.words(1.0))                  # on the setpoint, at rest: inside
    assert esc["saturated"] == 0 and th["thrust"] != 0 and 1100 < esc["esc"] < 1900
    for _ in range(3):
        h.step(h.words(0.0))
    th, esc = h.step(h.words(0.0))                  # 1 m above it: beyond the reverse end
    assert th["thrust"] < -2 * 40_200_000 and (esc["esc"], esc["saturated"]) == (1100, 1)


def test_counters_e_reserved_word_is_zero(lib):
    h = Board(lib)
    fr = h.b.rx(0x080, bytes([3]))                   # STATUS_REQUEST
    raw = [f.data for f in fr if f.id == 0x1F6]
    assert len(raw) == 1 and bytes(raw[0][6:8]) == b"\x00\x00"


def test_a_resent_sensor_sample_after_failsafe_gets_zero_thrust_and_a_neutral_esc(lib):
    """Fuzzing finding (tests/fuzz/regressions/can/republished-sensor-thrust-after-sensor-loss):
    the sensor sample's resend path answered a board no longer ARMED with its last ARMED
    THRUST and ESC pulse, a thrust from a board in failsafe."""
    h = Board(lib)
    for _ in range(3):
        th, esc = h.step(h.words(1.2))                  # 0.2 m below the setpoint: a thrust
    assert th["mode"] == ARMED and th["thrust"] != 0 and esc["esc"] != 1500
    seq = (h.k - 1) & 0xFF
    h.send("SIM_TIME", time=(h.k - 1) * 2000 + 30_000)  # 30 ms without a sample: watchdog
    assert h.status()["mode"] == FAILSAFE
    fr = h.send("SENSOR_IMU", acc_z=0, seq=seq, acc_valid=0)   # the host resends that step
    th, esc = h.decode(fr, "THRUST")[0], h.decode(fr, "ESC")[0]
    assert (th["seq"], th["thrust"], th["forced_zero"], th["mode"]) == (seq, 0, 1, FAILSAFE)
    assert (esc["esc"], esc["saturated"], esc["baro_used"]) == (1500, 0, 0)
