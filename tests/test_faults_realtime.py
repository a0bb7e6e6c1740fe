"""Link faults in a realtime SIL run over MAVLink/UDP (afsmc.transport.realtime_faults): loss,
Gilbert-Elliott burst loss, delay in milliseconds with jitter, duplicates and outages, decided
by the same seeded streams as in lockstep; the kinds that need the lockstep's exact model of
the board are refused with the reason, and so is a re-arm policy (the host does not re-arm in
realtime). The board runs on its own clock: an outage longer than its watchdog fails it safe."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from support.sil_run import mavlink_sil

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def built():
    subprocess.run(["make", "-s", "build/host/thruster-board", "mavlink-python"], cwd=ROOT, check=True)


def _rt(out: Path, *args: str, ok: bool = True) -> dict:
    return mavlink_sil(out, "paper-known", "--realtime", *args, duration="2", ok=ok)


def test_realtime_loss_and_delay_in_ms_are_injected_both_ways_and_reported(built, tmp_path):
    m = _rt(tmp_path, "--fault", "loss=0.05", "--fault", "delay=1:1", "--seed", "7")
    f = m["faults"]
    assert f["sil_mode"] == "realtime" and m["sil_mode"] == "realtime"
    inj, d, host = f["injected"], f["delay_applied_ms"], f["host"]
    # 1000 samples out (one a 2 ms period, however the wall clock went): the seed's 36 lost
    # (its lockstep stream), the rest delayed 1 +- 1 ms
    assert inj["loss"]["to_board"] == 36
    assert d["to_board"]["units"] == host["samples_sent"] == 1000 - 36
    assert d["to_board"]["max_ms"] == 2 and 0.9 < d["to_board"]["mean_ms"] < 1.2
    # every reply the board sent was lost, or delayed and handed on
    assert d["from_board"]["units"] == host["replies_seen"] - inj["loss"]["from_board"] > 0
    assert f["rms_error_ratio"] is not None and f["fault_free"]["rms_error_m"] > 0


def test_realtime_fault_decisions_are_the_same_for_a_seed(built, tmp_path):
    a = _rt(tmp_path / "a", "--fault", "loss=0.05@to_board", "--seed", "3")
    b = _rt(tmp_path / "b", "--fault", "loss=0.05@to_board", "--seed", "3")
    # one sample a period whatever the wall clock does: the same samples lost
    assert a["faults"]["injected"] == b["faults"]["injected"]
    assert a["faults"]["injected"]["loss"]["from_board"] == 0


def test_a_realtime_outage_trips_the_board_watchdog_and_it_stays_in_failsafe(built, tmp_path):
    m = _rt(tmp_path, "--fault", "outage=1:0.1")
    f = m["faults"]
    assert f["injected"]["outage"]["to_board"] == 50          # 0.1 s of 2 ms periods
    assert f["failsafe"]["board_watchdog_trips"] == 1         # latched: nobody re-arms
    # a realtime board in FAILSAFE sends no THRUST: every step after the trip is late
    assert f["host"]["late_replies"] >= 2 * 500 - 1.02 * 500 - 1
    assert f["failsafe"]["last_reply_mode"] == "ARMED"        # the last THRUST it sent
    # the ESC held that thrust for esc_hold_s (20 ms), then went to neutral, to the end
    import numpy as np

    tr = np.loadtxt(tmp_path / "trace.csv", delimiter=",", skiprows=1)
    t, u = tr[:, 0], tr[:, 5]
    assert np.all(u[t >= 1.2] == 0.0) and np.any(u[t < 1.0] != 0.0)
    assert f["host"]["esc_neutral_steps"] >= (2.0 - 1.2) / 0.002
    w = f["windows"][0]
    assert (w["kind"], w["start_s"], w["end_s"]) == ("outage", 1.0, 1.1)


@pytest.mark.parametrize("fault,why", [
    ("corrupt=0.01", "faults corrupt are injected in lockstep only"),
    ("reorder=0.01", "faults reorder are injected in lockstep only"),
    ("board_reset=1", "faults board_reset are injected in lockstep only"),
    ("rearm=after_link_s:0.1", "the host does not re-arm in realtime"),
])
def test_realtime_refuses_what_needs_the_lockstep_with_the_reason(tmp_path, fault, why):
    extra = ("--fault", "loss=0.01") if fault.startswith("rearm") else ()
    r = _rt(tmp_path, "--fault", fault, *extra, ok=False)
    assert why in r["stderr"]


class _FakeLink:
    """A link that records when each sample reached it and answers each at once."""

    seq_modulus = 2 ** 32

    def __init__(self) -> None:
        self.sent: list[tuple[float, int]] = []
        self.pending: list = []

    def send_sample(self, sample) -> None:
        import time

        self.sent.append((time.perf_counter(), sample.seq))
        self.pending.append(sample.seq)

    def recv_reply(self, timeout_s: float):
        import time

        from afsmc.transport.base import StepReply

        if self.pending:
            return StepReply(seq=self.pending.pop(0), thrust_uN=1, mode="ARMED")
        time.sleep(min(timeout_s, 0.001))
        return None


def _wrapped(**faults):
    from afsmc.faultspec import parse_faults
    from afsmc.transport.realtime_faults import RealtimeFaultyLink

    def fail(key: str, problem: str) -> Exception:
        return ValueError(f"{key}: {problem}")

    fake = _FakeLink()
    return fake, RealtimeFaultyLink(fake, parse_faults(faults, fail, 10.0))


def _sample(k: int):
    from afsmc.firmware.convert import RawInput
    from afsmc.transport.base import Sample

    return Sample(seq=k, time_us=2000 * k, raw=RawInput(0, 0, 0, 0, 0))


def test_a_delayed_sample_reaches_the_board_no_sooner_than_its_delay_and_its_reply_later_still():
    import time

    fake, rt = _wrapped(delay=8)                 # 8 ms both ways, no jitter
    t0 = time.perf_counter()
    rt.send_sample(_sample(0))
    assert fake.sent == []                         # held
    r = rt.recv_reply(0.1)
    t1 = time.perf_counter()
    assert r is not None and r.seq == 0
    assert fake.sent[0][0] - t0 >= 0.008           # sent 8 ms late
    assert t1 - fake.sent[0][0] >= 0.008           # and its reply handed on 8 ms after that
    assert rt.delay_stats()["to_board"] == {"mean_ms": 8.0, "max_ms": 8, "units": 1}


def test_with_loss_one_nothing_reaches_the_board_and_no_reply_comes():
    fake, rt = _wrapped(loss="1@to_board")
    for k in range(5):
        rt.send_sample(_sample(k))
    assert rt.recv_reply(0.01) is None and fake.sent == []
    assert rt.injected()["loss"] == {"to_board": 5, "from_board": 0}


def test_an_outage_window_in_realtime_cuts_the_samples_of_its_simulation_time():
    fake, rt = _wrapped(outage="0.004:0.004")      # samples at 4 and 6 ms
    for k in range(5):
        rt.send_sample(_sample(k))
    assert [s for _, s in fake.sent] == [0, 1, 4]
    assert rt.injected()["outage"]["to_board"] == 2
