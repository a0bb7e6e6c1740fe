"""The fault injector's decisions (afsmc.transport.faults.Channel): seeded and
deterministic, each kind at its configured rate, Gilbert-Elliott bursts as long as p_exit
says, directions kept apart."""

from __future__ import annotations

from afsmc.faultspec import Burst, Delay, FaultConfig, Prob
from afsmc.transport.faults import Channel


def _draw(cfg: FaultConfig, direction: str, n: int = 20000):
    ch = Channel(cfg, direction)
    parts = [ch.part_fate(64) for _ in range(n)]
    units = [ch.unit_fate() for _ in range(n)]
    return ch, parts, units


def test_the_same_seed_gives_the_same_faults_and_another_seed_other_faults():
    cfg = FaultConfig(seed=7, loss=Prob(0.05), corrupt=Prob(0.05), delay=Delay(1, 1),
                      duplicate=Prob(0.05), reorder=Prob(0.05), burst_loss=Burst(0.01, 0.3))
    a = _draw(cfg, "to_board", 3000)[1:]
    b = _draw(cfg, "to_board", 3000)[1:]
    c = _draw(FaultConfig(**{**{k: getattr(cfg, k) for k in cfg.__slots__}, "seed": 8}),
              "to_board", 3000)[1:]
    assert a == b
    assert a != c


def test_loss_happens_at_its_rate_and_only_in_its_direction():
    cfg = FaultConfig(seed=1, loss=Prob(0.1, "to_board"))
    ch, parts, _ = _draw(cfg, "to_board")
    lost = sum(p[0] for p in parts)
    assert 1800 < lost < 2200 and ch.count["loss"] == lost
    ch2, parts2, _ = _draw(cfg, "from_board")
    assert not any(p[0] for p in parts2) and ch2.count["loss"] == 0


def test_gilbert_elliott_bursts_last_one_over_p_exit_frames_on_average():
    cfg = FaultConfig(seed=3, burst_loss=Burst(0.02, 0.25))
    _, parts, _ = _draw(cfg, "from_board", 100000)
    runs, cur = [], 0
    for lost, _ in parts:
        if lost:
            cur += 1
        elif cur:
            runs.append(cur)
            cur = 0
    mean = sum(runs) / len(runs)
    assert 3.5 < mean < 4.5                 # 1 / p_exit = 4
    share = sum(runs) / 100000              # stationary bad share p_e / (p_e + p_x) = 7.4 %
    assert 0.06 < share < 0.09


def test_corruption_flips_one_or_two_bits_inside_the_frame():
    cfg = FaultConfig(seed=5, corrupt=Prob(0.5))
    ch = Channel(cfg, "to_board")
    flips = [ch.part_fate(80)[1] for _ in range(2000)]
    got = [f for f in flips if f is not None]
    assert 900 < len(got) < 1100
    assert all(1 <= len(f) <= 2 and all(0 <= b < 80 for b in f) for f in got)
    assert {len(f) for f in got} == {1, 2}


def test_delay_with_jitter_stays_within_periods_plus_minus_jitter_and_never_negative():
    cfg = FaultConfig(seed=2, delay=Delay(1, 2))
    _, _, units = _draw(cfg, "both", 5000)
    ds = {u[0] for u in units}
    assert ds == {0, 1, 2, 3}               # 1 + [-2, 2], clipped at 0
