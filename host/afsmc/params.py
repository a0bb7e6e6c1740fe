"""The board's parameter table on the host: build/generated/parameters.json, which the build
generates from protocol/parameters.toml (the one source; tools/gen_params.py). Names, indices,
SI units, scales and ranges come from there, for every link; the conversion from SI
(afsmc.firmware.convert) takes its scales from here."""

from __future__ import annotations

import functools
import json
import re
from dataclasses import dataclass
from fractions import Fraction

from afsmc import paths
from afsmc.errors import UserError

_FIELD = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)(?:\[([0-9]+)\])?")


@dataclass(frozen=True, slots=True)
class ParamInfo:
    index: int
    name: str
    group: str
    unit: str
    format: str
    min: int
    max: int
    default: int
    scale_mult: int
    scale_div: int
    exp2: int
    scale: float                 # raw = SI * scale (the double the host multiplies by)
    core: str | None             # afsmc_params_t / RawParams field, e.g. "centres_q4[3]"
    si: str | None               # the scenario's ControllerParams field, e.g. "centers[3]"
    host_role: str | None        # what the host uses it for, e.g. "telemetry_divider"
    description: str

    @property
    def exact_scale(self) -> Fraction:
        return Fraction(self.scale_mult, self.scale_div) * Fraction(2) ** self.exp2

    def to_si(self, raw: int) -> float:
        """SI value of a raw word: raw * div / (mult * 2^exp2)."""
        return raw * self.scale_div / (self.scale_mult * 2.0 ** self.exp2)

    def in_range(self, raw: int) -> bool:
        return self.min <= raw <= self.max


def split_field(field: str) -> tuple[str, int | None]:
    """'centres_q4[3]' -> ('centres_q4', 3); 'gamma_q16' -> ('gamma_q16', None)."""
    m = _FIELD.fullmatch(field)
    if m is None:
        raise ValueError(f"not a field: {field!r}")
    return m.group(1), None if m.group(2) is None else int(m.group(2))


@functools.cache
def _load(path: str) -> tuple[ParamInfo, ...]:
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
        return tuple(ParamInfo(**row) for row in doc["params"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"cannot read the parameter table {path}: {exc}") from exc


def table() -> tuple[ParamInfo, ...]:
    """Every parameter, in index order."""
    return _load(str(paths.require(paths.PARAM_TABLE, "generated")))


def by_name() -> dict[str, ParamInfo]:
    return {p.name: p for p in table()}


def by_host_role(role: str) -> ParamInfo:
    """The parameter the table marks with that host_role (the host never names one itself)."""
    for p in table():
        if p.host_role == role:
            return p
    raise UserError(f"the parameter table has no parameter with host_role {role!r} "
                    f"(protocol/parameters.toml)")


def by_core_field() -> dict[str, ParamInfo]:
    return {p.core: p for p in table() if p.core is not None}


def board_params_from_raw(raw) -> dict[str, int]:
    """The board's words (by parameter name) of the core's raw parameters (a RawParams):
    every parameter with a core field."""
    out: dict[str, int] = {}
    for p in table():
        if p.core is None:
            continue
        field, i = split_field(p.core)
        v = getattr(raw, field)
        out[p.name] = int(v if i is None else v[i])
    return out
