"""What a lossy-link test checks on any link: the board configured and armed as a run would
be, then each of `steps` samples answered exactly once (step = k + 1, however many times the
link had to resend) with the thrust word of the fixed controller in process."""

from __future__ import annotations

from afsmc.firmware import FixedController, convert
from afsmc.firmware.convert import RawInput
from afsmc.params import board_params_from_raw
from afsmc.scenario import load_scenario
from afsmc.transport.base import BoardLink, Sample, arm, configure_board


def check_lockstep_against_reference(link: BoardLink, steps: int, timeout_s: float) -> None:
    scenario = load_scenario("paper-known", [], 1.0)
    raw = convert.to_raw_params(scenario.controller, scenario.sim.control_rate_hz)
    configure_board(link, board_params_from_raw(raw))
    arm(link)
    ref = FixedController(scenario)
    for k in range(steps):
        x = RawInput(1000 * k, 50 * k, 900 * k, 10 * k, 0)
        reply = link.exchange(Sample(seq=k, time_us=2000 * k, raw=x), timeout_s)
        assert reply.seq == k and reply.step == k + 1      # one step per sample, no more
        assert reply.thrust_uN == ref.step_raw(x).thrust_uN
