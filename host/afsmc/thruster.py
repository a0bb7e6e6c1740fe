"""The vertical thrusters as the host emulates them, and the float64 reference of the board's
inverse thrust map.

A thruster turns the ESC command (pulse width, us) into force through its curve and its
dynamics. The curve of ONE thruster is piecewise linear through (us, N) points on each side of
a dead band: zero between the reverse edge and the forward edge, the forward points above
(increasing), the reverse points below (thrust magnitudes increasing as the width falls).
The default is a Blue Robotics T200 at 16 V: about 51.5 N (5.25 kgf) forward at 1900 us and
40.2 N (4.1 kgf) reverse at 1100 us, dead band 1464-1532 us, with thrust = max x^1.6 of the
width's fraction x of its side's range (a third of the maximum at half command, as the
maker's published curve): a model of that curve's shape, stated as one.

Dynamics of the delivered force F against the curve's thrust T(us) (all `count` thrusters
alike, the heave force is count F):
    ideal:        F = T(us)
    first-order:  F' = (T(us) - F) / tau
    yoerger:      rotor speed w' = alpha (T(us) / c - w|w|),  F = c w|w|  (Yoerger 1990, with
                  the command scaled so the steady state is the curve)
`curve_error` scales the TRUE curve against the one the board inverts (1.0: the datasheet
thruster). The state is integrated with the plant, in the same RK4 (VehicleWithThrusters)."""

from __future__ import annotations

from dataclasses import dataclass, field

from afsmc.plant import HeavePlant

NEUTRAL_US = 1500
US_MIN, US_MAX = 1100, 1900

T200_US_FWD = (1532, 1600, 1680, 1760, 1840, 1900)
T200_N_FWD = (0.0, 3.455, 11.991, 23.941, 38.738, 51.5)
T200_US_REV = (1464, 1400, 1320, 1240, 1160, 1100)
T200_N_REV = (0.0, 2.491, 9.117, 18.487, 30.134, 40.2)


class CurveError(ValueError):
    """A thrust curve that is not a curve the board could invert."""


@dataclass(frozen=True)
class ThrustCurve:
    """One thruster's curve; checked on construction (the firmware's thr_configure rules)."""

    us_fwd: tuple[int, ...] = T200_US_FWD
    n_fwd: tuple[float, ...] = T200_N_FWD
    us_rev: tuple[int, ...] = T200_US_REV
    n_rev: tuple[float, ...] = T200_N_REV

    def __post_init__(self) -> None:
        for side, us, n, sign in (("forward", self.us_fwd, self.n_fwd, 1),
                                  ("reverse", self.us_rev, self.n_rev, -1)):
            if len(us) != len(n) or len(us) < 2:
                raise CurveError(f"{side} curve: {len(us)} widths and {len(n)} thrusts "
                                 "(need the same number, at least 2)")
            for i, w in enumerate(us):
                if not US_MIN <= w <= US_MAX:
                    raise CurveError(f"{side} curve point {i}: {w} us outside {US_MIN}..{US_MAX}")
            if sign * (us[0] - NEUTRAL_US) <= 0:
                raise CurveError(f"{side} curve starts at {us[0]} us, on the wrong side of "
                                 f"neutral {NEUTRAL_US} (it is the dead band's edge)")
            for i in range(1, len(us)):
                if sign * (us[i] - us[i - 1]) <= 0:
                    raise CurveError(f"{side} curve point {i}: widths must move away from "
                                     f"neutral strictly ({us[i - 1]} then {us[i]} us)")
                if n[i] - n[i - 1] < 0.1 - 1e-12:
                    raise CurveError(f"{side} curve point {i}: thrust must increase by at least "
                                     f"0.1 N ({n[i - 1]} then {n[i]} N): not monotonic")
            if n[0] < 0:
                raise CurveError(f"{side} curve point 0: thrust {n[0]} N is negative")

    def thrust(self, us: float) -> float:
        """Thrust (N, positive = forward = down) at a width, piecewise linear; flat beyond."""
        if self.us_rev[0] <= us <= self.us_fwd[0]:
            return 0.0
        if us > self.us_fwd[0]:
            return _interp(us, self.us_fwd, self.n_fwd)
        return -_interp(-us, tuple(-w for w in self.us_rev), self.n_rev)


def _interp(x: float, xs: tuple, ys: tuple) -> float:
    if x >= xs[-1]:
        return float(ys[-1])
    for i in range(len(xs) - 1):
        if x <= xs[i + 1]:
            return ys[i] + (x - xs[i]) * (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])
    return float(ys[-1])


def inverse_us(curve: ThrustCurve, force_N: float, count: int, f_min_N: float = 0.0) -> float:
    """The float64 reference of the board's inverse map: the width (not rounded) at which
    `count` thrusters on `curve` give force_N in total. 1500 for |F| < f_min or F = 0, the
    dead band's edge for a force at or below the first point's, the end beyond the last."""
    if force_N == 0.0 or abs(force_N) < f_min_N:
        return float(NEUTRAL_US)
    per = abs(force_N) / count
    us, n = (curve.us_fwd, curve.n_fwd) if force_N > 0 else (curve.us_rev, curve.n_rev)
    if per <= n[0]:
        return float(us[0])
    if per >= n[-1]:
        return float(us[-1])
    for i in range(len(n) - 1):
        if per <= n[i + 1]:
            return us[i] + (per - n[i]) * (us[i + 1] - us[i]) / (n[i + 1] - n[i])
    return float(us[-1])


KINDS = ("ideal", "first-order", "yoerger")


@dataclass
class Thruster:
    """`count` identical thrusters sharing the heave force; `state` is F (first-order) or w
    (yoerger) of one thruster."""

    kind: str = "first-order"
    count: int = 2
    tau_s: float = 0.1
    yoerger_alpha: float = 0.0159     # 1/rad: a 0.1 s time constant near full thrust
    yoerger_c: float = 5.2e-4          # N s^2/rad^2: 51.5 N at 314 rad/s (3000 rpm)
    curve: ThrustCurve = field(default_factory=ThrustCurve)
    curve_error: float = 1.0
    state: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"thruster kind {self.kind!r}: one of {', '.join(KINDS)}")
        if not 1 <= self.count <= 8:
            raise ValueError(f"thruster count {self.count}: 1..8")
        if self.kind == "first-order" and not self.tau_s > 0:
            raise ValueError(f"thruster tau_s {self.tau_s}: must be > 0")
        if self.kind == "yoerger" and not (self.yoerger_alpha > 0 and self.yoerger_c > 0):
            raise ValueError("yoerger_alpha and yoerger_c must be > 0")
        if not 0.5 <= self.curve_error <= 1.5:
            raise ValueError(f"thruster curve_error {self.curve_error}: 0.5..1.5")

    def target(self, esc_us: float) -> float:
        """One thruster's steady thrust at this command (the true curve)."""
        return self.curve_error * self.curve.thrust(esc_us)

    def force(self, state: float, esc_us: float) -> float:
        """Total heave force (N) delivered now."""
        if self.kind == "ideal":
            per = self.target(esc_us)
        elif self.kind == "first-order":
            per = state
        else:
            per = self.yoerger_c * state * abs(state)
        return self.count * per

    def derivative(self, state: float, esc_us: float) -> float:
        if self.kind == "ideal":
            return 0.0
        if self.kind == "first-order":
            return (self.target(esc_us) - state) / self.tau_s
        return self.yoerger_alpha * (self.target(esc_us) / self.yoerger_c - state * abs(state))


@dataclass
class VehicleWithThrusters:
    """The heave plant and the thrusters' state in one RK4 step: (z, v, x)' =
    (v, (F(x, us) - c v|v| - d(t)) / m, x'(x, us)), the command held over the step."""

    plant: HeavePlant
    thruster: Thruster

    def step(self, esc_us: float, h: float) -> float:
        p, th = self.plant, self.thruster

        def f(t: float, s: tuple[float, float, float]) -> tuple[float, float, float]:
            _z, v, x = s
            return v, p.acceleration(t, v, th.force(x, esc_us)), th.derivative(x, esc_us)

        t = p.t_s
        s0 = (p.z_m, p.v_m_s, th.state)
        k1 = f(t, s0)
        k2 = f(t + 0.5 * h, tuple(a + 0.5 * h * b for a, b in zip(s0, k1)))
        k3 = f(t + 0.5 * h, tuple(a + 0.5 * h * b for a, b in zip(s0, k2)))
        k4 = f(t + h, tuple(a + h * b for a, b in zip(s0, k3)))
        z, v, x = (a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(s0, k1, k2, k3, k4))
        p.z_m, p.v_m_s, th.state = z, v, x
        p.steps += 1
        p.t_s = p.steps * h
        return th.force(x, esc_us)


def board_curve_words(curve: ThrustCurve) -> dict[str, tuple[int, ...]]:
    """The curve as the board's parameter words: widths in us, thrusts in mN per thruster."""
    return {"us_fwd": tuple(curve.us_fwd), "thrust_fwd_mN": tuple(round(n * 1000) for n in curve.n_fwd),
            "us_rev": tuple(curve.us_rev), "thrust_rev_mN": tuple(round(n * 1000) for n in curve.n_rev)}
