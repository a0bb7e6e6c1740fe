#!/usr/bin/env python3
"""Writes the seed corpora of the libFuzzer targets (tests/fuzz/corpus/<target>/) from the
tests' valid frames: the CAN frames cantools encodes from the DBC, the MAVLink messages of a
lockstep step, the paper's parameter words and a stretch of the paper case's inputs, each in
its harness's record format (tests/fuzz/fuzz_*.c). Run from the venv after `make`:

    .venv/bin/python tools/fuzz_seeds.py
"""

from __future__ import annotations

import struct
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "tests" / "fuzz" / "corpus"

# fuzz_can.c: the selector's index into k_ids
CAN_SEL = {"STATE": 0, "SETPOINT_POS": 1, "SETPOINT_ACC": 2, "SIM_TIME": 4, "BOARD_CMD": 5,
           "PARAM_WRITE": 6, "PARAM_READ": 7}


def can_seeds() -> dict[str, bytes]:
    import cantools

    db = cantools.database.load_file(str(ROOT / "build" / "generated" / "thruster_board.dbc"))

    def rec(name: str, flags: int = 0, **v) -> bytes:
        m = db.get_message_by_name(name)
        data = m.encode(v, scaling=False, strict=False)
        return bytes([CAN_SEL[name] | flags, len(data)]) + data.ljust(8, b"\0")

    def step(k: int, depth_um: int = 200_000) -> bytes:
        return (rec("SETPOINT_POS", z_d=200_000, z_d_dot=0, seq=k % 256)
                + rec("SETPOINT_ACC", z_d_ddot=0, seq=k % 256, time=2000 * k)
                + rec("STATE", depth=depth_um + 50 * k, velocity=100, seq=k % 256))

    seeds = {"steps": b"".join(step(k) for k in range(1, 12)),
             "resend": step(1) + step(2) + rec("STATE", depth=200_100, velocity=100, seq=2),
             "watchdog": step(1) + rec("SIM_TIME", time=40_000) + rec("STATE", depth=0, velocity=0, seq=1)
             + step(3),
             "error_frames": step(1) + bytes([0x40 | 12, 8, 0x40, 0]) + bytes(8) + step(2),
             "reconfigure": (rec("BOARD_CMD", cmd=2) + rec("PARAM_WRITE", index=17, value=1_000_000)
                             + rec("PARAM_WRITE", index=21, value=-500_000) + rec("PARAM_READ", index=17)
                             + rec("BOARD_CMD", cmd=1) + step(1) + rec("BOARD_CMD", cmd=3)
                             + rec("BOARD_CMD", cmd=4))}
    return seeds


def mavlink_seeds() -> dict[str, bytes]:
    def fill(payload: bytes) -> bytes:
        return bytes([len(payload)]) + payload

    def sample(k: int, depth_um: int) -> bytes:
        # rec 0x41: a well-formed sample (the harness sets seq, time and the target)
        p = struct.pack("<QIiiiiiBB", 0, 0, depth_um, 100, 200_000, 0, 0, 1, 1)
        return bytes([0x41]) + fill(p)

    def param_set(name: str, value: float) -> bytes:
        p = struct.pack("<fBB16sB", value, 1, 1, name.encode(), 9)
        return bytes([2]) + fill(p)

    def command(which: int, p1: float) -> bytes:
        p = struct.pack("<7fHBBB", p1, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0)
        return bytes([0x43 | (which << 3)]) + fill(p)

    def sim_time(t_us: int) -> bytes:
        return bytes([0x44]) + fill(struct.pack("<QBB", t_us, 1, 1))

    from afsmc import params

    # names from the table (the tool writes none itself): mu, and the watchdog time
    mu = params.by_core_field()["mu_q16"].name
    watchdog = params.by_host_role("watchdog_us").name
    steps = b"".join(sample(k, 200_000 + 50 * k) for k in range(10))
    seeds = {}
    for signed in (0, 1):
        seeds[f"steps_{signed}"] = bytes([signed]) + steps
        seeds[f"config_{signed}"] = (bytes([signed]) + command(0, 0.0) + param_set(mu, 1.25)
                                     + param_set(watchdog, 0.05) + command(0, 1.0) + steps)
        seeds[f"watchdog_{signed}"] = (bytes([signed]) + steps[:40] + sim_time(10_000_000)
                                       + bytes([6, 20]) + command(1, 0.0) + steps)
    return seeds


def core_seeds() -> dict[str, bytes]:
    import math

    rows = []
    for k in range(200):
        t = k * 0.002
        z_d = 0.2 + 0.1 * math.cos(0.5 * t)
        rows.append(struct.pack("<5i", int(1e6 * (z_d + 0.001)), int(1e6 * -0.05 * math.sin(0.5 * t)),
                                int(1e6 * z_d), int(1e6 * -0.05 * math.sin(0.5 * t)),
                                int(1e6 * -0.025 * math.cos(0.5 * t))))
    return {"paper_steps": bytes([0]) + b"".join(rows),
            "one_field": bytes([2, 17]) + struct.pack("<i", 1_000_000) + b"".join(rows[:50]),
            "all_words": bytes([1]) + struct.pack("<18i", 3276800, 17179869, 65536, 0, 5000000,
                                                  10066330, 1600000, 160000, 9830400, 2000,
                                                  -80000, -16000, -8000, 0, 8000, 16000, 80000,
                                                  500000000) + b"".join(rows[:50])}


def params_seeds() -> dict[str, bytes]:
    def op(o: int, index: int, value: int) -> bytes:
        return bytes([o, index]) + struct.pack("<i", value)

    steps = b"".join(op(4, 10, 200_000 + k) for k in range(20))
    return {"arm_steps": op(2, 0, 0) + steps + op(3, 0, 0),
            "writes": (op(0, 2, 70000) + op(0, 17, 1_000_000) + op(0, 21, -500_000)
                       + op(1, 4, struct.unpack("<i", struct.pack("<f", 2.5))[0])
                       + op(2, 0, 0) + op(0, 2, 65536) + steps + op(5, 2, 0)),
            "refusals": op(0, 21, 1) + op(0, 20, 0) + op(2, 0, 0) + op(0, 99, 5) + op(0, 9, 0)}


def sensor_seeds() -> dict[str, bytes]:
    """fuzz_sensor.c: [mode] [configuration] then 9-byte steps [op] [D1 3] [D2 3] [acc 2];
    the words of the sensor model the sensor-mode tests use (a Bar30 at 50 Hz, stepped every
    control period of 2 ms: op's ticks are 10 periods, bit 0 an accelerometer word)."""
    import random

    import numpy as np

    from afsmc.sensors import ms5837

    # level and still: a specific force of -g, -16384 counts at the default 1/16384 g LSB
    still = 32768 - 16384

    def step(d1: int, d2: int, op: int = (10 << 3) | 1, acc: int = still) -> bytes:
        return bytes([op]) + d1.to_bytes(3, "little") + d2.to_bytes(3, "little") + acc.to_bytes(2, "little")

    model = ms5837.Ms5837Model()
    rng = np.random.default_rng(3)
    dive = [model.words(0.02 * k, 0.2 + 0.002 * k, rng) for k in range(60)]
    defaults = bytes([0, 7, 0, 0])            # the datasheet's PROM, no word replaced
    example = step(4958179, 6815414)          # the datasheet's worked example (3999.8 mbar)
    words = (bytes([1 | 2 | 4 | 8 | 16]) + b"".join(struct.pack("<H", w) for w in ms5837.DEFAULT_PROM)
             + struct.pack("<iiIIii", 19661, 2621, 2000, 20000, 153229 * 256, 9_806_650)
             + struct.pack("<III", 200_000, 500_000, 24) + struct.pack("<Ii", 1_025_000, 10133))
    g = random.Random(5)
    return {"dive": defaults + b"".join(step(*w) for w in dive),
            "datasheet_example": defaults + example * 20,
            "stuck": defaults + b"".join(step(*w) for w in dive[:10]) + step(*dive[10]) * 30,
            "outage_rearm": (defaults + b"".join(step(*w) for w in dive[:10]) + step(0, 0) * 12
                             + step(*dive[20], op=(10 << 3) | 3) + b"".join(step(*w) for w in dive[21:30])),
            "garbage": (defaults + b"".join(step(*w) for w in dive[:10])
                        + b"".join(step(g.randrange(1 << 24), g.randrange(1 << 24)) for _ in range(20))
                        + b"".join(step(*w) for w in dive[30:40])),
            "all_words": words + b"".join(step(*w) for w in dive[:30])}


def main() -> None:
    for target, seeds in (("can", can_seeds()), ("mavlink", mavlink_seeds()),
                          ("core", core_seeds()), ("params", params_seeds()),
                          ("sensor", sensor_seeds())):
        d = OUT / target
        d.mkdir(parents=True, exist_ok=True)
        for name, data in seeds.items():
            (d / name).write_bytes(data)
        print(f"{d.relative_to(ROOT)}: {len(seeds)} seeds")


if __name__ == "__main__":
    main()
