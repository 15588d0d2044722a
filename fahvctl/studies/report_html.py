"""Presentation of a comparative study: a self-contained HTML report and CSV tables.

Reads a :class:`fahvctl.studies.compare.Comparison` and never computes physics. Figures are PNGs
embedded as base64 ``data:`` URIs, the style sheet is inline: the report has no external
resource and opens offline.
"""

from __future__ import annotations

import csv
import html
import json
import math
from pathlib import Path

import numpy as np

from fahvctl.studies.html import png_base64, table

__all__ = ["metrics_rows", "write_csv", "write_html", "write_report"]

_STYLE = """
body{font-family:sans-serif;margin:2em;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em 0;font-size:0.9em}
td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}
th{background:#eee} td.l,th.l{text-align:left}
.warn{background:#fff3cd;border:1px solid #e0b000;padding:0.6em;margin:1em 0}
.fail{color:#a00;font-weight:bold} img{max-width:100%;border:1px solid #ddd}
pre{background:#f6f6f6;padding:0.6em;overflow-x:auto;font-size:0.8em}
"""


_TRACKING_KEYS = (
    "max_abs_error",
    "final_error",
    "IAE",
    "ISE",
    "settling_time_s",
    "overshoot_percent",
    "post_fault_peak_error",
    "recovery_time_s",
)


def metrics_rows(comparison) -> list[dict]:
    """One flat row per run: status, tracking, input, state and constraint metrics."""
    rows = []
    for r in comparison.runs:
        m = r.metrics
        row = {
            "scenario": r.scenario,
            "controller": r.controller,
            "status": "completed"
            if r.success
            else ("design failed" if r.result is None else "diverged"),
            "diverged_at_s": r.diverged_at,
            "message": r.message,
            "score": r.score,
        }
        for axis in ("V", "h"):
            t = m.get(f"{axis}_tracking", {})
            for k in _TRACKING_KEYS:
                row[f"{axis}_{k}"] = t.get(k)
        for name, d in m.get("inputs", {}).items():
            for k in (
                "min",
                "max",
                "control_energy",
                "chattering_index_per_s",
                "saturated_time_s",
            ):
                row[f"{name}_{k}"] = d.get(k)
        for k, v in m.get("states", {}).items():
            row[k] = v
        c = m.get("constraints", {})
        for k in ("alpha_min_deg", "alpha_max_deg", "alpha_within_band"):
            row[k] = c.get(k)
        if "adaptive" in m:
            row["implied_effectiveness"] = m["adaptive"].get("implied_effectiveness")
        row["design_seconds"] = r.design_seconds
        row["run_seconds"] = r.run_seconds
        rows.append(row)
    return rows


def write_csv(comparison, out_dir: str | Path) -> list[Path]:
    """Write ``metrics.csv`` (one row per run) and ``ranking.csv``; return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = metrics_rows(comparison)
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    paths = [out / "metrics.csv", out / "ranking.csv"]
    with paths[0].open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for row in rows:
            w.writerow({k: row.get(k) for k in keys})
    with paths[1].open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scenario", "rank", "controller", "score", "reason"])
        for scen, ranking in comparison.rankings.items():
            for rank, name, score, reason in ranking:
                w.writerow([scen, rank, name, score, reason])
    return paths


def _figures(comparison, scenario) -> list[tuple[str, str]]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    runs = [r for r in comparison.runs if r.scenario == scenario.name and r.result is not None]
    out = []
    panels = [
        ("Tracking errors", [("V - V_d [ft/s]", "V", "V_d", 1.0),
                             ("h - h_d [ft]", "h", "h_d", 1.0)]),
        ("Inputs", [("Phi (applied) [-]", "Phi_c", None, 1.0),
                    ("delta_e (applied) [deg]", "delta_e", None, 180.0 / math.pi)]),
        ("Angle of attack and elastic modes", [("alpha [deg]", "alpha", None, 180.0 / math.pi),
                                               ("eta1 [-]", "eta1", None, 1.0)]),
    ]  # fmt: skip
    for title, axes_spec in panels:
        fig, axes = plt.subplots(len(axes_spec), 1, figsize=(9, 2.6 * len(axes_spec)), sharex=True)
        for ax, (label, sig, ref, scale) in zip(axes, axes_spec, strict=True):
            for r in runs:
                res = r.result
                if res.time.size == 0:
                    continue
                y = np.asarray(res[sig], dtype=float)
                if ref is not None:
                    y = y - np.asarray(res[ref], dtype=float)
                style = "-" if r.success else "--"
                (line,) = ax.plot(res.time, scale * y, style, lw=1.0, label=r.controller)
                if not r.success:  # where it stopped (the tables give the reason)
                    ax.plot(res.time[-1], scale * y[-1], "x", ms=8, color=line.get_color(),
                            gid="divergence")  # fmt: skip
            if scenario.t_fault is not None:
                ax.axvline(scenario.t_fault, color="k", lw=0.6, ls=":")
            ax.set_ylabel(label)
            ax.grid(True, lw=0.3)
        axes[0].set_title(
            f"{scenario.name}: {title} (dashed: diverged, x where it stopped; dotted: fault)"
        )
        axes[-1].set_xlabel("t [s]")
        axes[0].legend(fontsize=7, ncol=4, loc="best")
        fig.tight_layout()
        out.append((title, png_base64(fig)))
        plt.close(fig)
    return out


def write_html(comparison, path: str | Path) -> Path:
    """Write the self-contained HTML report to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    from fahvctl.studies.compare import verdict

    prov = comparison.provenance
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        "<title>fahvctl comparative study</title>",
        f"<style>{_STYLE}</style></head><body>",
        "<h1>fahvctl comparative study</h1>",
        f"<p>{html.escape(comparison.message)}. fahvctl {html.escape(str(prov.get('fahvctl')))},"
        f" git {html.escape(str(prov.get('git_commit')))}.</p>",
        "<ul>"
        + "".join(f"<li>{html.escape(verdict(comparison, sc.name)[1])}</li>"
                  for sc in comparison.scenarios)
        + "</ul>",
    ]  # fmt: skip
    labels = sorted({p["label"] for p in prov["parameters"].values()})
    if any(p["illustrative"] for p in prov["parameters"].values()):
        parts.append(
            "<div class='warn'><b>ILLUSTRATIVE parameters.</b> The truth models use "
            "coefficients that are not published values: "
            + "; ".join(html.escape(x) for x in labels)
            + ". The comparison shows the designs' relative behaviour on this model, not the "
            "real vehicle's.</div>"
        )
    parts.append("<h2>Controllers</h2>")
    parts.append(table(
        ["controller", "description", "design file", "sha256"],
        [[n, d["description"], d["file"], (d["sha256"] or "")[:16]]
         for n, d in prov["designs"].items()],
        left=4,
    ))  # fmt: skip
    parts.append(
        "<p>Ranking score: " + html.escape(prov["score"]) + "; diverged runs rank last, the "
        "later divergence first.</p>"
    )
    for s in comparison.scenarios:
        parts.append(f"<h2 id='{html.escape(s.name)}'>Scenario {html.escape(s.name)}</h2>")
        horizon = comparison.t_final or s.t_final
        parts.append(
            f"<p>{html.escape(s.description)} (horizon {horizon:g} s; file "
            f"{html.escape(Path(s.origin).name)}).</p>"
        )
        parts.append("<h3>Ranking</h3>")
        best, sentence = verdict(comparison, s.name)
        parts.append(f"<p class='{'verdict' if best else 'fail'}'>{html.escape(sentence)}.</p>")
        parts.append(table(["rank", "controller", "score", "reason"],
                            comparison.rankings[s.name], left=0))  # fmt: skip
        rows = []
        for r in comparison.runs:
            if r.scenario != s.name:
                continue
            m, c = r.metrics, r.metrics.get("constraints", {})
            status = (
                "completed"
                if r.success
                else (
                    "design failed" if r.result is None else f"DIVERGED at {r.diverged_at:.4g} s"
                )
            )
            rows.append([
                r.controller, status,
                m.get("V_tracking", {}).get("max_abs_error"),
                m.get("h_tracking", {}).get("max_abs_error"),
                m.get("V_tracking", {}).get("IAE"), m.get("h_tracking", {}).get("IAE"),
                c.get("saturated_time_Phi_c_s"), c.get("saturated_time_delta_e_s"),
                c.get("alpha_min_deg"), c.get("alpha_max_deg"), c.get("alpha_within_band"),
                m.get("states", {}).get("peak_abs_eta1"),
            ])  # fmt: skip
        parts.append("<h3>Metrics and constraints</h3>")
        parts.append(table(
            ["controller", "status", "max|e_V| ft/s", "max|e_h| ft", "IAE V", "IAE h",
             "sat Phi s", "sat delta_e s", "alpha min deg", "alpha max deg", "alpha in band",
             "max|eta1|"], rows, left=2))  # fmt: skip
        failed = [r for r in comparison.runs if r.scenario == s.name and not r.success]
        for r in failed:
            parts.append(
                f"<p class='fail'>{html.escape(r.controller)}: {html.escape(r.message)}</p>"
            )
        for title, b64 in _figures(comparison, s):
            parts.append(f"<h3>{html.escape(title)}</h3>")
            parts.append(
                f"<img alt='{html.escape(s.name)}: {html.escape(title)}' "
                f"src='data:image/png;base64,{b64}'>"
            )
    parts.append("<h2>Provenance</h2>")
    parts.append(f"<pre>{html.escape(json.dumps(prov, indent=1, default=str))}</pre>")
    parts.append("</body></html>")
    path.write_text("".join(parts), encoding="utf-8")
    return path


def write_report(comparison, out_dir: str | Path) -> dict:
    """Write ``report.html``, ``metrics.csv``, ``ranking.csv`` and ``provenance.json``.

    Returns
    -------
    dict
        ``{"html": Path, "csv": [Path, Path], "provenance": Path}``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csvs = write_csv(comparison, out)
    prov = out / "provenance.json"
    prov.write_text(json.dumps(comparison.provenance, indent=1, default=str))
    return {"html": write_html(comparison, out / "report.html"), "csv": csvs, "provenance": prov}
