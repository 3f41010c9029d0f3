"""``mc_report.md`` and its PNG figures from a campaign folder (runs.csv, campaign.json)."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Optional

import numpy as np

from . import statistics as st
from .campaign import META, TABLE
from .table import read


def _fmt(x: Any, f: str = "{:.4g}") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f.format(x)


def inputs_of(rows: list[dict[str, str]]) -> list[str]:
    """The dispersed truth inputs (the guidance's copies of a known value are left out)."""
    if not rows:
        return []
    cols = list(rows[0])
    start, end = cols.index("reason") + 1, cols.index("t_cutoff_s")
    return [c for c in cols[start:end] if not c.startswith("Guidance.")]


def figures(rows: list[dict[str, str]], summary: dict[str, Any], inputs: list[str], nominal: dict[str, Any],
            out: Path) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.stats import chi2

    made: dict[str, str] = {}
    ok = np.array([r["outcome"] == "orbit" for r in rows])
    flown = np.array([r["outcome"] != "crashed" for r in rows])
    # histograms
    names = [("altitude_error_ft", "altitude error [ft]"), ("gamma_i_cutoff_deg", "flight-path angle at cutoff [deg]"),
             ("perigee_ft", "perigee [ft]"), ("payload_ratio", "payload ratio m/m0"), ("q_max_psf", "peak q [psf]"),
             ("t_cutoff_s", "cutoff time [s]")]
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for ax, (name, label) in zip(axes.flat, names):
        x = st.column(rows, name)[flown]
        x = x[np.isfinite(x)]
        if len(x):
            ax.hist(x, bins=min(40, max(5, len(x) // 10)), color="C0", alpha=0.8)
        if nominal.get(name) is not None:
            ax.axvline(nominal[name], color="k", ls="--", lw=1, label="nominal")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    axes.flat[0].legend()
    fig.suptitle(f"{len(rows)} runs")
    fig.tight_layout()
    fig.savefig(out / "mc_histograms.png", dpi=110)
    plt.close(fig)
    made["histograms"] = "mc_histograms.png"
    # cutoff altitude vs flight-path angle with the 3-sigma ellipse
    h = st.column(rows, "h_cutoff_ft")
    g = st.column(rows, "gamma_i_cutoff_deg")
    fin = np.isfinite(h) & np.isfinite(g) & flown
    fig, ax = plt.subplots(figsize=(7, 5.5))
    ax.scatter(g[fin & ok], h[fin & ok], s=6, color="C0", label="orbit")
    ax.scatter(g[fin & ~ok], h[fin & ~ok], s=12, color="C3", marker="x", label="no orbit / failed")
    if fin.sum() >= 3:
        pts = np.column_stack([g[fin], h[fin]])
        mu, cov = pts.mean(axis=0), np.cov(pts.T)
        vals, vecs = np.linalg.eigh(cov)
        scale = math.sqrt(chi2.ppf(0.9973, 2))  # the 2-D region holding 99.73 % of a normal sample
        a = np.linspace(0, 2 * np.pi, 200)
        circle = np.column_stack([np.cos(a), np.sin(a)]) * np.sqrt(np.maximum(vals, 0)) * scale
        ell = circle @ vecs.T + mu
        ax.plot(ell[:, 0], ell[:, 1], "k-", lw=1, label="3-sigma ellipse (99.73 %)")
    if nominal.get("gamma_i_cutoff_deg") is not None:
        ax.plot(nominal["gamma_i_cutoff_deg"], nominal["h_cutoff_ft"], "k*", ms=12, label="nominal")
    ax.set_xlabel("inertial flight-path angle at cutoff [deg]")
    ax.set_ylabel("altitude at cutoff [ft]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "mc_cutoff_ellipse.png", dpi=110)
    plt.close(fig)
    made["ellipse"] = "mc_cutoff_ellipse.png"
    # payload CDF
    p = st.column(rows, "payload_ratio")[flown]
    p = np.sort(p[np.isfinite(p)])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    if len(p):
        ax.step(p, np.arange(1, len(p) + 1) / len(p), where="post")
    if nominal.get("payload_ratio") is not None:
        ax.axvline(nominal["payload_ratio"], color="k", ls="--", lw=1, label="nominal")
    ax.set_xlabel("payload ratio m/m0 at cutoff")
    ax.set_ylabel("fraction of runs")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "mc_payload_cdf.png", dpi=110)
    plt.close(fig)
    made["payload_cdf"] = "mc_payload_cdf.png"
    # failures over the two most influential inputs
    top = st.most_influential(summary, inputs)
    if len(top) == 2:
        x, y = st.column(rows, top[0]), st.column(rows, top[1])
        fig, ax = plt.subplots(figsize=(7, 5.5))
        ax.scatter(x[ok], y[ok], s=6, color="C0", label="orbit")
        ax.scatter(x[~ok & flown], y[~ok & flown], s=16, color="C3", marker="x", label="no orbit / failed")
        ax.scatter(x[~flown], y[~flown], s=20, color="k", marker="s", label="crashed")
        ax.set_xlabel(f"{top[0]} [SI]")
        ax.set_ylabel(f"{top[1]} [SI]")
        ax.legend(fontsize=8)
        ax.set_title("outcome over the two inputs most correlated with failure")
        fig.tight_layout()
        fig.savefig(out / "mc_failures.png", dpi=110)
        plt.close(fig)
        made["failures"] = "mc_failures.png"
    return made


def make(out: Path) -> Path:
    """Write ``mc_summary.json``, the figures and ``mc_report.md`` in the campaign folder ``out``."""
    out = Path(out)
    rows = read(out / TABLE)
    meta = json.loads((out / META).read_text())
    nominal = meta.get("nominal", {})
    inputs = inputs_of(rows)
    summary = st.summarize(rows, inputs, nominal)
    (out / "mc_summary.json").write_text(json.dumps({"campaign": {k: v for k, v in meta.items() if k != "nominal"},
                                                     "nominal": nominal, **summary}, indent=2) + "\n")
    figs = figures(rows, summary, inputs, nominal, out) if rows else {}
    path = out / "mc_report.md"
    path.write_text(markdown(summary, meta, figs, inputs) + "\n")
    return path


def _shown(path: Optional[str]) -> Optional[str]:
    """A file path as the report shows it: relative to the working folder when inside it (the default
    dispersion file is found by an absolute path, which would name this machine's checkout)."""
    if not path:
        return path
    try:
        return Path(path).resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return path


def markdown(s: dict[str, Any], meta: dict[str, Any], figs: dict[str, str], inputs: list[str]) -> str:
    lines = [f"# Monte Carlo campaign: {meta.get('system')}", "",
             f"Command: `{meta.get('command')}`; seed {meta.get('seed')}, dispersions `{_shown(meta.get('dispersions'))}`.", ""]
    if meta.get("blind_guidance"):
        lines += [f"The guidance of this system has no parameter for: {', '.join(meta['blind_guidance'])} "
                  "(it flies with the nominal value).", ""]
    n, k = s["n"], s["orbits"]
    lines += ["## Success", "",
              f"{k} of {n} runs reached the target orbit ({_fmt(100 * s['success_rate'], '{:.2f}')} %); "
              f"{s['crashed']} crashed (worker died, not counted). Outcomes: "
              + ", ".join(f"{o} {c}" for o, c in s["outcomes"].items()) + ".", "",
              "| confidence | Clopper-Pearson lower bound of the success rate |", "|---|---|"]
    for c, v in s["success_lower"].items():
        lines.append(f"| {c} | {100 * v:.2f} % |")
    lines += ["", f"A 99.865 % (3-sigma) success requirement at 90 % confidence needs at least "
              f"{s['runs_for_3sigma_90']} runs without failure.", "",
              "## Insertion errors", "",
              "Runs that reached cutoff. Bounds of the 0.135 % and 99.865 % quantiles at 90 % confidence "
              "from order statistics (the m-th smallest/largest run); '-' when N is too small for them.", "",
              "| quantity | unit | N | nominal | mean | sigma | min | max | 0.135 % bound | 99.865 % bound |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for name, b in s["insertion"].items():
        lines.append(f"| {b['label']} | {b['unit']} | {b['n']} | {_fmt(b['nominal'])} | {_fmt(b['mean'])} | "
                     f"{_fmt(b['sigma'])} | {_fmt(b['minimum'])} | {_fmt(b['maximum'])} | {_fmt(b['lower'])} | "
                     f"{_fmt(b['upper'])} |")
    p = s["payload"]
    lines += ["", "## Payload", "",
              f"Payload ratio m/m0 at cutoff over {p['n']} runs: mean {_fmt(p['mean'], '{:.5f}')}, sigma "
              f"{_fmt(p['sigma'], '{:.5f}')}, nominal {_fmt(p['nominal'], '{:.5f}')}. Percentiles: "
              + ", ".join(f"{q} %: {_fmt(v, '{:.5f}')}" for q, v in p["percentiles"].items()) + ".",
              f"3-sigma low payload {_fmt(p['lower_3sigma'], '{:.5f}')} ({p['lower_3sigma_from']}): the payload "
              f"margin to hold back from the nominal is {_fmt(p['margin'], '{:.5f}')} of m0.", "",
              "## Constraint and guidance activity", "", "| event | runs with it | runs with more than nominal |"
              " mean | nominal |", "|---|---|---|---|---|"]
    for name, r in s["rates"].items():
        if name == "replans":
            lines.append(f"| {r['label']} | {_fmt(100 * r['any'], '{:.1f}')} % re-planned | | mean "
                         f"{_fmt(r['mean'], '{:.2f}')}, max {_fmt(r['max'], '{:.0f}')} | {_fmt(r['nominal'])} |")
        elif name == "q_max_over_5pct":
            lines.append(f"| {r['label']} | {_fmt(100 * r['any'], '{:.1f}')} % | | | |")
        else:
            lines.append(f"| {r['label']} (time while burning) | {_fmt(100 * r['any'], '{:.1f}')} % | "
                         f"{_fmt(100 * r['more_than_nominal'], '{:.1f}')} % | {_fmt(r['mean_s'], '{:.2f}')} s | "
                         f"{_fmt(r['nominal_s'], '{:.2f}')} s |")
    lines += ["", "## Which dispersion drives which error (Spearman rank correlation)", "",
              "| input | " + " | ".join(st.OUTPUTS) + " | success |", "|---" * (len(st.OUTPUTS) + 2) + "|"]
    for inp in inputs:
        c = s["correlations"][inp]
        lines.append(f"| {inp} | " + " | ".join(_fmt(c[o], "{:+.2f}") for o in st.OUTPUTS) + f" | "
                     f"{_fmt(c['success'], '{:+.2f}')} |")
    if figs:
        lines += ["", "## Figures", ""] + [f"![{k}]({v})" for k, v in figs.items()]
    return "\n".join(lines)
