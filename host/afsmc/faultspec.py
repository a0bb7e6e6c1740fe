"""The scenario's `[faults]` table (and `afsmc sil --fault KIND=VALUE`): what the fault
injector (afsmc.transport.faults) does to the link, validated key by key. Every problem is a
ScenarioError naming `faults.<key>` and what is wrong; nothing is guessed.

    [faults]
    seed = 7                              # the injector's seed (default 0)
    loss = 0.01                           # probability per frame / message, both directions
    loss = "0.01@to_board"                # ... one direction (to_board, from_board, both)
    loss = { p = 0.01, direction = "from_board" }
    burst_loss = "0.01:0.5"               # Gilbert-Elliott p_enter:p_exit (or a table)
    delay = 1                             # control periods (lockstep); "1:1" periods:jitter
    delay = { periods = 1, jitter = 1, direction = "both" }
    duplicate = 0.01                      # probability per message (as loss)
    reorder = 0.01
    corrupt = 0.01                        # bit flips: MAVLink's CRC catches them; CAN: an
                                          # error frame, the frame is lost
    outage = "40:0.1"                     # START_S:LENGTH_S, all traffic both ways (or a list)
    bus_off = "40:0.1"                    # CAN only: bus-off START_S:LENGTH_S (error frames)
    board_reset = 30.0                    # AT_S: the board process killed and restarted (or a list)
    rearm = "after_link_s:0.1"            # "never" | "after_link_s:X" (default after_link_s:0.1)
    esc_hold_s = 0.02                     # the ESC holds the last command this long, then neutral

The sensor faults (the sensor mode: they act on the Bar30's conversions, before any link, in
the PX4 failure-injection style; each over a window START_S:LENGTH_S, or a list of them):
    sensor_off = "20:1"                   # no conversion ends: D1 = D2 = 0 (a dead bus)
    sensor_stuck = "20:1"                 # every conversion repeats the last good one's words
    sensor_garbage = "20:1"               # every conversion is random 24-bit words
    sensor_delayed = "0.2:20:10"          # S:START_S:LENGTH_S: conversions of the depth S late
    sensor_intermittent = "0.3:20:10"     # P:START_S:LENGTH_S: each conversion lost with P
    sensor_delayed = { s = 0.2, window = "20:10" }       # (the same, as tables)
    sensor_intermittent = { p = 0.3, window = "20:10" }
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

DIRECTIONS = ("to_board", "from_board", "both")
PROB_KINDS = ("loss", "duplicate", "reorder", "corrupt")
LINK_KINDS = ("loss", "burst_loss", "delay", "duplicate", "reorder", "corrupt", "outage", "bus_off",
              "board_reset")
SENSOR_KINDS = ("sensor_off", "sensor_stuck", "sensor_garbage", "sensor_delayed",
                "sensor_intermittent")
KINDS = LINK_KINDS + SENSOR_KINDS
KEYS = KINDS + ("seed", "rearm", "esc_hold_s")
MAX_SENSOR_DELAY_S = 1.0   # the sensor emulator keeps >= 2 s of depth history
MAX_SEED = 2**64 - 1
MAX_DELAY_PERIODS = 1000
DEFAULT_REARM = "after_link_s:0.1"
DEFAULT_ESC_HOLD_S = 0.02   # = the board's watchdog default: both give up together


@dataclass(frozen=True, slots=True)
class Prob:
    p: float
    direction: str = "both"


@dataclass(frozen=True, slots=True)
class Burst:
    p_enter: float
    p_exit: float
    direction: str = "both"


@dataclass(frozen=True, slots=True)
class Delay:
    periods: int
    jitter: int = 0
    direction: str = "both"


@dataclass(frozen=True, slots=True)
class Window:
    start_s: float
    length_s: float

    @property
    def end_s(self) -> float:
        return self.start_s + self.length_s

    def holds(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.end_s


@dataclass(frozen=True, slots=True)
class SensorFault:
    """A sensor fault over a window: value is the delay in s (sensor_delayed) or the
    probability of losing a conversion (sensor_intermittent), else 0."""

    kind: str
    window: Window
    value: float = 0.0


@dataclass(frozen=True, slots=True)
class FaultConfig:
    seed: int = 0
    loss: Prob | None = None
    burst_loss: Burst | None = None
    delay: Delay | None = None
    duplicate: Prob | None = None
    reorder: Prob | None = None
    corrupt: Prob | None = None
    outage: tuple[Window, ...] = ()
    bus_off: tuple[Window, ...] = ()
    board_reset: tuple[float, ...] = ()
    sensor: tuple[SensorFault, ...] = ()    # sorted by start
    rearm_after_s: float | None = 0.1       # None: never
    esc_hold_s: float = DEFAULT_ESC_HOLD_S
    given: tuple[str, ...] = field(default=())  # the keys the table set

    @property
    def link_active(self) -> bool:
        """True if a fault acts on the link (the run then goes through the fault injector)."""
        return any(getattr(self, k) for k in LINK_KINDS)

    @property
    def sensor_active(self) -> bool:
        """True if a sensor fault acts on the Bar30's conversions (sensor mode)."""
        return bool(self.sensor)

    @property
    def active(self) -> bool:
        """True if any fault is injected, on the link or on the sensor."""
        return self.link_active or self.sensor_active

    @property
    def rearm(self) -> str:
        return "never" if self.rearm_after_s is None else f"after_link_s:{self.rearm_after_s:g}"

    def describe(self) -> dict[str, Any]:
        """The configuration as plain data (metrics.json)."""
        out: dict[str, Any] = {"seed": self.seed, "rearm": self.rearm, "esc_hold_s": self.esc_hold_s}
        for k in ("loss", "burst_loss", "delay", "duplicate", "reorder", "corrupt"):
            v = getattr(self, k)
            if v is not None:
                out[k] = {f: getattr(v, f) for f in v.__slots__}
        if self.outage:
            out["outage"] = [[w.start_s, w.length_s] for w in self.outage]
        if self.bus_off:
            out["bus_off"] = [[w.start_s, w.length_s] for w in self.bus_off]
        if self.board_reset:
            out["board_reset"] = list(self.board_reset)
        for f in self.sensor:
            row: dict[str, Any] = {"start_s": f.window.start_s, "length_s": f.window.length_s}
            if f.kind == "sensor_delayed":
                row["s"] = f.value
            elif f.kind == "sensor_intermittent":
                row["p"] = f.value
            out.setdefault(f.kind, []).append(row)
        return out


Fail = Callable[[str, str], Exception]


def _number(fail: Fail, key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        if isinstance(v, str):
            try:
                v = float(v)
            except ValueError:
                raise fail(key, f"expected a number, got {v!r}") from None
        else:
            raise fail(key, f"expected a number, got {type(v).__name__} {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise fail(key, f"expected a finite number, got {v!r}")
    return x


def _prob(fail: Fail, key: str, v: Any) -> float:
    x = _number(fail, key, v)
    if not 0.0 <= x <= 1.0:
        raise fail(key, f"a probability must be in 0..1, got {x:g}")
    return x


def _direction(fail: Fail, key: str, v: Any) -> str:
    if v not in DIRECTIONS:
        raise fail(key, f"unknown direction {v!r} (allowed: {', '.join(DIRECTIONS)})")
    return v


def _split_dir(fail: Fail, key: str, v: Any) -> tuple[Any, str]:
    """"VALUE@DIRECTION" -> (VALUE, DIRECTION); anything else -> (v, "both")."""
    if isinstance(v, str) and "@" in v:
        val, _, d = v.partition("@")
        return val.strip(), _direction(fail, f"{key} (after @)", d.strip())
    return v, "both"


def _table(fail: Fail, key: str, v: dict, allowed: dict[str, Callable[[str, Any], Any]],
           required: tuple[str, ...]) -> dict[str, Any]:
    for k in v:
        if k not in allowed:
            raise fail(f"{key}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    for k in required:
        if k not in v:
            raise fail(f"{key}.{k}", "missing required key")
    return {k: allowed[k](f"{key}.{k}", x) for k, x in v.items()}


def _integer(fail: Fail, key: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, str):
        try:
            v = int(v.strip())
        except ValueError:
            raise fail(key, f"expected an integer, got {v!r}") from None
    if isinstance(v, bool) or not isinstance(v, int):
        raise fail(key, f"expected an integer, got {type(v).__name__} {v!r}")
    if not lo <= v <= hi:
        raise fail(key, f"must be in {lo}..{hi}, got {v}")
    return v


def _parse_prob(fail: Fail, key: str, v: Any) -> Prob:
    if isinstance(v, dict):
        t = _table(fail, key, v, {"p": lambda k, x: _prob(fail, k, x),
                                  "direction": lambda k, x: _direction(fail, k, x)}, ("p",))
        return Prob(**t)
    val, d = _split_dir(fail, key, v)
    return Prob(_prob(fail, key, val), d)


def _parse_burst(fail: Fail, key: str, v: Any) -> Burst:
    if isinstance(v, dict):
        t = _table(fail, key, v, {"p_enter": lambda k, x: _prob(fail, k, x),
                                  "p_exit": lambda k, x: _prob(fail, k, x),
                                  "direction": lambda k, x: _direction(fail, k, x)},
                   ("p_enter", "p_exit"))
        b = Burst(**t)
    else:
        val, d = _split_dir(fail, key, v)
        if not isinstance(val, str) or val.count(":") != 1:
            raise fail(key, f"expected \"P_ENTER:P_EXIT\" (Gilbert-Elliott) or a table "
                            f"{{p_enter, p_exit, direction}}, got {v!r}")
        a, b_ = val.split(":")
        b = Burst(_prob(fail, f"{key} (p_enter)", a), _prob(fail, f"{key} (p_exit)", b_), d)
    if b.p_enter > 0 and b.p_exit == 0:
        raise fail(key, "p_exit = 0 with p_enter > 0: the link would never leave the bad state")
    return b


def _parse_delay(fail: Fail, key: str, v: Any) -> Delay:
    per = lambda k, x: _integer(fail, k, x, 0, MAX_DELAY_PERIODS)  # noqa: E731
    if isinstance(v, dict):
        t = _table(fail, key, v, {"periods": per, "jitter": per,
                                  "direction": lambda k, x: _direction(fail, k, x)}, ("periods",))
        return Delay(**t)
    val, d = _split_dir(fail, key, v)
    if isinstance(val, str) and ":" in val:
        a, _, j = val.partition(":")
        return Delay(per(f"{key} (periods)", a), per(f"{key} (jitter)", j), d)
    if isinstance(val, float) and val.is_integer():
        val = int(val)
    if isinstance(val, float):
        raise fail(key, f"a delay is a whole number of control periods in lockstep, got {val:g}")
    return Delay(per(key, val), 0, d)


def _parse_window(fail: Fail, key: str, v: Any, duration_s: float) -> Window:
    if not isinstance(v, str) or v.count(":") != 1:
        raise fail(key, f"expected \"START_S:LENGTH_S\", got {v!r}")
    a, b = v.split(":")
    w = Window(_number(fail, f"{key} (start)", a), _number(fail, f"{key} (length)", b))
    if w.start_s < 0:
        raise fail(key, f"start must be >= 0 s, got {w.start_s:g}")
    if w.length_s <= 0:
        raise fail(key, f"length must be > 0 s, got {w.length_s:g}")
    if w.start_s >= duration_s:
        raise fail(key, f"starts at {w.start_s:g} s, after the run's end ({duration_s:g} s)")
    return w


def _parse_sensor(fail: Fail, kind: str, key: str, v: Any, duration_s: float) -> SensorFault:
    """One sensor fault: "START:LENGTH" (off, stuck, garbage), "X:START:LENGTH" (delayed: X
    in s; intermittent: X a probability), or a table {window, s | p}."""
    need = {"sensor_delayed": "s", "sensor_intermittent": "p"}.get(kind)
    if isinstance(v, dict):
        allowed = {"window"} | ({need} if need else set())
        for k in v:
            if k not in allowed:
                raise fail(f"{key}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
        for k in sorted(allowed):
            if k not in v:
                raise fail(f"{key}.{k}", "missing required key")
        window, x = v["window"], v.get(need) if need else None
        wkey, xkey = f"{key}.window", f"{key}.{need}"
    else:
        form = f"\"{need.upper()}:START_S:LENGTH_S\"" if need else "\"START_S:LENGTH_S\""
        parts = v.split(":") if isinstance(v, str) else []
        if len(parts) != (3 if need else 2):
            raise fail(key, f"expected {form} or a table, got {type(v).__name__} {v!r}")
        x = parts[0] if need else None
        window = ":".join(parts[-2:])
        wkey = xkey = key
    w = _parse_window(fail, wkey, window, duration_s)
    value = 0.0
    if kind == "sensor_delayed":
        value = _number(fail, f"{xkey} (delay)", x)
        if not 0 < value <= MAX_SENSOR_DELAY_S:
            raise fail(xkey, f"the delay must be in (0, {MAX_SENSOR_DELAY_S:g}] s, got {value:g}")
    elif kind == "sensor_intermittent":
        value = _prob(fail, f"{xkey} (probability)", x)
    return SensorFault(kind, w, value)


def _listed(v: Any) -> list[Any]:
    return list(v) if isinstance(v, list) else [v]


def parse_faults(value: Any, fail: Fail, duration_s: float) -> FaultConfig:
    """The `[faults]` table. fail(key, problem) makes the error (ScenarioError)."""
    if not isinstance(value, dict):
        raise fail("faults", f"expected a table, got {type(value).__name__} {value!r}")
    for k in value:
        if k not in KEYS:
            raise fail(f"faults.{k}", f"unknown key (allowed: {', '.join(sorted(KEYS))})")
    out: dict[str, Any] = {"given": tuple(value)}
    for k, v in value.items():
        key = f"faults.{k}"
        if k == "seed":
            out["seed"] = _integer(fail, key, v, 0, MAX_SEED)
        elif k in PROB_KINDS:
            out[k] = _parse_prob(fail, key, v)
        elif k == "burst_loss":
            out[k] = _parse_burst(fail, key, v)
        elif k == "delay":
            out[k] = _parse_delay(fail, key, v)
        elif k in ("outage", "bus_off"):
            ws = tuple(_parse_window(fail, f"{key}[{i}]" if isinstance(v, list) else key, x,
                                     duration_s) for i, x in enumerate(_listed(v)))
            out[k] = tuple(sorted(ws, key=lambda w: w.start_s))
        elif k in SENSOR_KINDS:
            out.setdefault("sensor", [])
            out["sensor"] += [_parse_sensor(fail, k, f"{key}[{i}]" if isinstance(v, list) else key,
                                            x, duration_s) for i, x in enumerate(_listed(v))]
        elif k == "board_reset":
            ats = []
            for i, x in enumerate(_listed(v)):
                kk = f"{key}[{i}]" if isinstance(v, list) else key
                at = _number(fail, kk, x)
                if not 0 < at < duration_s:
                    raise fail(kk, f"must be inside the run (0 < AT_S < {duration_s:g}), got {at:g}")
                ats.append(at)
            out[k] = tuple(sorted(ats))
        elif k == "rearm":
            if v == "never":
                out["rearm_after_s"] = None
            elif isinstance(v, str) and v.startswith("after_link_s:"):
                x = _number(fail, key, v[len("after_link_s:"):])
                if x < 0:
                    raise fail(key, f"after_link_s must be >= 0 s, got {x:g}")
                out["rearm_after_s"] = x
            else:
                raise fail(key, f"expected \"never\" or \"after_link_s:X\", got {v!r}")
        elif k == "esc_hold_s":
            x = _number(fail, key, v)
            if x < 0:
                raise fail(key, f"must be >= 0 s, got {x:g}")
            out[k] = x
    if "sensor" in out:
        out["sensor"] = tuple(sorted(out["sensor"], key=lambda f: (f.window.start_s, f.kind)))
    cfg = FaultConfig(**out)
    for a_ in cfg.sensor:
        for b_ in cfg.sensor:
            if a_ is not b_ and a_.window.start_s <= b_.window.start_s < a_.window.end_s:
                raise fail(f"faults.{b_.kind}", f"window {b_.window.start_s:g}:{b_.window.length_s:g} "
                                               f"overlaps {a_.kind}'s {a_.window.start_s:g}:"
                                               f"{a_.window.length_s:g} (one sensor fault at a time)")
    for a in cfg.outage + cfg.bus_off:
        for b in cfg.outage + cfg.bus_off:
            if a is not b and a.start_s <= b.start_s < a.end_s:
                raise fail("faults.outage", f"windows {a.start_s:g}:{a.length_s:g} and "
                                            f"{b.start_s:g}:{b.length_s:g} overlap")
    return cfg


def cli_overrides(faults: list[str], seed: int | None) -> list[str]:
    """`--fault KIND=VALUE` and `--seed N` as `--set faults.KIND=VALUE` overrides (the option
    wins over the scenario's table: it replaces that key). Unknown kinds are refused here."""
    from afsmc.errors import UserError

    out = []
    for text in faults:
        kind, eq, value = text.partition("=")
        kind = kind.strip()
        if not eq or not value.strip():
            raise UserError(f"--fault {text!r}: expected KIND=VALUE, e.g. loss=0.02 "
                            f"(kinds: {', '.join(KEYS)})")
        if kind not in KEYS:
            raise UserError(f"--fault {text!r}: unknown kind {kind!r} (allowed: {', '.join(KEYS)})")
        out.append(f"faults.{kind}={value.strip()}")
    if seed is not None:
        out.append(f"faults.seed={seed}")
    return out
