"""report.html: one self-contained page (figures embedded as base64 PNG) that a person reads.

Sections: the headline (AFSMC against SMC), the distribution of each metric per controller,
AFSMC against SMC paired on the same samples, the sensitivity of each metric to each varied
key (Spearman rank correlation, partial dependence of the strongest pairs), fixed point
against float per run, the failed runs and the worst ten, each with the `afsmc sim` command
line that reproduces it. A small script marks, on load, how many figures the browser decoded
(body data-images / data-images-rendered), which the headless-browser test reads."""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from afsmc.campaign import store
from afsmc.campaign.spec import CampaignSpec

HEADLINE_METRIC = "max_error_late_m"
PAIR_METRICS = ("max_error_late_m", "rms_error_m")

_CHECK_SCRIPT = """<script>
window.addEventListener('load', function () {
  var imgs = document.querySelectorAll('img'), ok = 0;
  imgs.forEach(function (i) {
    i.setAttribute('data-natural-width', String(i.naturalWidth));
    if (i.complete && i.naturalWidth > 0) { ok += 1; }
  });
  document.body.setAttribute('data-images', String(imgs.length));
  document.body.setAttribute('data-images-rendered', String(ok));
});
</script>"""


def rankdata(x: np.ndarray) -> np.ndarray:
    """Ranks from 0, ties given their average rank."""
    _, inv, counts = np.unique(x, return_inverse=True, return_counts=True)
    start = np.cumsum(counts) - counts
    return (start + (counts - 1) / 2.0)[inv]


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation (NaN when either is constant or fewer than 3 pairs)."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 3:
        return float("nan")
    rx, ry = rankdata(x), rankdata(y)
    rx -= rx.mean()
    ry -= ry.mean()
    den = math.sqrt(float((rx * rx).sum() * (ry * ry).sum()))
    return float((rx * ry).sum() / den) if den > 0 else float("nan")


def _png(fig) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _img(b64: str, alt: str) -> str:
    return f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{b64}"><figcaption>{html.escape(alt)}</figcaption></figure>'


class Results:
    """A campaign's rows as numpy columns, with each row's controller label (law-impl)."""

    def __init__(self, out: Path) -> None:
        t = store.read_all(out)
        self.cols: dict[str, np.ndarray] = {}
        for name in t.column_names:
            vals = t.column(name).to_pylist()
            if name in ("law", "controller", "u_sha256", "error", "engine"):
                self.cols[name] = np.array(vals, dtype=object)
            else:
                self.cols[name] = np.array([np.nan if v is None else v for v in vals], dtype=float)
        self.label = np.array([f"{a}-{b}" for a, b in zip(self.cols["law"], self.cols["controller"])],
                              dtype=object)
        self.ok = np.array([e is None for e in self.cols["error"]])

    def labels(self) -> list[str]:
        return sorted(set(self.label.tolist()))

    def by_run(self, label: str, metric: str) -> dict[int, float]:
        sel = (self.label == label) & self.ok
        return dict(zip(self.cols["run"][sel].astype(int).tolist(), self.cols[metric][sel].tolist()))


def paired(data: Results, impl: str, metric: str) -> dict[str, Any] | None:
    """AFSMC against SMC on the same runs: ratio afsmc / smc per run, win rate (AFSMC
    strictly smaller), median ratio."""
    a, s = data.by_run(f"afsmc-{impl}", metric), data.by_run(f"smc-{impl}", metric)
    runs = sorted(set(a) & set(s))
    if not runs:
        return None
    av = np.array([a[r] for r in runs])
    sv = np.array([s[r] for r in runs])
    ok = np.isfinite(av) & np.isfinite(sv) & (sv > 0)
    ratio = av[ok] / sv[ok]
    return {"impl": impl, "metric": metric, "pairs": int(ok.sum()),
            "afsmc_win_rate": float(np.mean(av[ok] < sv[ok])) if ok.any() else None,
            "median_ratio_afsmc_over_smc": float(np.median(ratio)) if ratio.size else None,
            "ratio": ratio}


def headline(data: Results) -> dict[str, Any]:
    out: dict[str, Any] = {"metric": HEADLINE_METRIC}
    for impl in ("float", "fixed"):
        p = paired(data, impl, HEADLINE_METRIC)
        if p is not None:
            out[impl] = {k: p[k] for k in ("pairs", "afsmc_win_rate", "median_ratio_afsmc_over_smc")}
    return out


def _short(key: str) -> str:
    return key.replace("disturbance.components", "dist")


def _fmt(x: Any) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return html.escape(str(x))


def _table(head: list[str], rows: list[list[Any]]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def write_report(out: Path, spec: CampaignSpec, meta: dict[str, Any]) -> dict[str, Any]:
    """Writes OUT/report.html; returns the headline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = Results(out)
    labels = data.labels()
    metrics = [m for m in spec.metrics if m in data.cols]
    keys = [v.key for v in spec.vary if v.key in data.cols and np.isfinite(data.cols[v.key]).any()]
    parts: list[str] = []
    head = headline(data)
    hl = []
    for impl in ("float", "fixed"):
        if impl in head:
            h = head[impl]
            hl.append(f"<li><b>{impl}</b>: AFSMC beats SMC on {HEADLINE_METRIC} in "
                      f"{_fmt(100 * h['afsmc_win_rate'] if h['afsmc_win_rate'] is not None else None)} % "
                      f"of {h['pairs']} paired runs; median ratio AFSMC/SMC "
                      f"{_fmt(h['median_ratio_afsmc_over_smc'])}</li>")
    parts.append(f"<h1>Campaign {html.escape(spec.name)}</h1>"
                 f"<p>{html.escape(spec.description)}</p>"
                 f"<p>base <code>{html.escape(spec.base)}</code>, {spec.total_runs} runs x "
                 f"{len(spec.combos)} controllers; {meta.get('rows_done')} rows done, "
                 f"{meta.get('rows_failed')} failed; wall {_fmt(meta.get('wall_s'))} s, aggregate "
                 f"real-time factor {_fmt(meta.get('aggregate_realtime_factor'))}x on "
                 f"{meta.get('workers')} workers ({html.escape(str(meta.get('scheduler')))})</p>"
                 f"<h2>Headline</h2><ul>{''.join(hl) or '<li>no AFSMC/SMC pairs</li>'}</ul>")

    # 1. distributions: one panel per metric
    parts.append("<h2>Distribution of each metric per controller</h2>")
    ncol = 3
    nrow = -(-len(metrics) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 2.8 * nrow), squeeze=False)
    for ax, m in zip(axes.flat, metrics):
        vals = [data.cols[m][(data.label == lab) & data.ok] for lab in labels]
        vals = [v[np.isfinite(v)] for v in vals]
        ax.boxplot([v if v.size else np.array([np.nan]) for v in vals], showfliers=True)
        ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
        pos = np.concatenate([v for v in vals if v.size]) if any(v.size for v in vals) else np.array([])
        if pos.size and (pos > 0).all() and pos.max() / pos.min() > 30:
            ax.set_yscale("log")
        ax.set_title(m, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(metrics):]:
        ax.set_visible(False)
    fig.tight_layout()
    parts.append(_img(_png(fig), "each metric per controller (box: quartiles, whiskers 1.5 IQR)"))
    stats = [[lab, m, float(np.nanmedian(v)) if v.size else None,
              float(np.nanpercentile(v, 95)) if v.size else None, float(np.nanmax(v)) if v.size else None]
             for m in metrics for lab in labels
             for v in [data.cols[m][(data.label == lab) & data.ok]]]
    parts.append(_table(["controller", "metric", "median", "95th percentile", "max"], stats))

    # 2. paired AFSMC vs SMC
    parts.append("<h2>AFSMC against SMC on the same samples</h2>")
    prow = []
    pairs = [(impl, [p for p in (paired(data, impl, m) for m in PAIR_METRICS if m in data.cols) if p])
             for impl in spec.impls]
    pairs = [(impl, ps) for impl, ps in pairs if ps]
    if pairs:
        width = max(len(ps) for _, ps in pairs)
        fig, axes = plt.subplots(len(pairs), width, figsize=(5 * width, 3 * len(pairs)), squeeze=False)
        for row_axes, (impl, ps) in zip(axes, pairs):
            for ax, p in zip(row_axes, ps):
                r = p["ratio"][p["ratio"] > 0]
                ax.hist(np.log10(r) if r.size else [0.0], bins=40, color="tab:blue")
                ax.axvline(0.0, color="k", lw=1)
                ax.set_xlabel(f"log10(AFSMC / SMC), {p['metric']}")
                ax.set_ylabel("runs")
                ax.set_title(f"{impl}: AFSMC wins {_fmt(100 * (p['afsmc_win_rate'] or 0))} %", fontsize=9)
                prow.append([impl, p["metric"], p["pairs"], p["afsmc_win_rate"],
                             p["median_ratio_afsmc_over_smc"]])
        fig.tight_layout()
        parts.append(_img(_png(fig), "AFSMC / SMC per run (left of 0: AFSMC better)"))
    parts.append(_table(["controller", "metric", "pairs", "AFSMC win rate", "median ratio AFSMC/SMC"], prow)
                 if prow else "<p>No AFSMC/SMC pairs in this campaign.</p>")

    # 3. sensitivity
    parts.append("<h2>Sensitivity: Spearman rank correlation of each metric with each varied key</h2>")
    srows = []
    top: list[tuple[float, str, str]] = []
    if keys:
        fig, axes = plt.subplots(1, len(labels), figsize=(1.1 * len(keys) * len(labels) + 4,
                                                          0.4 * len(metrics) + 2), squeeze=False)
        for ax, lab in zip(axes[0], labels):
            sel = (data.label == lab) & data.ok
            mat = np.array([[spearman(data.cols[k][sel], data.cols[m][sel]) for k in keys] for m in metrics])
            ax.imshow(np.nan_to_num(mat), cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
            ax.set_xticks(range(len(keys)), [_short(k) for k in keys], rotation=40, ha="right", fontsize=7)
            ax.set_yticks(range(len(metrics)), metrics if ax is axes[0][0] else [""] * len(metrics), fontsize=7)
            for (a, b), v in np.ndenumerate(mat):
                ax.text(b, a, f"{v:.2f}" if math.isfinite(v) else "-", ha="center", va="center", fontsize=6)
            ax.set_title(lab, fontsize=9)
            for a, m in enumerate(metrics):
                for b, k in enumerate(keys):
                    srows.append([lab, m, k, mat[a, b]])
                    if math.isfinite(mat[a, b]):
                        top.append((abs(mat[a, b]), k, m))
        fig.tight_layout()
        parts.append(_img(_png(fig), "Spearman rank correlation (red: the metric rises with the key)"))
        parts.append(_table(["controller", "metric", "varied key", "Spearman rho"], srows))
        # partial dependence of the strongest (key, metric) pairs: the metric's mean in
        # quantile bins of the key, every controller
        seen: set[tuple[str, str]] = set()
        best = []
        for _, k, m in sorted(top, reverse=True):
            if (k, m) not in seen:
                seen.add((k, m))
                best.append((k, m))
            if len(best) == 3:
                break
        parts.append("<h3>Partial dependence of the strongest pairs</h3>")
        if best:
            fig, axes = plt.subplots(1, len(best), figsize=(4.5 * len(best), 3), squeeze=False)
            for ax, (k, m) in zip(axes[0], best):
                for lab in labels:
                    sel = (data.label == lab) & data.ok & np.isfinite(data.cols[m])
                    x, y = data.cols[k][sel], data.cols[m][sel]
                    if x.size < 2:
                        continue
                    edges = np.unique(np.quantile(x, np.linspace(0, 1, 11)))
                    if edges.size < 2:
                        continue
                    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
                    used = [i for i in range(edges.size - 1) if (idx == i).any()]
                    ax.plot([(edges[i] + edges[i + 1]) / 2 for i in used],
                            [y[idx == i].mean() for i in used], marker="o", label=lab)
                ax.set_xlabel(_short(k))
                ax.set_ylabel(f"mean {m}")
                ax.legend(fontsize=6)
                ax.grid(alpha=0.3)
            fig.tight_layout()
            parts.append(_img(_png(fig), "partial dependence: the metric's mean in deciles of the key"))
    else:
        parts.append("<p>No varied numeric key.</p>")

    # 4. fixed against float
    parts.append("<h2>Fixed point against float, run by run</h2>")
    frows = []
    if "fixed" in spec.impls and "float" in spec.impls:
        fm = [m for m in PAIR_METRICS if m in data.cols]
        laws = [law for law in spec.laws if law != "pid"]
        if fm and laws:
            fig, axes = plt.subplots(len(laws), len(fm), figsize=(4.5 * len(fm), 3.4 * len(laws)),
                                     squeeze=False)
            for row_axes, law in zip(axes, laws):
                for ax, m in zip(row_axes, fm):
                    a, b = data.by_run(f"{law}-float", m), data.by_run(f"{law}-fixed", m)
                    runs = sorted(set(a) & set(b))
                    if not runs:
                        continue
                    x = np.array([a[r] for r in runs])
                    y = np.array([b[r] for r in runs])
                    ax.scatter(x, y, s=4)
                    lo, hi = float(min(x.min(), y.min())), float(max(x.max(), y.max()))
                    ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
                    ax.set_xlabel(f"{m}, float")
                    ax.set_ylabel(f"{m}, fixed")
                    ax.set_title(law, fontsize=9)
                    rel = np.abs(y - x) / np.maximum(np.abs(x), 1e-300)
                    worst = int(np.argmax(rel))
                    frows.append([law, m, len(runs), float(np.median(rel)), float(rel[worst]), runs[worst]])
            fig.tight_layout()
            parts.append(_img(_png(fig), "fixed point against float, run by run (line: equal)"))
        parts.append(_table(["law", "metric", "runs", "median |fixed-float|/float",
                             "max |fixed-float|/float", "at run"], frows))
    else:
        parts.append("<p>The campaign did not run both implementations.</p>")

    # 5. failed and worst runs
    err = data.cols["error"]
    fails = [i for i in range(err.size) if err[i] is not None]
    parts.append(f"<h2>Failed runs ({len(fails)})</h2>")
    if fails:
        parts.append(_table(["run", "controller", "error", "reproduce"],
                            [[int(data.cols["run"][i]), data.label[i], err[i],
                              spec.sim_command(spec.run(int(data.cols["run"][i])),
                                               str(data.cols["law"][i]), str(data.cols["controller"][i]))]
                             for i in fails[:50]]))
    wm = HEADLINE_METRIC if HEADLINE_METRIC in data.cols else metrics[0]
    parts.append(f"<h2>The worst ten runs ({wm})</h2>")
    okv = np.where(data.ok & np.isfinite(data.cols[wm]), data.cols[wm], -np.inf)
    worst = [int(i) for i in np.argsort(-okv)[:10] if np.isfinite(okv[i])]
    wrows = []
    for i in worst:
        run = spec.run(int(data.cols["run"][i]))
        vals = ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
                         for k, v in run.values.items())
        wrows.append([run.index, data.label[i], float(data.cols[wm][i]), vals,
                      spec.sim_command(run, str(data.cols["law"][i]), str(data.cols["controller"][i]))])
    parts.append(_table(["run", "controller", wm, "values", "reproduce"], wrows))

    css = ("body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
           "table{border-collapse:collapse;font-size:12px;margin:1em 0}"
           "td,th{border:1px solid #ccc;padding:2px 6px;text-align:left}"
           "img{max-width:100%}figure{display:inline-block;margin:0.5em;max-width:100%}figcaption{font-size:11px;color:#555}")
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Campaign "
            f"{html.escape(spec.name)}</title><style>{css}</style></head><body>"
            + "\n".join(parts) + _CHECK_SCRIPT + "</body></html>")
    (out / "report.html").write_text(page, encoding="utf-8")
    return head
