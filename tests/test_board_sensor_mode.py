"""The board's sensor mode over its CAN adapter, in process (the board layer, the CAN
adapter, the core and the sensor modules: build/host/libthruster_board.so): configured by
parameters, fed SENSOR_BARO / SENSOR_IMU frames, it answers THRUST + ESC words bit-identical
to the same modules composed on the host (afsmc.sensor_mode.SensorFixedController); ARM
refuses a bad PROM, estimator or curve with its detail; each mode drops the other's input."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from afsmc import params
from afsmc.firmware import convert
from afsmc.scenario import load_scenario, reference_at
from afsmc.sensor_mode import SensorEmulator, SensorFixedController
from support import boardlib
from support.can_host import ID, CanHost, M
from test_board_edges import REPO_ROOT


@pytest.fixture(scope="module")
def lib():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), "board"], check=True, stdout=subprocess.DEVNULL)
    return boardlib.load()


def scenario(*extra: str):
    return load_scenario("paper-known", ['sensor.kind="ms5837"', "sensor.accel=true",
                                         "sensor.accel_noise_m_s2=0.02", *extra], duration_s=4.0)


def configure(h: CanHost, sc) -> None:
    raw = convert.to_raw_params(sc.controller, sc.sim.control_rate_hz)
    values = {**params.board_params_from_raw(raw),
              **convert.sensor_mode_param_values(convert.sensor_mode_words(sc))}
    for name, v in values.items():
        ack = h.write(name, v)
        assert (ack["status"], ack["value"]) == (0, v), (name, ack)


def step(h: CanHost, seq: int, d1: int, d2: int, acc, z_d: int, z_d_dot: int, z_d_ddot: int, t_us: int):
    h.send("SETPOINT_POS", z_d=z_d, z_d_dot=z_d_dot, seq=seq)
    h.send("SETPOINT_ACC", z_d_ddot=z_d_ddot, seq=seq, time=t_us)
    if d1 or d2:
        assert h.send("SENSOR_BARO", d1=d1, d2=d2, seq=seq) == []
    fr = h.send("SENSOR_IMU", acc_z=0 if acc is None else acc, seq=seq, acc_valid=int(acc is not None))
    th = h.decode(fr, "THRUST")
    esc = h.decode(fr, "ESC")
    assert len(th) == 1 and len(esc) == 1, [f.id for f in fr]
    assert th[0]["seq"] == esc[0]["seq"] == seq
    return th[0]["thrust"], esc[0]["esc"], th[0]


def test_board_over_can_gives_the_in_process_thrust_and_esc_words(lib):
    sc = scenario()
    h = CanHost(lib)
    configure(h, sc)
    assert h.cmd(1)["result"] == 0
    host = SensorFixedController(sc)
    em = SensorEmulator(sc)
    em.record(0.0, 0.0)
    rng = np.random.default_rng(7)
    z = 0.0
    same = 0
    for k in range(2000):
        t = k * 0.002
        z_d, zd1, zd2 = reference_at(sc.reference, t)
        z = z_d + 0.003 * np.sin(3 * t)           # a vehicle near the trajectory
        em.record(t, z)
        d1, d2 = em.baro(k, t)
        acc = em.accel(float(rng.normal(0.0, 0.05)))
        q = [convert.quantise(x, convert.UM) for x in (z_d, zd1, zd2)]
        u_host, esc_host, *_ = host.step_raw(d1, d2, acc, *q)
        u_board, esc_board, th = step(h, k & 0xFF, d1, d2, acc, *q, int(round(t * 1e6)))
        assert (u_board, esc_board) == (u_host, esc_host), (k, u_board, u_host, esc_board, esc_host)
        same += 1
    assert same == 2000 and host.baro_rejected == 0
    assert th["forced_zero"] == 0 and th["mode"] == 1


def test_before_the_first_conversion_the_thrust_is_zero_and_the_esc_neutral(lib):
    sc = scenario()
    h = CanHost(lib)
    configure(h, sc)
    h.cmd(1)
    u, esc, th = step(h, 1, 0, 0, -16384, 0, 0, 0, 0)
    assert (u, esc, th["forced_zero"]) == (0, 1500, 1)


@pytest.mark.parametrize("name,value,detail", [
    ("SNS_PROM0", 0x9340 ^ 0x1000, 101),           # CRC nibble wrong
    ("SNS_PROM3", 20329, 101),                      # a coefficient changed under its CRC
    ("EST_BETA", 131072, 110 + 3),                  # beta = 2 with alpha = 1 (below)
    ("EST_SNS_PERIOD", 1000, 110 + 5),              # sensor faster than the 2 ms control period
    ("THR_US_F2", 1600, 120 + 5),                   # forward widths not increasing
    ("THR_N_F3", 11991, 120 + 6),                   # forward thrust not increasing
])
def test_arm_refuses_a_bad_sensor_estimator_or_curve_with_its_detail(lib, name, value, detail):
    sc = scenario()
    h = CanHost(lib)
    configure(h, sc)
    if name == "EST_BETA":
        h.write("EST_ALPHA", 65536)
    assert h.write(name, value)["status"] == 0
    ack = h.cmd(1)
    assert (ack["result"], ack["detail"]) == (1, detail), ack


def test_each_mode_drops_the_other_modes_input(lib):
    h = CanHost(lib)                                 # state mode (the default)
    h.cmd(1)
    before = h.counters()["drop_unknown_id"]
    assert h.decode(h.send("SENSOR_IMU", acc_z=0, seq=1, acc_valid=1), "THRUST") == []
    assert h.counters()["drop_unknown_id"] == before + 1
    s = CanHost(lib)
    configure(s, scenario())
    s.cmd(1)
    before = s.counters()["drop_unknown_id"]
    assert s.decode(s.send("STATE", depth=0, velocity=0, seq=1), "THRUST") == []
    assert s.counters()["drop_unknown_id"] == before + 1


def test_the_state_mode_sends_no_esc_frame(lib):
    h = CanHost(lib)
    h.cmd(1)
    h.send("SETPOINT_POS", z_d=0, z_d_dot=0, seq=1)
    h.send("SETPOINT_ACC", z_d_ddot=0, seq=1, time=0)
    fr = h.send("STATE", depth=0, velocity=0, seq=1)
    assert [f.id for f in fr if f.id == ID["ESC"]] == [] and h.decode(fr, "THRUST")
