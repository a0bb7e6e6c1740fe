"""lockstep_scheduling: what `afsmc sil` sets for a lockstep run, for itself and the board it
starts (a child inherits the policy and the CPU mask), and puts back after."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from afsmc.transport.base import lockstep_scheduling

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
