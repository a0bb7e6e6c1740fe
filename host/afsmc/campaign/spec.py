"""Campaign specs: TOML, validated on load; every run's scenario is built and validated
before the campaign starts.

    base = "paper-known"            # a bundled scenario name or a path (relative to the spec)
    runs = 1000                     # random samples (per grid point)
    seed = 2008
    controllers = ["afsmc", "smc", "float", "fixed"]   # laws x implementations
    metrics = ["rms_error_m", "max_error_late_m"]       # default: all
    [set]                           # fixed overrides of the base, for every run
    "sim.duration_s" = 20.0
    [vary]
    "plant.mass_kg" = { dist = "uniform", low = 0.7, high = 1.3, relative = true }
    "controller.gamma" = { grid = [0.0, 50.0, 150.0] }

A run is a sample of the random keys and a point of the grid: runs x (product of the grids)
runs, every grid point paired with the same `runs` samples. Sample s draws its values from
its own generator, seeded by (seed, s), so a run's values do not depend on how many runs the
campaign has. Its `seed` (derived the same way) also seeds the base scenario's noise
(`sensor.seed`, a noise component's `seed`) unless those are varied."""

from __future__ import annotations

import copy
import hashlib
import itertools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from afsmc.errors import ScenarioError, UserError
from afsmc.scenario import (
    Scenario,
    _read,
    get_key,
    key_parts,
    parse_scenario,
    set_key,
)

TOP_KEYS = {"name", "description", "base", "runs", "seed", "controllers", "metrics", "vary", "set"}
IMPLS = ("float", "fixed")
LAWS = ("afsmc", "smc", "pid")
DISTS = {
    "uniform": ({"low", "high"}, {"relative"}),
    "normal": ({"mean", "std", "clip"}, {"relative"}),
    "loguniform": ({"low", "high"}, {"relative"}),
    "choice": ({"values"}, set()),
}
METRICS = ("rms_error_m", "max_error_m", "max_error_late_m", "rms_u_N", "max_abs_u_N",
           "u_total_variation_N_per_s", "rms_dhat_error_N", "rms_d_N", "remark1_entry_s",
           "remark1_exits")
MAX_RUNS = 10_000_000


class SpecError(UserError):
    """A spec that does not validate: one line naming the spec, the key and the problem."""


@dataclass(frozen=True)
class Vary:
    key: str
    dist: str                  # uniform | normal | loguniform | choice | grid
    params: Mapping[str, Any]
    relative: bool = False

    def ends(self, base_value: Any) -> list[tuple[str, Any]]:
        """The values that bound this key's range (each is validated against the base)."""
        p = self.params
        if self.dist in ("uniform", "loguniform"):
            out = [("low", p["low"]), ("high", p["high"])]
        elif self.dist == "normal":
            out = [("clip[0]", p["clip"][0]), ("clip[1]", p["clip"][1])]
        else:
            vals = p["values"] if self.dist == "choice" else p["grid"]
            out = [(f"{'values' if self.dist == 'choice' else 'grid'}[{i}]", v)
                   for i, v in enumerate(vals)]
        return [(name, self.apply(v, base_value)) for name, v in out]

    def apply(self, x: Any, base_value: Any) -> Any:
        return x * base_value if self.relative else x

    def draw(self, rng: np.random.Generator) -> Any:
        p = self.params
        if self.dist == "uniform":
            return float(rng.uniform(p["low"], p["high"]))
        if self.dist == "loguniform":
            return float(math.exp(rng.uniform(math.log(p["low"]), math.log(p["high"]))))
        if self.dist == "normal":
            return float(min(max(rng.normal(p["mean"], p["std"]), p["clip"][0]), p["clip"][1]))
        if self.dist == "choice":
            return p["values"][int(rng.integers(len(p["values"])))]
        raise AssertionError(self.dist)


@dataclass(frozen=True)
class Run:
    """One run of the campaign: its index, its sample and grid point, its values."""

    index: int
    sample: int
    grid: int
    seed: int
    values: Mapping[str, Any]


@dataclass
class CampaignSpec:
    name: str
    source: str
    text: str
    base: str
    base_data: dict[str, Any]
    runs: int
    seed: int
    impls: tuple[str, ...]
    laws: tuple[str, ...]
    metrics: tuple[str, ...]
    vary: tuple[Vary, ...]
    seed_keys: tuple[str, ...] = field(default=())
    sets: tuple[tuple[str, Any], ...] = field(default=())   # [set], already in base_data
    description: str = ""

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()

    @property
    def random(self) -> tuple[Vary, ...]:
        return tuple(v for v in self.vary if v.dist != "grid")

    @property
    def grids(self) -> tuple[Vary, ...]:
        return tuple(v for v in self.vary if v.dist == "grid")

    @property
    def grid_points(self) -> list[tuple[Any, ...]]:
        return list(itertools.product(*(g.params["grid"] for g in self.grids)))

    @property
    def total_runs(self) -> int:
        return self.runs * len(self.grid_points)

    @property
    def combos(self) -> list[tuple[str, str]]:
        """(law, implementation) pairs: the PID is a float64 baseline only."""
        return [(law, impl) for law in self.laws for impl in self.impls
                if not (law == "pid" and impl == "fixed")]

    def run(self, index: int) -> Run:
        grid, sample = divmod(index, self.runs)
        rng = np.random.default_rng([self.seed, sample])
        values: dict[str, Any] = {}
        for v in self.random:
            values[v.key] = v.apply(v.draw(rng), get_key(self.base_data, v.key))
        point = self.grid_points[grid]
        for g, x in zip(self.grids, point):
            values[g.key] = g.apply(x, get_key(self.base_data, g.key))
        seed = int(np.random.SeedSequence([self.seed, sample]).generate_state(1, np.uint32)[0])
        return Run(index, sample, grid, seed, values)

    def data_for(self, run: Run, law: str) -> dict[str, Any]:
        data = _copy_data(self.base_data)
        for key in self.seed_keys:
            set_key(data, key, run.seed)
        for key, value in run.values.items():
            set_key(data, key, value)
        data.setdefault("controller", {})["law"] = law
        return data

    def scenario(self, run: Run, law: str) -> Scenario:
        return parse_scenario(self.data_for(run, law), f"{self.name} run {run.index} ({law})")

    def sim_command(self, run: Run, law: str, impl: str) -> str:
        """The `afsmc sim` command line that reproduces this run alone."""
        import shlex

        sets = [f"{k}={_toml_literal(v)}" for k, v in self.sets if k not in run.values]
        sets += [f"{k}={_toml_literal(v)}" for k, v in run.values.items()]
        sets += [f"{k}={run.seed}" for k in self.seed_keys if k not in run.values]
        sets.append(f"controller.law={law}")
        words = ["afsmc", "sim", self.base] + [w for s in sets for w in ("--set", s)]
        words += ["--controller", impl]
        return " ".join(shlex.quote(w) for w in words)


_IMMUTABLE = (str, int, float, bool, type(None))


def _copy_data(x: Any) -> Any:
    """copy.deepcopy of TOML data (dicts, lists, scalars), several times faster: a campaign
    copies its base once per run and controller. Anything else goes to deepcopy."""
    if isinstance(x, dict):
        return {k: _copy_data(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_copy_data(v) for v in x]
    if isinstance(x, _IMMUTABLE):
        return x
    return copy.deepcopy(x)


def _toml_literal(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return str(v)


def bundled_names() -> list[str]:
    root = resources.files("afsmc") / "campaigns"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _read_spec(name_or_path: str) -> tuple[str, str, Path | None]:
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists() or "/" in name_or_path:
        try:
            return str(path), path.read_text(encoding="utf-8"), path.resolve().parent
        except OSError as exc:
            raise UserError(f"{path}: cannot read campaign spec: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise UserError(f"{path}: not a UTF-8 text file (byte {exc.start})") from None
    res = resources.files("afsmc") / "campaigns" / f"{name_or_path}.toml"
    if not res.is_file():
        raise UserError(f"unknown campaign {name_or_path!r}: not a file, and not a bundled "
                        f"name ({', '.join(bundled_names())})")
    return f"{name_or_path} (bundled)", res.read_text(encoding="utf-8"), None


def _flatten_vary(fail, table: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """[vary] with quoted dotted keys ("plant.mass_kg" = {...}) or TOML's nested tables
    (plant.mass_kg = {...}): a table with `dist` or `grid` is one key's distribution."""
    out: list[tuple[str, Any]] = []
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, Mapping) and ("dist" in v or "grid" in v):
            out.append((key, v))
        elif isinstance(v, Mapping):
            out.extend(_flatten_vary(fail, v, key))
        else:
            raise fail(f"vary.{key}", "expected a table with dist = ... or grid = [...], got "
                       f"{type(v).__name__} {v!r}")
    return out


def _flatten_set(table: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, Mapping):
            out.extend(_flatten_set(v, key))
        else:
            out.append((key, v))
    return out


def _number(fail, key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise fail(key, f"expected a finite number, got {v!r}")
    return float(v)


def _parse_vary(fail, key: str, t: Mapping[str, Any]) -> Vary:
    where = f"vary.{key}"
    try:
        key_parts(key)
    except ValueError:
        raise fail(where, "not a scenario key (dotted names, [index] into lists)") from None
    if "grid" in t:
        extra = set(t) - {"grid", "relative"}
        if extra:
            raise fail(f"{where}.{sorted(extra)[0]}", "unknown key (a grid takes grid and relative)")
        grid = t["grid"]
        if not isinstance(grid, list):
            raise fail(f"{where}.grid", f"expected a list of values, got {grid!r}")
        if not grid:
            raise fail(f"{where}.grid", "empty grid: give at least one value")
        return Vary(key, "grid", {"grid": list(grid)}, bool(t.get("relative", False)))
    dist = t["dist"]
    if dist not in DISTS:
        raise fail(f"{where}.dist", f"unknown distribution {dist!r} (allowed: "
                   f"{', '.join(DISTS)}, or grid = [...])")
    required, optional = DISTS[dist]
    for k in t:
        if k != "dist" and k not in required | optional:
            raise fail(f"{where}.{k}", f"unknown key for {dist} (allowed: "
                       f"{', '.join(sorted(required | optional))})")
    for k in sorted(required):
        if k not in t:
            raise fail(f"{where}.{k}", f"missing required key for {dist}")
    relative = t.get("relative", False)
    if not isinstance(relative, bool):
        raise fail(f"{where}.relative", f"expected true or false, got {relative!r}")
    p: dict[str, Any] = {}
    if dist in ("uniform", "loguniform"):
        lo, hi = _number(fail, f"{where}.low", t["low"]), _number(fail, f"{where}.high", t["high"])
        if not lo < hi:
            raise fail(where, f"impossible {dist}: low = {lo:g} must be < high = {hi:g}")
        if dist == "loguniform" and lo <= 0:
            raise fail(f"{where}.low", f"impossible loguniform: low must be > 0, got {lo:g}")
        p = {"low": lo, "high": hi}
    elif dist == "normal":
        mean, std = _number(fail, f"{where}.mean", t["mean"]), _number(fail, f"{where}.std", t["std"])
        if not std > 0:
            raise fail(f"{where}.std", f"impossible normal: std must be > 0, got {std:g}")
        clip = t["clip"]
        if not (isinstance(clip, list) and len(clip) == 2):
            raise fail(f"{where}.clip", f"expected [low, high], got {clip!r}")
        lo, hi = (_number(fail, f"{where}.clip[{i}]", c) for i, c in enumerate(clip))
        if not lo < hi:
            raise fail(f"{where}.clip", f"impossible clip: {lo:g} must be < {hi:g}")
        if not lo <= mean <= hi:
            raise fail(f"{where}.mean", f"the mean {mean:g} lies outside the clip [{lo:g}, {hi:g}]")
        p = {"mean": mean, "std": std, "clip": [lo, hi]}
    else:
        values = t["values"]
        if not isinstance(values, list) or not values:
            raise fail(f"{where}.values", "impossible choice: give a non-empty list of values")
        p = {"values": list(values)}
    return Vary(key, dist, p, relative)


def _seed_keys(data: Mapping[str, Any]) -> list[str]:
    keys = []
    if isinstance(data.get("sensor"), Mapping) and "seed" in data["sensor"]:
        keys.append("sensor.seed")
    comps = data.get("disturbance", {}).get("components", []) if isinstance(
        data.get("disturbance"), Mapping) else []
    for i, c in enumerate(comps if isinstance(comps, list) else []):
        if isinstance(c, Mapping) and "seed" in c:
            keys.append(f"disturbance.components[{i}].seed")
    return keys


def load_spec(name_or_path: str, runs: int | None = None) -> CampaignSpec:
    """Reads, validates and checks a spec (and the scenario of every run): any problem is
    one SpecError naming the spec and the key."""
    source, text, folder = _read_spec(name_or_path)

    def fail(key: str, problem: str) -> SpecError:
        return SpecError(f"{source}: {key}: {problem}")

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{source}: not valid TOML: {' '.join(str(exc).split())}") from None
    for k in data:
        if k not in TOP_KEYS:
            raise fail(k, f"unknown key (allowed: {', '.join(sorted(TOP_KEYS))})")
    for k in ("base", "runs", "seed"):
        if k not in data:
            raise fail(k, "missing required key")
    base = data["base"]
    if not isinstance(base, str) or not base:
        raise fail("base", f"expected a scenario name or path, got {base!r}")
    if folder is not None and (base.endswith(".toml") or "/" in base) and not Path(base).is_absolute():
        base = str(folder / base)
    n_runs = data["runs"] if runs is None else runs
    if isinstance(n_runs, bool) or not isinstance(n_runs, int) or not 1 <= n_runs <= MAX_RUNS:
        raise fail("runs" if runs is None else "--runs", f"must be an integer 1..{MAX_RUNS}, got {n_runs!r}")
    seed = data["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 63:
        raise fail("seed", f"must be an integer 0..2^63-1, got {seed!r}")
    ctl = data.get("controllers", ["float"])
    if not isinstance(ctl, list) or not ctl or not all(isinstance(c, str) for c in ctl):
        raise fail("controllers", f"expected a non-empty list of names, got {ctl!r}")
    for c in ctl:
        if c not in IMPLS + LAWS:
            raise fail("controllers", f"unknown controller {c!r} (allowed: "
                       f"{', '.join(IMPLS + LAWS)})")
    metrics = data.get("metrics", list(METRICS))
    if not isinstance(metrics, list) or not metrics:
        raise fail("metrics", f"expected a non-empty list of metric names, got {metrics!r}")
    for m in metrics:
        if m not in METRICS:
            raise fail("metrics", f"unknown metric {m!r} (allowed: {', '.join(METRICS)})")
    vary_t = data.get("vary", {})
    if not isinstance(vary_t, Mapping):
        raise fail("vary", "expected a table")
    vary = tuple(_parse_vary(fail, k, t) for k, t in _flatten_vary(fail, vary_t))
    try:
        _src, base_text = _read(base)
        base_data = tomllib.loads(base_text)
    except tomllib.TOMLDecodeError as exc:
        raise fail("base", f"{base}: not valid TOML: {' '.join(str(exc).split())}") from None
    except UserError as exc:
        raise fail("base", str(exc)) from None
    base_sets: list[tuple[str, Any]] = []
    fixed = data.get("set", {})
    if not isinstance(fixed, Mapping):
        raise fail("set", "expected a table of scenario keys and values")
    for k, v in _flatten_set(fixed):
        try:
            set_key(base_data, k, v)
            parse_scenario(copy.deepcopy(base_data), base)
        except ScenarioError as exc:
            raise fail(f"set.{k}", f"gives an invalid scenario: {exc.key}: {exc.problem}") from None
        except UserError as exc:
            raise fail(f"set.{k}", str(exc)) from None
        base_sets.append((k, v))
    impls = tuple(c for c in ctl if c in IMPLS) or ("float",)
    laws = tuple(c for c in ctl if c in LAWS)
    if not laws:
        laws = (str(base_data.get("controller", {}).get("law", "afsmc")),)
    spec = CampaignSpec(name=str(data.get("name", Path(source.split(" ")[0]).stem)),
                        source=source, text=text, base=base, base_data=base_data,
                        runs=n_runs, seed=seed, impls=impls, laws=laws,
                        metrics=tuple(metrics), vary=vary, sets=tuple(base_sets),
                        description=str(data.get("description", "")))
    if not spec.combos:
        raise fail("controllers", "the PID law runs in float only: add \"float\"")
    spec.seed_keys = tuple(k for k in _seed_keys(base_data) if k not in {v.key for v in vary})
    _check(spec, fail)
    return spec


def _check(spec: CampaignSpec, fail) -> None:
    """Valid by construction, or refused here: each key's range ends against the base, then
    every run's scenario with every law (so no run of the campaign is refused later for
    its scenario; a configuration the firmware refuses is that run's error row)."""
    for v in spec.vary:
        try:
            base_value = get_key(spec.base_data, v.key)
        except KeyError:
            base_value = None
        if v.relative and (isinstance(base_value, bool) or not isinstance(base_value, (int, float))):
            raise fail(f"vary.{v.key}", "relative = true needs a number in the base scenario"
                       + (", and it has none" if base_value is None else f", got {base_value!r}"))
        for name, value in v.ends(base_value):
            data = copy.deepcopy(spec.base_data)
            try:
                set_key(data, v.key, value)
                parse_scenario(data, spec.base)
            except ScenarioError as exc:
                raise fail(f"vary.{v.key}", f"{name} = {value!r} gives an invalid scenario: "
                           f"{exc.key}: {exc.problem}") from None
            except UserError as exc:
                raise fail(f"vary.{v.key}", str(exc)) from None
    for i in range(spec.total_runs):
        run = spec.run(i)
        for law in spec.laws:
            try:
                spec.scenario(run, law)
            except ScenarioError as exc:
                vals = ", ".join(f"{k} = {x!r}" for k, x in run.values.items())
                raise fail(f"vary (run {i}: {vals})", f"gives an invalid scenario: {exc.key}: "
                           f"{exc.problem}") from None
