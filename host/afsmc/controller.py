"""What every controller in the loop looks like to the simulation: the float64 reference, the
fixed-point firmware loaded in process, and the firmware on the far side of a link (SIL).

Data flows one way: the plant's state and the trajectory go in as a ControlInput, a
ControlOutput comes back, and the loop records both in the trace. A controller never sees
the plant or the disturbance."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True, slots=True)
class ControlInput:
    """One control sample, SI units, depth positive down."""

    t_s: float
    z_m: float
    z_dot_m_s: float
    z_d_m: float
    z_d_dot_m_s: float
    z_d_ddot_m_s2: float


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """What a controller answers. `u_raw` is the firmware's raw thrust word (None for the
    float reference); the SHA-256 over the sequence of raw words proves two runs identical."""

    u_N: float
    s_m_s: float
    d_hat_N: float
    K_N: float
    u_raw: int | None = None


class Controller(Protocol):
    """A depth controller stepped at the control rate."""

    name: str

    def step(self, inp: ControlInput) -> ControlOutput: ...

    def close(self) -> None: ...
