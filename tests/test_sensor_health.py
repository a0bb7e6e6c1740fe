"""The board's checks of its depth sensor (firmware/sensor/sensor_health.c, through
build/host/libafsmc_io.so): every edge against the rule as protocol/FAULTS.md states it, with
hand-set words and depths. The float reference's copy of the rules (afsmc.sensor_mode
.HealthRules) is held to the same expectations."""

from __future__ import annotations

import subprocess

import pytest

from afsmc.firmware import io_lib
from afsmc.sensor_mode import HealthRules
from test_board_edges import REPO_ROOT

A, B = 8_400_000, 8_400_017     # two pressure words
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), io_lib.LIB_TARGET], check=True,
                   stdout=subprocess.DEVNULL)


def verdicts(h: io_lib.SensorHealth, conversions, est=(False, 0)) -> list[str]:
    return [h.check(d1, z, *est) for d1, z in conversions]


def test_a_pressure_word_repeated_stuck_n_times_is_refused_and_a_new_word_is_used():
    h = io_lib.SensorHealth(timeout_us=0, gate_um=0, stuck_n=3)
    # repeats 0, 1, 2, 3, 4: refused from the third repeat; a new word starts again
    assert verdicts(h, [(A, 0)] * 5 + [(B, 0), (B, 0)]) == \
        ["use", "use", "use", "stuck", "stuck", "use", "use"]


def test_stuck_n_1_refuses_the_first_repeat_and_0_never_refuses():
    assert verdicts(io_lib.SensorHealth(0, 0, 1), [(A, 0)] * 3) == ["use", "stuck", "stuck"]
    assert verdicts(io_lib.SensorHealth(0, 0, 0), [(A, 0)] * 50) == ["use"] * 50


def test_a_stuck_word_stays_refused_after_a_reset_and_a_live_one_is_held_then_used():
    h = io_lib.SensorHealth(timeout_us=0, gate_um=500_000, stuck_n=2)
    assert verdicts(h, [(A, 1000)] * 3) == ["held", "use", "stuck"]
    h.lib.sh_reset(io_lib.ctypes.byref(h.state), 0)
    assert verdicts(h, [(A, 1000), (B, 1000), (B + 1, 1000)]) == ["stuck", "held", "use"]


def test_after_a_reset_the_first_conversion_is_held_and_the_next_must_agree_within_the_gate():
    h = io_lib.SensorHealth(timeout_us=0, gate_um=500_000, stuck_n=0)
    assert verdicts(h, [(A, 1_000_000), (A + 1, 1_500_000)]) == ["held", "use"]   # at the gate
    h = io_lib.SensorHealth(timeout_us=0, gate_um=500_000, stuck_n=0)
    # beyond it: refused, and the next one is judged against the refused one (the latest two
    # must agree before the estimator starts)
    assert verdicts(h, [(A, 1_000_000), (A + 1, 1_500_001), (A + 2, 1_500_101)]) == \
        ["held", "implausible", "use"]


def test_against_an_estimate_the_gate_is_inclusive_both_ways():
    h = io_lib.SensorHealth(timeout_us=0, gate_um=500_000, stuck_n=0)
    est = (True, 1_000_000)
    assert verdicts(h, [(A, 1_500_000), (A + 1, 1_500_001), (A + 2, 500_000), (A + 3, 499_999)],
                    est) == ["use", "implausible", "use", "implausible"]


def test_the_gate_takes_the_widest_depths_without_overflow():
    h = io_lib.SensorHealth(timeout_us=0, gate_um=100_000_000, stuck_n=0)
    assert verdicts(h, [(A, INT32_MIN), (A + 1, INT32_MAX)], (True, INT32_MAX)) == \
        ["implausible", "use"]
    assert verdicts(h, [(A + 2, INT32_MAX)], (True, INT32_MIN)) == ["implausible"]


def test_gate_0_uses_every_conversion_the_first_at_once():
    h = io_lib.SensorHealth(timeout_us=0, gate_um=0, stuck_n=0)
    assert verdicts(h, [(A, 0), (A + 1, INT32_MAX), (A + 2, INT32_MIN)]) == ["use"] * 3


def test_lost_only_after_more_than_the_timeout_without_a_used_conversion_and_latched():
    h = io_lib.SensorHealth(timeout_us=200_000, gate_um=0, stuck_n=0, now_us=1_000)
    assert h.lost(False, 201_000) is False            # exactly the timeout
    assert h.lost(False, 201_001) is True
    assert h.lost(True, 201_002) is True              # latched: a conversion does not undo it
    h.lib.sh_reset(io_lib.ctypes.byref(h.state), 300_000)
    assert h.lost(False, 500_000) is False
    assert h.lost(True, 500_001) is False              # used: counted from here
    assert h.lost(False, 700_001) is False and h.lost(False, 700_002) is True


def test_timeout_0_never_loses_and_time_going_back_restarts_the_count():
    h = io_lib.SensorHealth(timeout_us=0, gate_um=0, stuck_n=0)
    assert not any(h.lost(False, t) for t in (0, 10**6, 2**31 - 1))
    h = io_lib.SensorHealth(timeout_us=200_000, gate_um=0, stuck_n=0, now_us=5_000_000)
    assert h.lost(False, 1_000) is False               # back: a new time base
    assert h.lost(False, 201_000) is False and h.lost(False, 201_001) is True


def test_the_float_references_rules_give_the_same_verdicts():
    r = HealthRules(timeout_s=0.0, gate_m=0.5, stuck_n=2, dt_s=0.002)
    got = [r.use(d1, z, ev, ez) for d1, z, ev, ez in
           [(A, 1.0, False, 0.0), (A + 1, 1.5000001, False, 0.0), (A + 2, 1.6, False, 0.0),
            (A + 2, 1.6, True, 1.6), (A + 2, 1.6, True, 1.6), (B, 2.2, True, 1.6)]]
    assert got == [False, False, True, True, False, False]  # held, implausible, use, use, stuck, implausible
    r = HealthRules(timeout_s=0.2, gate_m=0.0, stuck_n=0, dt_s=0.002)
    assert r.lost(True) is False
    assert [r.lost(False) for _ in range(100)] == [False] * 100   # 100 periods = 0.2 s: not beyond
    assert r.lost(False) is True and r.lost(True) is True
