"""The board's parameter table, read from the firmware itself (`thruster-board --list-params`,
generated from firmware/board/board.c), and the mapping from the core's raw parameters
(afsmc.firmware.convert.RawParams, the ONE SI->raw conversion) to board parameter names."""

from __future__ import annotations

import functools
import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

from afsmc.errors import UserError
from afsmc.firmware.convert import RawParams


@dataclass(frozen=True, slots=True)
class ParamInfo:
    index: int
    name: str
    unit: str
    min: int
    max: int
    default: int
    scale_mult: int
    scale_div: int
    exp2: int

    def to_si(self, raw: int) -> float:
        """SI value of a raw word: raw * div / (mult * 2^exp2)."""
        return raw * self.scale_div / (self.scale_mult * 2.0 ** self.exp2)


@functools.lru_cache(maxsize=4)
def load_param_table(binary: str | Path) -> tuple[ParamInfo, ...]:
    try:
        out = subprocess.run([str(binary), "--list-params"], check=True, capture_output=True,
                             text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        raise UserError(f"cannot read the parameter table from {binary}: {exc}") from exc
    return tuple(ParamInfo(**row) for row in json.loads(out))


def by_name(table: tuple[ParamInfo, ...]) -> dict[str, ParamInfo]:
    return {p.name: p for p in table}


def board_params_from_raw(raw: RawParams) -> dict[str, int]:
    """The controller section of the board's table (CTL_*) from the core's raw parameters."""
    out = {
        "CTL_MASS_HAT": raw.mass_hat_q16,
        "CTL_DRAG_HAT": raw.drag_hat_q36,
        "CTL_MU": raw.mu_q16,
        "CTL_DRAG_BND": raw.drag_bound_q36,
        "CTL_DELTA": raw.delta_uN,
        "CTL_LAMBDA": raw.lambda_q24,
        "CTL_ETA": raw.eta_q4,
        "CTL_PHI": raw.phi_q4,
        "CTL_GAMMA": raw.gamma_q16,
        "CTL_PERIOD": raw.period_us,
    }
    for i, c in enumerate(raw.centres_q4):
        out[f"CTL_CENTRE_{i}"] = c
    out["CTL_THR_LIM"] = raw.thrust_limit_uN
    out["CTL_SMOOTHING"] = raw.smoothing
    return out
