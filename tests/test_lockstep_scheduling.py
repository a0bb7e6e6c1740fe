"""lockstep_scheduling: what `afsmc sil` sets for a lockstep run, for itself and the board it
starts (a child inherits the policy and the CPU mask), and puts back after."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from afsmc.transport import base
from afsmc.transport.base import board_args, lockstep_scheduling, spin_us_for

pytestmark = pytest.mark.skipif(not hasattr(os, "SCHED_BATCH"), reason="no SCHED_BATCH here")

CHILD = "import os; print(os.sched_getscheduler(0), sorted(os.sched_getaffinity(0)))"


def _child() -> tuple[int, list[int]]:
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                         check=True).stdout.split(maxsplit=1)
    return int(out[0]), eval(out[1])


def test_batch_turns_apply_to_the_board_started_inside_and_end_with_the_block():
    policy, mask = os.sched_getscheduler(0), os.sched_getaffinity(0)
    with lockstep_scheduling(pin_cpu=False, batch=True) as cpu:
        assert cpu is None
        assert os.sched_getscheduler(0) == os.SCHED_BATCH
        assert _child() == (os.SCHED_BATCH, sorted(mask))
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == (policy, mask)
    assert _child()[0] == policy


def test_pinning_alone_keeps_the_policy_and_gives_one_cpu_to_both():
    policy, mask = os.sched_getscheduler(0), os.sched_getaffinity(0)
    with lockstep_scheduling(pin_cpu=True) as cpu:
        assert cpu == min(mask)
        assert _child() == (policy, [cpu])
    assert os.sched_getaffinity(0) == mask


# ---- the busy-poll of an unpinned run (firmware/hal/linux/lockstep_spin.h) ----------------

def test_a_run_pinned_to_one_cpu_never_busy_polls():
    # the peer waits for the very CPU a spin would hold
    assert spin_us_for(0) == 0 and spin_us_for(1) == 0


def test_an_unpinned_run_allowed_one_cpu_does_not_busy_poll(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {3})
    assert spin_us_for(None) == 0


def test_an_unpinned_run_with_two_cpus_busy_polls_50_us(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    assert spin_us_for(None) == base.LOCKSTEP_SPIN_US == 50


class _Link:
    def firmware_args(self):
        return ["--mavlink", "udp:127.0.0.1:9"]


def test_the_board_is_told_its_spin_in_lockstep_only():
    assert board_args(_Link(), "lockstep", 50) == ["--mavlink", "udp:127.0.0.1:9", "--lockstep",
                                                   "--spin-us", "50"]
    assert board_args(_Link(), "lockstep", 0) == ["--mavlink", "udp:127.0.0.1:9", "--lockstep"]
    assert board_args(_Link(), "realtime", 50) == ["--mavlink", "udp:127.0.0.1:9", "--realtime"]
