"""Progress of a campaign (afsmc.campaign.progress), with a fake clock: a line off a
terminal at each new 10 % or after 10 s, the bar on one, each with runs, failures, wall
time, aggregate real-time factor and time left."""

from __future__ import annotations

import io

import pytest

import afsmc.campaign.progress as progress
from afsmc.campaign.progress import CampaignProgress


class Clock:
    def __init__(self) -> None:
        self.t = 50.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def clock(monkeypatch) -> Clock:
    c = Clock()
    monkeypatch.setattr(progress.time, "perf_counter", c)
    return c


def test_off_a_terminal_a_line_per_ten_percent_or_ten_seconds_and_one_at_the_end(clock):
    out = io.StringIO()
    p = CampaignProgress("campaign c", 400, stream=out, tty=False)
    clock.t += 4.0
    p.update(0, 0, 0.0)              # nothing done, 4 s: silent
    clock.t += 6.0
    p.update(0, 0, 0.0)              # 10 s without a line: one line
    clock.t += 10.0
    p.update(200, 3, 20000.0)        # 50 %: 20000 s simulated in 20 s = 1000x, 20 s left
    p.update(200, 3, 20000.0)        # nothing new
    clock.t += 20.0
    p.update(400, 3, 40000.0)
    p.update(400, 3, 40000.0)        # the end is said once
    assert out.getvalue().splitlines() == [
        "afsmc: campaign c: 0/400 runs (  0 %), 0 failed, wall 10.0 s, 0x real time",
        "afsmc: campaign c: 200/400 runs ( 50 %), 3 failed, wall 20.0 s, 1e+03x real time, ~20 s left",
        "afsmc: campaign c: 400/400 runs (100 %), 3 failed, wall 40.0 s, 1e+03x real time",
    ]


def test_on_a_terminal_the_bar_is_redrawn_in_place_and_ended_once(clock):
    out = io.StringIO()
    p = CampaignProgress("c", 4, stream=out, tty=True)
    clock.t += 2.0
    p.update(1, 0, 10.0)
    clock.t += 2.0
    p.update(4, 1, 40.0)
    p.update(4, 1, 40.0)
    assert out.getvalue() == ("\r[######                   ] c: 1/4 runs ( 25 %), 0 failed, wall 2.0 s, "
                              "5x real time, ~6 s left\x1b[K"
                              "\r[#########################] c: 4/4 runs (100 %), 1 failed, wall 4.0 s, "
                              "10x real time\x1b[K\n")
