"""Scenario files: TOML, validated on load into frozen dataclasses.

A scenario is named by a bundled name (`paper-known`) or a path. Every problem is reported
as one ScenarioError naming the file, the dotted key and what is wrong; nothing is guessed.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from afsmc.errors import ScenarioError, UserError
from afsmc.faultspec import FaultConfig, parse_faults

# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True, slots=True)
class SimParams:
    duration_s: float
    plant_rate_hz: int
    control_rate_hz: int

    @property
    def plant_dt_s(self) -> float:
        return 1.0 / self.plant_rate_hz

    @property
    def control_dt_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def substeps(self) -> int:
        """Plant steps per control period (the rates are checked to divide)."""
        return self.plant_rate_hz // self.control_rate_hz

    @property
    def control_steps(self) -> int:
        return int(round(self.duration_s * self.control_rate_hz))


@dataclass(frozen=True, slots=True)
class PlantParams:
    mass_kg: float
    drag_coeff: float


@dataclass(frozen=True, slots=True)
class ControllerParams:
    mass_hat_kg: float
    drag_hat: float
    mu: float
    drag_bound: float
    delta_N: float
    lambda_: float
    eta: float
    phi: float
    gamma: float
    centers: tuple[float, ...]
    smoothing: str
    law: str = "afsmc"          # "afsmc" | "smc" (gamma taken as 0) | "pid" (float, [pid])


@dataclass(frozen=True, slots=True)
class CosineReference:
    amplitude_m: float
    omega_rad_s: float
    kind: str = "cosine"


@dataclass(frozen=True, slots=True)
class ConstantReference:
    depth_m: float
    kind: str = "constant"


Reference = CosineReference | ConstantReference


@dataclass(frozen=True, slots=True)
class SineDisturbance:
    amplitude_N: float
    frequency_hz: float
    phase_rad: float = 0.0
    kind: str = "sine"


@dataclass(frozen=True, slots=True)
class StepDisturbance:
    time_s: float
    amplitude_N: float
    kind: str = "step"


@dataclass(frozen=True, slots=True)
class ConstantDisturbance:
    value_N: float
    kind: str = "constant"


@dataclass(frozen=True, slots=True)
class NoiseDisturbance:
    std_N: float
    cutoff_hz: float
    seed: int
    kind: str = "noise"


DisturbanceComponent = SineDisturbance | StepDisturbance | ConstantDisturbance | NoiseDisturbance


@dataclass(frozen=True, slots=True)
class InitialState:
    depth_m: float
    velocity_m_s: float


@dataclass(frozen=True, slots=True)
class SensorParams:
    """The board's sensors in sensor mode ([sensor], kind = "ms5837"): a Bar30 and optionally
    an accelerometer's z axis. The board's own parameters (density, surface pressure, PROM)
    are set from the same values: the board knows its sensor."""

    kind: str
    rate_hz: float
    osr: int
    noise_mbar: float | None
    bias_mbar: float
    drift_mbar_per_s: float
    latency_s: float | None
    water_density_kg_m3: float
    surface_pressure_mbar: float
    temperature_c: float
    prom: tuple[int, ...]
    seed: int
    accel: bool
    accel_noise_m_s2: float
    accel_bias_m_s2: float
    accel_lsb_m_s2: float
    # the board's checks of its depth sensor (firmware/sensor/sensor_health.h): lost after
    # lost_timeout_s without a usable conversion (0: never), a conversion further than gate_m
    # from the estimate refused (0: no gate), the pressure word repeated stuck_repeats times
    # refused (0: never)
    lost_timeout_s: float = 0.2
    gate_m: float = 0.5
    stuck_repeats: int = 24

    @property
    def conversion_latency_s(self) -> float:
        """latency_s, else the OSR's conversion time of one word."""
        from afsmc.sensors.ms5837 import OSR_TABLE
        return OSR_TABLE[self.osr][0] if self.latency_s is None else self.latency_s


@dataclass(frozen=True, slots=True)
class EstimatorParams:
    """The board's alpha-beta depth estimator ([estimator])."""

    alpha: float
    beta: float


@dataclass(frozen=True, slots=True)
class ThrusterParams:
    """The vertical thrusters ([thruster]): dynamics, count, the true curve (signed thrust of
    ONE thruster at each width, ascending widths) and its scale against the board's inverse."""

    kind: str
    tau_s: float
    yoerger_alpha: float
    yoerger_c: float
    count: int
    curve_us: tuple[float, ...]
    curve_N: tuple[float, ...]
    curve_error: float
    f_min_N: float


@dataclass(frozen=True, slots=True)
class PidParams:
    """The baseline users run today ([pid]): an ArduSub-style depth-hold cascade, float64.
    Position P gives a rate target (plus the reference rate), velocity PI gives an
    acceleration (plus the reference acceleration), times the mass estimate gives force."""

    kp_pos: float           # 1/s
    kp_vel: float           # 1/s
    ki_vel: float           # 1/s^2
    i_max_m_s2: float       # anti-windup: |integrator| clamp, m/s^2
    u_max_N: float          # force clamp (the integrator stops while it clamps)


@dataclass(frozen=True, slots=True)
class Scenario:
    name: str
    source: str
    sim: SimParams
    plant: PlantParams
    controller: ControllerParams
    reference: Reference
    disturbance: tuple[DisturbanceComponent, ...]
    initial: InitialState
    description: str = ""
    raw: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)
    # sensor mode (issue 11): None in state mode, the default and the paper's cases
    sensor: SensorParams | None = None
    estimator: EstimatorParams | None = None
    thruster: ThrusterParams | None = None
    pid: PidParams | None = None

    @property
    def sensor_mode(self) -> bool:
        return self.sensor is not None
    faults: FaultConfig = field(default_factory=FaultConfig)   # [faults] (afsmc.faultspec)

    def with_controller(self, **changes: Any) -> Scenario:
        return replace(self, controller=replace(self.controller, **changes))


# --------------------------------------------------------------------------- schema

_NUM = "number"
_INT = "integer"
_STR = "string"
_NUMLIST = "list of numbers"

# table -> key -> (type, required)
_SCHEMA: dict[str, dict[str, tuple[str, bool]]] = {
    "sim": {
        "duration_s": (_NUM, True),
        "plant_rate_hz": (_INT, True),
        "control_rate_hz": (_INT, True),
    },
    "plant": {"mass_kg": (_NUM, True), "drag_coeff": (_NUM, True)},
    "controller": {
        "mass_hat_kg": (_NUM, True),
        "drag_hat": (_NUM, True),
        "mu": (_NUM, True),
        "drag_bound": (_NUM, True),
        "delta_N": (_NUM, True),
        "lambda": (_NUM, True),
        "eta": (_NUM, True),
        "phi": (_NUM, True),
        "gamma": (_NUM, True),
        "centers": (_NUMLIST, True),
        "smoothing": (_STR, False),
        "law": (_STR, False),
    },
    "initial": {"depth_m": (_NUM, False), "velocity_m_s": (_NUM, False)},
}
_REFERENCE_KINDS: dict[str, dict[str, str]] = {
    "cosine": {"amplitude_m": _NUM, "omega_rad_s": _NUM},
    "constant": {"depth_m": _NUM},
}
_DISTURBANCE_KINDS: dict[str, dict[str, tuple[str, bool]]] = {
    "sine": {"amplitude_N": (_NUM, True), "frequency_hz": (_NUM, True), "phase_rad": (_NUM, False)},
    "step": {"time_s": (_NUM, True), "amplitude_N": (_NUM, True)},
    "constant": {"value_N": (_NUM, True)},
    "noise": {"std_N": (_NUM, True), "cutoff_hz": (_NUM, True), "seed": (_INT, True)},
}
_TOP_KEYS = {"name", "description", "sim", "plant", "controller", "reference", "disturbance", "initial",
             "sensor", "estimator", "thruster", "pid", "faults"}
LAWS = ("afsmc", "smc", "pid")
_PID_SCHEMA: dict[str, tuple[str, bool]] = {
    "kp_pos": (_NUM, False), "kp_vel": (_NUM, False), "ki_vel": (_NUM, False),
    "i_max_m_s2": (_NUM, False), "u_max_N": (_NUM, False)}
SENSOR_KINDS = ("state", "ms5837")
THRUSTER_KINDS = ("ideal", "first-order", "yoerger")
_BOOL = "boolean"
_INTLIST = "list of integers"
_SENSOR_SCHEMA: dict[str, tuple[str, bool]] = {
    "kind": (_STR, False), "rate_hz": (_NUM, False), "osr": (_INT, False),
    "noise_mbar": (_NUM, False), "bias_mbar": (_NUM, False), "drift_mbar_per_s": (_NUM, False),
    "latency_s": (_NUM, False), "water_density_kg_m3": (_NUM, False),
    "surface_pressure_mbar": (_NUM, False), "temperature_c": (_NUM, False),
    "prom": (_INTLIST, False), "seed": (_INT, False), "accel": (_BOOL, False),
    "accel_noise_m_s2": (_NUM, False), "accel_bias_m_s2": (_NUM, False),
    "accel_lsb_m_s2": (_NUM, False), "lost_timeout_s": (_NUM, False), "gate_m": (_NUM, False),
    "stuck_repeats": (_INT, False),
}
_ESTIMATOR_SCHEMA: dict[str, tuple[str, bool]] = {"alpha": (_NUM, False), "beta": (_NUM, False)}
_THRUSTER_SCHEMA: dict[str, tuple[str, bool]] = {
    "kind": (_STR, False), "tau_s": (_NUM, False), "yoerger_alpha": (_NUM, False),
    "yoerger_c": (_NUM, False), "count": (_INT, False), "curve_us": (_NUMLIST, False),
    "curve_N": (_NUMLIST, False), "curve_error": (_NUM, False), "f_min_N": (_NUM, False),
}
# the T200 at 16 V (afsmc.thruster): widths ascending, signed thrust of one thruster
T200_CURVE_US = (1100, 1160, 1240, 1320, 1400, 1464, 1532, 1600, 1680, 1760, 1840, 1900)
T200_CURVE_N = (-40.2, -30.134, -18.487, -9.117, -2.491, 0.0, 0.0, 3.455, 11.991, 23.941, 38.738, 51.5)
BOARD_CURVE_POINTS = 6  # per side: the board's table (firmware/thrust/thrust_map.h THR_NPTS)
SMOOTHINGS = ("sat", "tanh")
MAX_DURATION_S = 1.0e5  # about 28 h of simulated time: the trace is kept in memory
# Rates: the firmware's shortest control period is 100 us (its period parameter's minimum); the plant integrates
# at most 100 kHz. The work of one run is bounded too (plant steps, trace rows in memory).
MAX_CONTROL_RATE_HZ = 10_000
MAX_PLANT_RATE_HZ = 100_000
MAX_PLANT_STEPS = 20_000_000      # duration_s * plant_rate_hz: ~5.5 h at the paper's 1 kHz
MAX_SEED = 2**64 - 1              # numpy's generators take seeds 0..2^64-1 here
# Physical magnitudes no heave model of an underwater vehicle reaches (values beyond them are
# typos or probes, and they would overflow the float64 plant long before any metric means
# anything): depth and lengths, speed (the speed of sound in water), force.
MAX_LENGTH_M = 1.0e5
MAX_SPEED_M_S = 1500.0
MAX_FORCE_N = 1.0e7


class _Checker:
    """Type and range checks that raise ScenarioError naming the source and dotted key."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(self.source, key, problem)

    def typed(self, key: str, value: Any, kind: str) -> Any:
        if kind == _NUM:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.fail(key, f"expected a number, got {_describe(value)}")
            if isinstance(value, int):
                try:
                    value = float(value)
                except OverflowError:
                    raise self.fail(key, f"number too large for a float64, got an integer of "
                                         f"{len(str(abs(value)))} digits") from None
            if not math.isfinite(value):
                raise self.fail(key, f"expected a finite number, got {value}")
            return value
        if kind == _INT:
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.fail(key, f"expected an integer, got {_describe(value)}")
            return value
        if kind == _STR:
            if not isinstance(value, str):
                raise self.fail(key, f"expected a string, got {_describe(value)}")
            return value
        if kind == _BOOL:
            if not isinstance(value, bool):
                raise self.fail(key, f"expected true or false, got {_describe(value)}")
            return value
        if kind == _INTLIST:
            if not isinstance(value, list):
                raise self.fail(key, f"expected a list of integers, got {_describe(value)}")
            return tuple(self.typed(f"{key}[{i}]", v, _INT) for i, v in enumerate(value))
        if kind == _NUMLIST:
            if not isinstance(value, list):
                raise self.fail(key, f"expected a list of numbers, got {_describe(value)}")
            return tuple(self.typed(f"{key}[{i}]", v, _NUM) for i, v in enumerate(value))
        raise AssertionError(kind)

    def table(self, key: str, value: Any) -> Mapping[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table, got {_describe(value)}")
        return value

    def keys(self, prefix: str, table: Mapping[str, Any], allowed: Iterable[str]) -> None:
        allowed = set(allowed)
        for k in table:
            if k not in allowed:
                raise self.fail(f"{prefix}{_key(k)}", f"unknown key (allowed: {', '.join(sorted(allowed))})")

    def at_most(self, key: str, value: float, limit: float, why: str) -> None:
        if abs(value) > limit:
            raise self.fail(key, f"magnitude must be <= {limit:g} ({why}), got {value:g}")

    def positive(self, key: str, value: float) -> None:
        if not value > 0:
            raise self.fail(key, f"must be > 0, got {value:g}")

    def non_negative(self, key: str, value: float) -> None:
        if value < 0:
            raise self.fail(key, f"must be >= 0, got {value:g}")


def _describe(value: Any) -> str:
    """A short one-line description of a value (type and its repr, cut at 60 characters)."""
    try:
        text = repr(value)
    except RecursionError:  # a structure too deeply nested to print
        text = "(deeply nested)"
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


def _key(name: Any) -> str:
    """A key for a message: printable keys as they are, others quoted and escaped (one line)."""
    text = str(name)
    if text.isprintable() and len(text) <= 60 and text.strip() == text and text:
        return text
    return repr(text[:60])


def _fields(chk: _Checker, name: str, table: Any, schema: Mapping[str, tuple[str, bool]],
            defaults: Mapping[str, Any] | None = None) -> dict[str, Any]:
    tab = chk.table(name, table)
    chk.keys(f"{name}.", tab, schema)
    out: dict[str, Any] = dict(defaults or {})
    for key, (kind, required) in schema.items():
        if key in tab:
            out[key] = chk.typed(f"{name}.{key}", tab[key], kind)
        elif required:
            raise chk.fail(f"{name}.{key}", "missing required key")
    return out


def parse_scenario(data: Mapping[str, Any], source: str) -> Scenario:
    """Validate a decoded TOML document. Raises ScenarioError on the first problem."""
    chk = _Checker(source)
    chk.keys("", data, _TOP_KEYS)
    for table in ("sim", "plant", "controller", "reference"):
        if table not in data:
            raise chk.fail(table, "missing required table")

    name = chk.typed("name", data.get("name", Path(source).stem), _STR)
    description = chk.typed("description", data.get("description", ""), _STR)

    s = _fields(chk, "sim", data["sim"], _SCHEMA["sim"])
    chk.positive("sim.duration_s", s["duration_s"])
    chk.positive("sim.plant_rate_hz", s["plant_rate_hz"])
    chk.positive("sim.control_rate_hz", s["control_rate_hz"])
    if s["duration_s"] * s["control_rate_hz"] < 1.0:
        raise chk.fail("sim.duration_s", f"shorter than one control period "
                       f"({1.0 / s['control_rate_hz']:g} s), got {s['duration_s']:g}")
    if s["duration_s"] > MAX_DURATION_S:
        raise chk.fail("sim.duration_s", f"must be <= {MAX_DURATION_S:g} s, got {s['duration_s']:g}")
    if s["control_rate_hz"] > MAX_CONTROL_RATE_HZ:
        raise chk.fail("sim.control_rate_hz", f"must be <= {MAX_CONTROL_RATE_HZ} Hz (the "
                       f"firmware's shortest period, 100 us), got {s['control_rate_hz']}")
    if s["plant_rate_hz"] > MAX_PLANT_RATE_HZ:
        raise chk.fail("sim.plant_rate_hz", f"must be <= {MAX_PLANT_RATE_HZ} Hz, got "
                       f"{s['plant_rate_hz']}")
    if s["duration_s"] * s["plant_rate_hz"] > MAX_PLANT_STEPS:
        raise chk.fail("sim.duration_s", f"{s['duration_s']:g} s at {s['plant_rate_hz']} Hz is "
                       f"{s['duration_s'] * s['plant_rate_hz']:.3g} plant steps, more than "
                       f"{MAX_PLANT_STEPS:.0e} (shorten the run or lower the plant rate)")
    if s["plant_rate_hz"] % s["control_rate_hz"] != 0:
        raise chk.fail("sim.control_rate_hz",
                       f"the plant rate {s['plant_rate_hz']} Hz is not a whole multiple of "
                       f"the control rate {s['control_rate_hz']} Hz")
    sim = SimParams(**s)

    p = _fields(chk, "plant", data["plant"], _SCHEMA["plant"])
    chk.positive("plant.mass_kg", p["mass_kg"])
    chk.non_negative("plant.drag_coeff", p["drag_coeff"])
    _physical(chk, "plant", p, {"mass_kg": (1e-9, 1e7), "drag_coeff": (0.0, 1e7)})
    plant = PlantParams(**p)

    c = _fields(chk, "controller", data["controller"], _SCHEMA["controller"],
                {"smoothing": "sat", "law": "afsmc"})
    if c["law"] not in LAWS:
        raise chk.fail("controller.law", f"unknown law {c['law']!r} (allowed: {', '.join(LAWS)})")
    chk.positive("controller.mass_hat_kg", c["mass_hat_kg"])
    chk.non_negative("controller.drag_hat", c["drag_hat"])
    if c["mu"] < 1:
        raise chk.fail("controller.mu", f"must be >= 1 (mu bounds m_hat/m), got {c['mu']:g}")
    for key in ("drag_bound", "delta_N", "eta", "gamma"):
        chk.non_negative(f"controller.{key}", c[key])
    chk.positive("controller.lambda", c["lambda"])
    chk.positive("controller.phi", c["phi"])
    centers = c["centers"]
    if len(centers) < 2:
        raise chk.fail("controller.centers", f"needs at least 2 centres, got {len(centers)}")
    if any(b <= a for a, b in zip(centers, centers[1:])):
        raise chk.fail("controller.centers", "centres must be strictly increasing")
    if c["smoothing"] not in SMOOTHINGS:
        raise chk.fail("controller.smoothing",
                       f"unknown smoothing {c['smoothing']!r} (allowed: {', '.join(SMOOTHINGS)})")
    _physical(chk, "controller", c, {"mass_hat_kg": (1e-9, 1e7), "drag_hat": (0.0, 1e7),
                                     "mu": (1.0, 1e3), "drag_bound": (0.0, 1e7),
                                     "delta_N": (0.0, MAX_FORCE_N), "lambda": (1e-6, 1e6),
                                     "eta": (0.0, 1e6), "phi": (1e-9, 1e6), "gamma": (0.0, 1e12)})
    for n, v in enumerate(centers):
        chk.at_most(f"controller.centers[{n}]", v, MAX_SPEED_M_S, "the speed of sound in water, m/s")
    c["lambda_"] = c.pop("lambda")
    controller = ControllerParams(**c)

    reference = _parse_reference(chk, data["reference"])
    disturbance = _parse_disturbance(chk, data.get("disturbance", {"components": []}))
    i = _fields(chk, "initial", data.get("initial", {}), _SCHEMA["initial"],
                {"depth_m": None, "velocity_m_s": 0.0})
    if i["depth_m"] is not None:
        chk.at_most("initial.depth_m", i["depth_m"], MAX_LENGTH_M, "m")
    chk.at_most("initial.velocity_m_s", i["velocity_m_s"], MAX_SPEED_M_S,
                "the speed of sound in water, m/s")
    if i["depth_m"] is None:  # default: start on the trajectory, z~(0) = 0 as in the paper
        i["depth_m"] = reference_at(reference, 0.0)[0]
    initial = InitialState(**i)
    sensor, estimator, thruster = _parse_sensor_mode(chk, data, sim)
    faults = parse_faults(data["faults"], chk.fail, sim.duration_s) if "faults" in data else FaultConfig()
    if faults.sensor and sensor is None:
        raise chk.fail(f"faults.{faults.sensor[0].kind}", "a sensor fault acts on the Bar30's "
                       "conversions: it needs the sensor mode (a [sensor] table)")
    pdef = {"kp_pos": 3.0, "kp_vel": 6.0, "ki_vel": 3.0, "i_max_m_s2": 0.5, "u_max_N": 100.0}
    pf = _fields(chk, "pid", data.get("pid", {}), _PID_SCHEMA, pdef)
    for key in ("kp_pos", "kp_vel", "i_max_m_s2", "u_max_N"):
        chk.positive(f"pid.{key}", pf[key])
    chk.non_negative("pid.ki_vel", pf["ki_vel"])
    _physical(chk, "pid", pf, {"kp_pos": (0.0, 1e4), "kp_vel": (0.0, 1e4), "ki_vel": (0.0, 1e6),
                               "i_max_m_s2": (0.0, 1e3), "u_max_N": (0.0, MAX_FORCE_N)})
    return Scenario(name=name, source=source, sim=sim, plant=plant, controller=controller,
                    reference=reference, disturbance=disturbance, initial=initial,
                    description=description, raw=data, sensor=sensor, estimator=estimator,
                    thruster=thruster, pid=PidParams(**pf), faults=faults)


def _parse_sensor_mode(chk: _Checker, data: Mapping[str, Any], sim: SimParams):
    """[sensor], [estimator], [thruster]: (None, None, None) in state mode (no [sensor], or
    kind = "state"); the other two tables are refused there, since only the sensor mode uses
    them."""
    from afsmc.sensors import ms5837

    stab = chk.table("sensor", data.get("sensor", {}))
    kind = chk.typed("sensor.kind", stab.get("kind", "state"), _STR)
    if kind not in SENSOR_KINDS:
        raise chk.fail("sensor.kind", f"unknown kind {kind!r} (allowed: {', '.join(SENSOR_KINDS)})")
    if kind == "state":
        for k in stab:
            if k != "kind":
                raise chk.fail(f"sensor.{_key(k)}", "only used in sensor mode: set sensor.kind = \"ms5837\"")
        for table in ("estimator", "thruster"):
            if table in data:
                raise chk.fail(table, "only used in sensor mode: set sensor.kind = \"ms5837\"")
        return None, None, None
    defaults = {"kind": kind, "rate_hz": 50.0, "osr": 4096, "noise_mbar": None, "bias_mbar": 0.0,
                "drift_mbar_per_s": 0.0, "latency_s": None, "water_density_kg_m3": 1025.0,
                "surface_pressure_mbar": 1013.25, "temperature_c": 15.0,
                "prom": ms5837.DEFAULT_PROM, "seed": 1, "accel": False, "accel_noise_m_s2": 0.0,
                "accel_bias_m_s2": 0.0, "accel_lsb_m_s2": 9.80665 / 16384,
                "lost_timeout_s": 0.2, "gate_m": 0.5, "stuck_repeats": 24}
    f = _fields(chk, "sensor", stab, _SENSOR_SCHEMA, defaults)
    rate = f["rate_hz"]
    chk.positive("sensor.rate_hz", rate)
    steps = sim.control_rate_hz / rate
    if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise chk.fail("sensor.rate_hz", f"the control rate {sim.control_rate_hz} Hz must be a "
                       f"whole multiple of the sensor rate, got {rate:g} Hz")
    if f["osr"] not in ms5837.OSR_TABLE:
        raise chk.fail("sensor.osr", f"must be one of {', '.join(map(str, ms5837.OSR_TABLE))}, "
                       f"got {f['osr']}")
    conv = ms5837.OSR_TABLE[f["osr"]][0]
    if 2 * conv > 1.0 / rate + 1e-12:
        raise chk.fail("sensor.rate_hz", f"{rate:g} Hz leaves {1e3 / rate:.3g} ms per sample, less "
                       f"than the two conversions (D1, D2) of OSR {f['osr']} ({2e3 * conv:.3g} ms)")
    for key in ("noise_mbar", "drift_mbar_per_s", "accel_noise_m_s2"):
        if f[key] is not None:
            chk.non_negative(f"sensor.{key}", f[key])
    for key, lim in (("noise_mbar", 1000.0), ("bias_mbar", 1000.0), ("drift_mbar_per_s", 100.0),
                     ("accel_noise_m_s2", 100.0), ("accel_bias_m_s2", 100.0)):
        if f[key] is not None:
            chk.at_most(f"sensor.{key}", f[key], lim, "a sensor error of that size is no sensor")
    if f["latency_s"] is not None:
        if not 0.0 <= f["latency_s"] <= 1.0 / rate:
            raise chk.fail("sensor.latency_s", f"must be within 0 .. one sensor period "
                           f"({1.0 / rate:g} s), got {f['latency_s']:g}")
    if not 900.0 <= f["water_density_kg_m3"] <= 1100.0:
        raise chk.fail("sensor.water_density_kg_m3", f"must be within 900 .. 1100 kg/m^3 (the "
                       f"board's range), got {f['water_density_kg_m3']:g}")
    if not 0.0 <= f["surface_pressure_mbar"] <= 2000.0:
        raise chk.fail("sensor.surface_pressure_mbar", f"must be within 0 .. 2000 mbar, got "
                       f"{f['surface_pressure_mbar']:g}")
    if not -20.0 <= f["temperature_c"] <= 85.0:
        raise chk.fail("sensor.temperature_c", f"must be within -20 .. 85 degC (the 30BA's "
                       f"operating range), got {f['temperature_c']:g}")
    prom = tuple(f["prom"])
    if len(prom) != 7:
        raise chk.fail("sensor.prom", f"needs the 7 PROM words C0..C6 (C0 holds the CRC), got {len(prom)}")
    for n, w in enumerate(prom):
        if not 0 <= w <= 0xFFFF:
            raise chk.fail(f"sensor.prom[{n}]", f"must be a 16-bit word 0..65535, got {w}")
    try:
        ms5837.check_prom(prom)
    except ms5837.PromError as exc:
        raise chk.fail("sensor.prom", str(exc)) from None
    f["prom"] = prom
    if not 0 <= f["seed"] <= MAX_SEED:
        raise chk.fail("sensor.seed", f"must be an integer 0..2^64-1, got {f['seed']}")
    if not 1e-6 <= f["accel_lsb_m_s2"] <= 0.1:
        raise chk.fail("sensor.accel_lsb_m_s2", f"must be within 1e-6 .. 0.1 m/s^2 per count, got "
                       f"{f['accel_lsb_m_s2']:g}")
    for key, hi, unit in (("lost_timeout_s", 10.0, "s"), ("gate_m", 100.0, "m")):
        if not 0.0 <= f[key] <= hi:
            raise chk.fail(f"sensor.{key}", f"must be within 0 .. {hi:g} {unit} (0: off), got {f[key]:g}")
    if not 0 <= f["stuck_repeats"] <= 10000:
        raise chk.fail("sensor.stuck_repeats", f"must be an integer 0 .. 10000 (0: off), got "
                       f"{f['stuck_repeats']}")
    sensor = SensorParams(**f)

    etab = data.get("estimator", {})
    e_def = {"alpha": 0.1, "beta": 0.005} if f["accel"] else {"alpha": 0.3, "beta": 0.04}
    e = _fields(chk, "estimator", etab, _ESTIMATOR_SCHEMA, e_def)
    if not 0.0 < e["alpha"] <= 1.0:
        raise chk.fail("estimator.alpha", f"must be within (0, 1], got {e['alpha']:g}")
    if not 0.0 <= e["beta"] <= 2.0 or e["beta"] >= 4.0 - 2.0 * e["alpha"]:
        raise chk.fail("estimator.beta", f"must be within [0, 2] and below 4 - 2 alpha = "
                       f"{4.0 - 2.0 * e['alpha']:g} (the alpha-beta filter's stability triangle), "
                       f"got {e['beta']:g}")
    estimator = EstimatorParams(**e)

    t_def = {"kind": "first-order", "tau_s": 0.1, "yoerger_alpha": 0.0159, "yoerger_c": 5.2e-4,
             "count": 2, "curve_us": T200_CURVE_US, "curve_N": T200_CURVE_N, "curve_error": 1.0,
             "f_min_N": 0.0}
    t = _fields(chk, "thruster", data.get("thruster", {}), _THRUSTER_SCHEMA, t_def)
    if t["kind"] not in THRUSTER_KINDS:
        raise chk.fail("thruster.kind", f"unknown kind {t['kind']!r} (allowed: {', '.join(THRUSTER_KINDS)})")
    for key in ("tau_s", "yoerger_alpha", "yoerger_c"):
        chk.positive(f"thruster.{key}", t[key])
    if t["tau_s"] > 10.0:
        raise chk.fail("thruster.tau_s", f"must be <= 10 s, got {t['tau_s']:g}")
    if not 1 <= t["count"] <= 8:
        raise chk.fail("thruster.count", f"must be 1..8 (the board's limit), got {t['count']}")
    if not 0.5 <= t["curve_error"] <= 1.5:
        raise chk.fail("thruster.curve_error", f"must be within 0.5 .. 1.5, got {t['curve_error']:g}")
    chk.non_negative("thruster.f_min_N", t["f_min_N"])
    chk.at_most("thruster.f_min_N", t["f_min_N"], 100.0, "N")
    _check_curve(chk, tuple(t["curve_us"]), tuple(t["curve_N"]))
    t["curve_us"], t["curve_N"] = tuple(t["curve_us"]), tuple(t["curve_N"])
    return sensor, estimator, ThrusterParams(**t)


def _check_curve(chk: _Checker, us: tuple[float, ...], n: tuple[float, ...]) -> None:
    """Ascending widths in 1100..1900, whole microseconds; signed thrusts; exactly
    BOARD_CURVE_POINTS points each side of neutral (1500), the one nearest neutral with zero
    thrust (the dead band's edge), thrust magnitudes strictly increasing away from it."""
    if len(us) != len(n):
        raise chk.fail("thruster.curve_N", f"has {len(n)} values for {len(us)} widths in curve_us")
    for i, w in enumerate(us):
        if w != int(w) or not 1100 <= w <= 1900:
            raise chk.fail(f"thruster.curve_us[{i}]", f"must be a whole width in 1100..1900 us, got {w:g}")
    for i in range(1, len(us)):
        if us[i] <= us[i - 1]:
            raise chk.fail(f"thruster.curve_us[{i}]", f"widths must strictly increase ({us[i - 1]:g} "
                           f"then {us[i]:g})")
    rev = [i for i, w in enumerate(us) if w < 1500]
    fwd = [i for i, w in enumerate(us) if w > 1500]
    if len(rev) != BOARD_CURVE_POINTS or len(fwd) != BOARD_CURVE_POINTS or len(rev) + len(fwd) != len(us):
        raise chk.fail("thruster.curve_us", f"needs exactly {BOARD_CURVE_POINTS} widths below and "
                       f"{BOARD_CURVE_POINTS} above neutral 1500 us (the board's table), got "
                       f"{len(rev)} and {len(fwd)}")
    if n[rev[-1]] != 0.0 or n[fwd[0]] != 0.0:
        raise chk.fail("thruster.curve_N", "the widths nearest neutral are the dead band's edges: "
                       f"their thrust must be 0, got {n[rev[-1]]:g} and {n[fwd[0]]:g}")
    for i in fwd[1:]:
        if n[i] - n[i - 1] < 0.1:
            raise chk.fail(f"thruster.curve_N[{i}]", f"forward thrust must increase by at least "
                           f"0.1 N per point ({n[i - 1]:g} then {n[i]:g} N): not monotonic")
    for i in rev[:-1]:
        if n[i + 1] - n[i] < 0.1:
            raise chk.fail(f"thruster.curve_N[{i}]", f"reverse thrust must rise towards the dead "
                           f"band by at least 0.1 N per point ({n[i]:g} then {n[i + 1]:g} N): "
                           f"not monotonic")
    for i, v in enumerate(n):
        chk.at_most(f"thruster.curve_N[{i}]", v, 1000.0, "N per thruster")


def _parse_reference(chk: _Checker, value: Any) -> Reference:
    tab = chk.table("reference", value)
    kind = chk.typed("reference.kind", tab.get("kind", "cosine"), _STR)
    if kind not in _REFERENCE_KINDS:
        raise chk.fail("reference.kind",
                       f"unknown kind {kind!r} (allowed: {', '.join(_REFERENCE_KINDS)})")
    schema = {k: (t, True) for k, t in _REFERENCE_KINDS[kind].items()}
    fields = _fields(chk, "reference", {k: v for k, v in tab.items() if k != "kind"}, schema)
    if kind == "cosine":
        chk.at_most("reference.amplitude_m", fields["amplitude_m"], MAX_LENGTH_M, "m")
        chk.at_most("reference.omega_rad_s", fields["omega_rad_s"], 1e4, "rad/s")
        a, w = abs(fields["amplitude_m"]), abs(fields["omega_rad_s"])
        if a * w > MAX_SPEED_M_S:
            raise chk.fail("reference", f"amplitude_m * omega_rad_s = {a * w:g} m/s exceeds "
                           f"{MAX_SPEED_M_S:g} m/s (the speed of sound in water)")
        return CosineReference(**fields)
    chk.at_most("reference.depth_m", fields["depth_m"], MAX_LENGTH_M, "m")
    return ConstantReference(**fields)


def _parse_disturbance(chk: _Checker, value: Any) -> tuple[DisturbanceComponent, ...]:
    tab = chk.table("disturbance", value)
    chk.keys("disturbance.", tab, {"components"})
    comps = tab.get("components", [])
    if not isinstance(comps, list):
        raise chk.fail("disturbance.components", f"expected a list of tables, got {_describe(comps)}")
    out: list[DisturbanceComponent] = []
    for n, comp in enumerate(comps):
        key = f"disturbance.components[{n}]"
        ctab = chk.table(key, comp)
        if "kind" not in ctab:
            raise chk.fail(f"{key}.kind", "missing required key")
        kind = chk.typed(f"{key}.kind", ctab["kind"], _STR)
        if kind not in _DISTURBANCE_KINDS:
            raise chk.fail(f"{key}.kind",
                           f"unknown kind {kind!r} (allowed: {', '.join(_DISTURBANCE_KINDS)})")
        f = _fields(chk, key, {k: v for k, v in ctab.items() if k != "kind"}, _DISTURBANCE_KINDS[kind])
        for force in ("amplitude_N", "value_N", "std_N"):
            if force in f:
                chk.at_most(f"{key}.{force}", f[force], MAX_FORCE_N, "N")
        if kind == "sine":
            chk.non_negative(f"{key}.frequency_hz", f["frequency_hz"])
            chk.at_most(f"{key}.frequency_hz", f["frequency_hz"], MAX_PLANT_RATE_HZ, "Hz")
            if "phase_rad" in f:
                chk.at_most(f"{key}.phase_rad", f["phase_rad"], 1e6, "rad")
            out.append(SineDisturbance(**f))
        elif kind == "step":
            out.append(StepDisturbance(**f))
        elif kind == "constant":
            out.append(ConstantDisturbance(**f))
        else:
            chk.non_negative(f"{key}.std_N", f["std_N"])
            chk.positive(f"{key}.cutoff_hz", f["cutoff_hz"])
            chk.at_most(f"{key}.cutoff_hz", f["cutoff_hz"], 1e9, "Hz")
            if not 0 <= f["seed"] <= MAX_SEED:
                raise chk.fail(f"{key}.seed", f"must be an integer 0..2^64-1, got {f['seed']}")
            out.append(NoiseDisturbance(**f))
    return tuple(out)


def _physical(chk: _Checker, table: str, values: Mapping[str, float],
              ranges: Mapping[str, tuple[float, float]]) -> None:
    """Each value within [lo, hi] (physically sane bounds, named in the error)."""
    for key, (lo, hi) in ranges.items():
        v = values[key]
        if not lo <= v <= hi:
            raise chk.fail(f"{table}.{key}", f"must be within {lo:g} .. {hi:g}, got {v:g}")


def reference_at(ref: Reference, t_s: float) -> tuple[float, float, float]:
    """Desired depth, velocity and acceleration at time t (exact derivatives)."""
    if isinstance(ref, CosineReference):
        a, w = ref.amplitude_m, ref.omega_rad_s
        return (a * (1.0 - math.cos(w * t_s)), a * w * math.sin(w * t_s), a * w * w * math.cos(w * t_s))
    return (ref.depth_m, 0.0, 0.0)


# --------------------------------------------------------------------------- loading


def bundled_names() -> list[str]:
    root = resources.files("afsmc") / "scenarios"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _read(name_or_path: str) -> tuple[str, str]:
    """Returns (source label, TOML text)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists() or "/" in name_or_path:
        try:
            return str(path), path.read_text(encoding="utf-8")
        except OSError as exc:
            raise UserError(f"{path}: cannot read scenario: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise UserError(f"{path}: not a UTF-8 text file (byte {exc.start})") from None
    res = resources.files("afsmc") / "scenarios" / f"{name_or_path}.toml"
    if not res.is_file():
        raise UserError(f"unknown scenario {name_or_path!r}: not a file, and not a bundled "
                        f"name ({', '.join(bundled_names())})")
    return f"{name_or_path} (bundled)", res.read_text(encoding="utf-8")


def parse_override(text: str) -> tuple[list[str], Any]:
    """`controller.gamma=0` -> (["controller", "gamma"], 0). The value is a TOML literal;
    anything that is not one is taken as a bare string."""
    if "=" not in text:
        raise UserError(f"--set {text!r}: expected KEY=VALUE, e.g. controller.gamma=0")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise UserError(f"--set {text!r}: bad key {key!r}")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    except (RecursionError, ValueError, OverflowError, MemoryError) as exc:
        raise UserError(f"--set {key}: the value cannot be read as TOML "
                        f"({_parser_failure(exc)})") from None
    return key.split("."), value


def key_parts(key: str) -> list[str | int]:
    """`disturbance.components[0].amplitude_N` -> ["disturbance", "components", 0,
    "amplitude_N"]: dotted names, each optionally followed by [index]s. ValueError if it is
    not that shape."""
    parts: list[str | int] = []
    for name in key.split("."):
        head, _, rest = name.partition("[")
        if not head:
            raise ValueError(f"bad key {key!r}")
        parts.append(head)
        while rest:
            num, sep, rest = rest.partition("]")
            if not sep or not num.isdigit() or (rest and not rest.startswith("[")):
                raise ValueError(f"bad key {key!r}")
            parts.append(int(num))
            rest = rest[1:]
    return parts


def set_key(data: dict[str, Any], key: str, value: Any) -> None:
    """Sets a dotted key (with [index] into lists) in a scenario's TOML data; a missing table
    is created, a missing list element is an error (UserError naming the key)."""
    try:
        path = key_parts(key)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    node: Any = data
    for depth, part in enumerate(path[:-1]):
        where = _render(path[:depth + 1])
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise UserError(f"{key}: {where} does not exist")
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise UserError(f"{key}: {_render(path[:depth])!r} is not a table")
            if isinstance(path[depth + 1], int):
                node = node.get(part)
            else:
                node = node.setdefault(part, {})
    last = path[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise UserError(f"{key}: {_render(path)} does not exist")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise UserError(f"{key}: {_render(path[:-1])!r} is not a table")
        node[last] = value


def get_key(data: Mapping[str, Any], key: str) -> Any:
    """The value at a dotted key (KeyError if there is none)."""
    node: Any = data
    for part in key_parts(key):
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            raise KeyError(key) from None
    return node


def _render(path: list[str | int]) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    for text in overrides:
        path, value = parse_override(text)
        if any("[" in part for part in path):
            # an element of a list: disturbance.components[0].amplitude_N=3
            try:
                set_key(data, ".".join(path), value)
            except UserError as exc:
                raise UserError(f"--set {text!r}: {exc}") from None
            continue
        node: Any = data
        for part in path[:-1]:
            if not isinstance(node, dict):
                raise UserError(f"--set {text!r}: {part!r} is not a table")
            node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise UserError(f"--set {text!r}: {'.'.join(path[:-1])!r} is not a table")
        node[path[-1]] = value
    return data


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _parser_failure(exc: BaseException) -> str:
    if isinstance(exc, RecursionError):
        return "nested too deeply"
    if isinstance(exc, MemoryError):
        return "too large"
    return _one_line(str(exc))[:120] or type(exc).__name__


def load_scenario(name_or_path: str, overrides: Iterable[str] = (),
                  duration_s: float | None = None) -> Scenario:
    """Load, override (`--set`, `--duration`) and validate a scenario."""
    source, text = _read(name_or_path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{source}: not valid TOML: {_one_line(str(exc))}") from None
    except (RecursionError, ValueError, OverflowError, MemoryError) as exc:
        # tomllib recurses per nesting level; any failure of the parser is the file's problem
        raise UserError(f"{source}: not valid TOML: {_parser_failure(exc)}") from None
    overrides = list(overrides)
    if duration_s is not None:
        overrides.append(f"sim.duration_s={duration_s!r}")
    data = apply_overrides(data, overrides)
    if overrides:
        source = f"{source} with --set"
    return parse_scenario(data, source)
