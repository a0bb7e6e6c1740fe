"""The closed loop's hot path (issue 15) computes exactly what the plain path computes:
HeavePlant.advance against step() bit for bit, quantise_um against quantise(x, UM), and the
MAVLink link's in-place sample frame against encode_sample(), byte for byte."""

from __future__ import annotations

import math
import random

from afsmc.disturbance import Disturbance
from afsmc.firmware import convert
from afsmc.firmware.convert import RawInput
from afsmc.plant import HeavePlant
from afsmc.scenario import load_scenario
from afsmc.transport.base import Sample
from afsmc.transport.mavlink_udp import MavlinkUdpLink


def _plants(name: str):
    sc = load_scenario(name, [])
    d = Disturbance(sc.disturbance, sc.sim.duration_s, sc.sim.plant_dt_s)
    mk = lambda: HeavePlant(sc.plant.mass_kg, sc.plant.drag_coeff, d, z_m=0.3, v_m_s=-0.2)
    return mk(), mk(), sc.sim.plant_dt_s


def test_plant_advance_is_step_bit_for_bit():
    rng = random.Random(5)
    for name in ("paper-known", "paper-uncertain", "t200-bar30"):
        a, b, h = _plants(name)
        for _ in range(3000):
            u = rng.uniform(-60.0, 60.0)
            n = rng.choice((1, 2, 3))
            a.advance(u, h, n)
            for _ in range(n):
                b.step(u, h)
            assert (a.z_m, a.v_m_s, a.t_s, a.steps) == (b.z_m, b.v_m_s, b.t_s, b.steps)


def test_quantise_um_is_quantise():
    rng = random.Random(7)
    xs = [0.0, -0.0, 5e-7, -5e-7, 1.5e-6, -2.5e-6, 2147.483647, -2147.483648, 2147.4836475,
          -2147.4836485, 1e300, -1e300, math.inf, -math.inf]
    xs += [rng.uniform(-3000.0, 3000.0) for _ in range(20000)]
    xs += [round(rng.uniform(-10.0, 10.0), 6) + rng.choice((0.0, 5e-7, -5e-7)) for _ in range(20000)]
    for x in xs:
        assert convert.quantise_um(x) == convert.quantise(x, convert.UM), x
    for f in (convert.quantise_um, lambda x: convert.quantise(x, convert.UM)):
        try:
            f(math.nan)
        except ValueError as e:
            assert "NaN" in str(e)
        else:
            raise AssertionError("NaN quantised")


def test_in_place_sample_frame_is_encode_sample():
    a, b = MavlinkUdpLink(), MavlinkUdpLink()
    rng = random.Random(11)
    edge = (0, 1, -1, 2**31 - 1, -2**31)
    for _ in range(5000):
        w = tuple(rng.choice(edge) if rng.random() < 0.3 else rng.randint(-2**31, 2**31 - 1)
                  for _ in range(5))
        seq, t_us = rng.randint(0, 2**40), rng.randint(0, 2**70)
        assert a.pack_sample_words(seq, t_us, w) == b.encode_sample(Sample(seq, t_us, RawInput(*w)))
    assert a.mav.seq == b.mav.seq


def test_a_link_that_overrides_a_step_of_the_exchange_keeps_its_own_exchange():
    """The hot path bypasses exchange() and its steps: a subclass that overrides one of them
    (the PIL's TCP link, a lossy test link) must not get it; one that only times them may."""
    from afsmc.bench.mavlink_bench import TimedLink
    from afsmc.transport.base import LinkController
    from afsmc.transport.mavlink_tcp import MavlinkTcpLink

    class Lossy(MavlinkUdpLink):
        def decode_thrust(self, data):
            return super().decode_thrust(data)

    assert MavlinkUdpLink().lockstep_words_path() is not None
    assert TimedLink().lockstep_words_path() is not None
    assert Lossy().lockstep_words_path() is None
    tcp = MavlinkTcpLink.__new__(MavlinkTcpLink)
    assert tcp.lockstep_words_path() is None
    assert LinkController(tcp, "lockstep")._exchange_words is None
    assert LinkController(MavlinkUdpLink(), "realtime")._exchange_words is None
