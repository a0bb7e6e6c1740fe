"""Results that last: one Parquet part per task (part-NNNNN.parquet), campaign.json beside
them. A part is written whole (to a temporary name, then renamed), so a part that exists is
complete and --resume can skip its task."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from afsmc.campaign.spec import CampaignSpec

PART = "part-{:05d}.parquet"
INT_METRICS = {"remark1_exits"}


def schema(spec: CampaignSpec) -> pa.Schema:
    fields = [pa.field("run", pa.int64()), pa.field("sample", pa.int64()),
              pa.field("grid", pa.int64()), pa.field("seed", pa.int64()),
              pa.field("law", pa.string()), pa.field("controller", pa.string())]
    for v in spec.vary:
        vals = v.params.get("values", v.params.get("grid", [0.0]))
        if all(isinstance(x, str) for x in vals):
            t = pa.string()
        elif all(isinstance(x, bool) for x in vals):
            t = pa.bool_()
        else:
            t = pa.float64()
        fields.append(pa.field(v.key, t))
    for m in spec.metrics:
        fields.append(pa.field(m, pa.int64() if m in INT_METRICS else pa.float64()))
    fields += [pa.field("u_sha256", pa.string()), pa.field("duration_s", pa.float64()),
               pa.field("batch_size", pa.int64()), pa.field("engine", pa.string()),
               pa.field("error", pa.string())]
    return pa.schema(fields)


def write_part(out: Path, task: int, rows: list[dict[str, Any]], spec: CampaignSpec) -> Path:
    sch = schema(spec)
    cols = {f.name: [r.get(f.name) for r in rows] for f in sch}
    for f in sch:
        if pa.types.is_floating(f.type):
            cols[f.name] = [None if x is None else float(x) for x in cols[f.name]]
    table = pa.table(cols, schema=sch)
    path = out / PART.format(task)
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


def done_tasks(out: Path) -> set[int]:
    return {int(p.name[5:10]) for p in out.glob("part-*.parquet")}


def read_all(out: Path) -> pa.Table:
    parts = sorted(out.glob("part-*.parquet"))
    if not parts:
        raise FileNotFoundError(f"{out}: no Parquet parts")
    return pa.concat_tables([pq.read_table(p) for p in parts]).sort_by(
        [("run", "ascending"), ("law", "ascending"), ("controller", "ascending")])


def write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=False) + "\n")
    os.replace(tmp, path)
