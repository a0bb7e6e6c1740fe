"""Progress of a long run (afsmc.sim.Progress), with a fake clock: exact text on a terminal
and off it, one line at least every 10 % or every 10 s, silence when disabled."""

from __future__ import annotations

import io

import pytest

import afsmc.sim as sim
from afsmc.sim import Progress


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def clock(monkeypatch) -> Clock:
    c = Clock()
    monkeypatch.setattr(sim.time, "perf_counter", c)
    return c


def test_on_a_terminal_one_redrawn_line_per_new_percentage_ended_at_100(clock):
    out = io.StringIO()
    p = Progress(4, "case", dt_s=0.5, stream=out, tty=True)
    for done in (1, 1, 2, 3, 4):
        clock.t += 1.0
        p.update(done)
    frames = out.getvalue().split("\r")[1:]
    assert len(frames) == 4                       # 25, 50, 75, 100 %: the repeated 1 is not redrawn
    # after 1 step: 0.5 s simulated in 1 s of wall time = 0.5x, 1.5 s left at that rate
    assert frames[0] == ("[######                   ] case: t = 0.5/2.0 s ( 25 %), wall 1.0 s, "
                         "0.50x real time, ~3 s left\x1b[K")
    assert frames[3] == ("[#########################] case: t = 2.0/2.0 s (100 %), wall 5.0 s, "
                         "0.40x real time\x1b[K\n")


def test_off_a_terminal_a_plain_line_at_every_10_percent(clock):
    out = io.StringIO()
    p = Progress(100, "paper-known fixed", dt_s=0.002, stream=out, tty=False)
    for done in range(1, 101):
        clock.t += 0.001                          # fast: the 10 s rule never fires
        p.update(done)
    lines = out.getvalue().splitlines()
    assert len(lines) == 10 and "\r" not in out.getvalue()
    assert lines[0] == ("afsmc: paper-known fixed: t = 0.0/0.2 s ( 10 %), wall 0.0 s, "
                        "2.00x real time, ~0 s left")
    assert [ln.split("(")[1].split("%")[0].strip() for ln in lines] == [str(10 * k) for k in range(1, 11)]
    assert lines[-1].endswith("(100 %), wall 0.1 s, 2.00x real time")


def test_off_a_terminal_a_line_at_least_every_10_s_of_wall_time(clock):
    out = io.StringIO()
    p = Progress(1000, "slow", dt_s=0.002, stream=out, tty=False)
    for done in range(1, 31):                     # 3 % of the run, 4 s of wall time a step
        clock.t += 4.0
        p.update(done)
    lines = out.getvalue().splitlines()
    # 10 s have passed at updates 3, 6, 9, ... (12 s, 24 s, ...): ten lines, none from the 10 % rule
    assert len(lines) == 10
    assert lines[0].startswith("afsmc: slow: t = 0.0/2.0 s (  0 %), wall 12.0 s, 0.00x real time")


def test_disabled_is_silent_and_an_empty_run_does_not_divide_by_zero(clock):
    out = io.StringIO()
    Progress(3, "x", stream=out, tty=False, enabled=False).update(3)
    assert out.getvalue() == ""
    Progress(0, "zero", dt_s=0.002, stream=out, tty=False).update(0)   # nothing done: no line
    assert out.getvalue() == ""
    Progress(0, "zero", dt_s=0.002, stream=out, tty=True).update(0)
    assert out.getvalue().startswith("\r[                         ] zero: t = 0.0/0.0 s (  0 %)")


def test_the_closed_loop_updates_every_50_steps_and_after_the_last(monkeypatch):
    from afsmc.scenario import load_scenario

    seen: list[int] = []
    monkeypatch.setattr(sim.Progress, "update", lambda self, done: seen.append(done))

    class Zero:
        name = "zero"

        def step(self, inp):
            from afsmc.controller import ControlOutput
            return ControlOutput(u_N=0.0, s_m_s=0.0, d_hat_N=0.0, K_N=0.0)

        def close(self):
            pass

    sc = load_scenario("paper-known", [], 0.204)   # 102 control steps
    sim.run_closed_loop(sc, Zero(), progress=True)
    assert seen == [50, 100, 102]


def test_the_closed_loop_reports_progress_only_when_asked(capsys):
    """progress=False: not a byte on stderr. progress=True off a terminal: the 10 % rule
    gives a line after step 50 (49 %), step 100 (98 %) and the last, 102 (100 %), each naming
    the scenario and the controller."""
    from afsmc.controller import ControlOutput
    from afsmc.scenario import load_scenario

    class Zero:
        name = "zero"

        def step(self, inp):
            return ControlOutput(u_N=0.0, s_m_s=0.0, d_hat_N=0.0, K_N=0.0)

    sc = load_scenario("paper-known", [], 0.204)   # 102 control steps
    sim.run_closed_loop(sc, Zero(), progress=False)
    assert capsys.readouterr().err == ""
    sim.run_closed_loop(sc, Zero(), progress=True)
    lines = capsys.readouterr().err.splitlines()
    assert [ln.split(", wall")[0] for ln in lines] == [
        "afsmc: paper-known zero: t = 0.1/0.2 s ( 49 %)",
        "afsmc: paper-known zero: t = 0.2/0.2 s ( 98 %)",
        "afsmc: paper-known zero: t = 0.2/0.2 s (100 %)"]


def test_a_stream_that_cannot_say_if_it_is_a_terminal_gets_plain_lines(clock):
    """A stream with write and flush but no isatty (a custom log object) is not a terminal:
    plain lines, no redrawn bar."""
    class Log:
        def __init__(self) -> None:
            self.text = ""

        def write(self, s: str) -> None:
            self.text += s

        def flush(self) -> None:
            pass

    log = Log()
    p = Progress(2, "log", dt_s=0.5, stream=log)
    clock.t += 1.0
    p.update(2)
    assert log.text == "afsmc: log: t = 1.0/1.0 s (100 %), wall 1.0 s, 1.00x real time\n"


def test_on_a_terminal_the_first_update_at_0_percent_is_drawn(clock):
    out = io.StringIO()
    p = Progress(1000, "long", dt_s=0.002, stream=out, tty=True)
    clock.t += 1.0
    p.update(1)                                   # 0 %: drawn once, not taken for a redraw
    p.update(2)
    # 0.002 s simulated in 1 s: 0.002x (shown 0.00x); (2.0 - 0.002) / 0.002 = 999 s left
    assert out.getvalue() == ("\r[                         ] long: t = 0.0/2.0 s (  0 %), wall "
                              "1.0 s, 0.00x real time, ~999 s left\x1b[K")


def test_no_wall_time_yet_gives_0x_real_time_and_no_time_left(clock):
    """With the clock not moved, the real-time factor is 0 (not a division by zero, not 1)."""
    out = io.StringIO()
    Progress(4, "instant", dt_s=0.5, stream=out, tty=False).update(4)
    assert out.getvalue() == "afsmc: instant: t = 2.0/2.0 s (100 %), wall 0.0 s, 0.00x real time\n"


def test_steps_are_2_ms_unless_told(clock):
    """The default step is the paper's 500 Hz control period, 2 ms: 500 steps are 1 s."""
    out = io.StringIO()
    p = Progress(500, "default", stream=out, tty=False)
    clock.t += 2.0
    p.update(500)
    assert out.getvalue() == "afsmc: default: t = 1.0/1.0 s (100 %), wall 2.0 s, 0.50x real time\n"


def test_the_plant_at_exactly_the_speed_and_length_bounds_is_still_bounded():
    """_check_bounded: |z'| = 1500 m/s and |error| = 1e5 m are allowed (<=); just beyond
    either, the run stops with one line."""
    from afsmc.errors import UserError
    from afsmc.scenario import MAX_LENGTH_M, MAX_SPEED_M_S, load_scenario

    assert (MAX_SPEED_M_S, MAX_LENGTH_M) == (1500.0, 1.0e5)
    sc = load_scenario("paper-known", [], 0.01)
    for v, e in ((1500.0, 0.0), (-1500.0, 0.0), (0.0, 1.0e5), (0.0, -1.0e5)):
        sim._check_bounded(sc, 0.0, e, v, 0.0)
    for v, e in ((1500.0000001, 0.0), (-1500.0000001, 0.0), (0.0, 100000.00001)):
        with pytest.raises(UserError, match="the plant diverged"):
            sim._check_bounded(sc, 0.0, e, v, 0.0)


def test_on_a_terminal_a_first_update_at_1_percent_is_drawn(clock):
    out = io.StringIO()
    p = Progress(100, "short", dt_s=0.01, stream=out, tty=True)
    clock.t += 1.0
    p.update(1)
    # 0.01 s simulated in 1 s: 0.01x; (1.0 - 0.01) / 0.01 = 99 s left
    assert out.getvalue() == ("\r[                         ] short: t = 0.0/1.0 s (  1 %), wall "
                              "1.0 s, 0.01x real time, ~99 s left\x1b[K")


def test_off_a_terminal_the_time_rule_fires_at_exactly_10_s(clock):
    """Updates 5 s apart, far below 10 % each: a line when 10 s have passed since the last
    one (at 10 s, 20 s, 30 s of wall time), not later."""
    out = io.StringIO()
    p = Progress(10_000, "slow", dt_s=0.002, stream=out, tty=False)
    for done in range(1, 7):
        clock.t += 5.0
        p.update(done)
    walls = [ln.split("wall ")[1].split(" s")[0] for ln in out.getvalue().splitlines()]
    assert walls == ["10.0", "20.0", "30.0"]
