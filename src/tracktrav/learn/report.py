"""Run summaries: held-out accuracy, Table 1-style stage timings beside the paper's, the machine."""

from __future__ import annotations

import math
import os
import platform

import numpy as np

#: Table 1 of the paper, mean milliseconds per stage (their machine, ODE, ~4000-polygon meshes).
PAPER_TIMINGS_MS = {"stabilize": 5.0, "G": 0.6, "O": 0.0003, "A": 0.0008}
STAGE_LABELS = {"stabilize": "Stabilisation", "articulate": "Articulation", "G": "G", "O": "O", "A": "A",
                "total": "Total"}


def machine() -> dict:
    """This machine, in words: processor, core count, OS, Python."""
    return {"processor": platform.processor() or platform.machine(), "cpu_count": os.cpu_count(),
            "platform": platform.platform(), "python": platform.python_version()}


def machine_line() -> str:
    m = machine()
    return f"{m['processor']}, {m['cpu_count']} cores, {m['platform']}, Python {m['python']}"


def timing_table(columns: dict) -> dict:
    """Mean (and median) ms of each stage over the valid rows: {stage: {"mean_ms", "median_ms", "paper_ms"}}."""
    valid = np.asarray(columns.get("valid", []), bool)
    out = {}
    for stage in STAGE_LABELS:
        key = f"t_{stage}"
        if key not in columns:
            continue
        values = np.asarray(columns[key], float)[valid]
        values = values[np.isfinite(values)]
        out[stage] = {"mean_ms": float(values.mean()) if len(values) else None,
                      "median_ms": float(np.median(values)) if len(values) else None,
                      "paper_ms": PAPER_TIMINGS_MS.get(stage)}
    return out


def _fmt(v) -> str:
    if v is None:
        return "-"
    return f"{v:.4g}"


STAGE_WORDS = {"patch": "patch generation", "features": "features", "solve": "solve", "rows": "rows",
               "write": "writing"}


def stage_lines(stats) -> list[str]:
    """Where a `generate` run's time went (`run.GenerateStats`): seconds per stage (printed so; the
    stats hold ms), and ms per sample after the first chunk (its warm-up apart); worker stages
    summed over the workers, writing in the main process."""
    total = ", ".join(f"{STAGE_WORDS.get(k, k)} {v / 1e3:.2f}" for k, v in stats.stage_ms.items())
    lines = [f"time per stage, s (workers summed): {total}"]
    steady = stats.steady_stage_ms
    if steady:
        lines.append("after the first chunk, ms per sample: "
                     + ", ".join(f"{STAGE_WORDS.get(k, k)} {v:.3f}" for k, v in steady.items()))
    return lines


def timing_lines(table: dict) -> list[str]:
    """A Table 1-style text table (stage, this run's mean ms, the paper's)."""
    lines = [f"{'stage':<14}{'mean ms':>12}{'median ms':>12}{'paper ms':>12}"]
    for stage, row in table.items():
        lines.append(f"{STAGE_LABELS[stage]:<14}{_fmt(row['mean_ms']):>12}{_fmt(row['median_ms']):>12}"
                     f"{_fmt(row['paper_ms']):>12}")
    return lines


def accuracy_lines(metrics: dict) -> list[str]:
    """Held-out accuracy per target: model R2 beside the noise ceiling, MAE, trend R2, degree."""
    lines = [f"{'target':<22}{'R2':>8}{'ceiling +/- se':>16}{'MAE':>10}{'trend R2':>10}{'trend MAE':>11}{'deg':>5}"]
    for name, m in metrics.items():
        ceiling = _fmt_ratio(m.get("ceiling"))
        if m.get("ceiling_se") is not None and not math.isnan(m["ceiling_se"]):
            ceiling += f" +/- {m['ceiling_se']:.2f}"
        lines.append(f"{name:<22}{m['r2']:>8.3f}{ceiling:>16}{m['mae']:>10.4g}"
                     f"{m['trend_r2']:>10.3f}{m['trend_mae']:>11.4g}{m['degree']:>5d}")
    return lines


def coverage_lines(metrics: dict) -> list[str]:
    """Held-out share of samples inside the 10-90 % band per target (target 0.80 +/- 0.05): overall
    and per third of the slope and of the roughness range."""
    lines = [f"{'target':<22}{'all':>6}{'slope thirds':>20}{'roughness thirds':>20}{'width':>10}"]
    for name, m in metrics.items():
        by_s = " ".join(_fmt_ratio(v) for v in m["band_coverage_by_slope"])
        by_r = " ".join(_fmt_ratio(v) for v in m["band_coverage_by_roughness"])
        lines.append(f"{name:<22}{m['band_coverage']:>6.2f}{by_s:>20}{by_r:>20}{m['band_width']:>10.4g}")
    return lines


def _fmt_ratio(v) -> str:
    return "-" if v is None or math.isnan(v) else f"{v:.2f}"


def markdown_accuracy_table(metrics: dict) -> str:
    """Held-out R2 beside the noise ceiling and the calibrated band's coverage (overall and per
    third of the slope and roughness ranges), as markdown."""
    rows = ["| target | R2 | noise ceiling | band coverage | by slope third | by roughness third |",
            "|---|---|---|---|---|---|"]
    for name, m in metrics.items():
        ceiling = _fmt_ratio(m.get("ceiling"))
        if m.get("ceiling_se") is not None and not math.isnan(m["ceiling_se"]):
            ceiling += f" ± {m['ceiling_se']:.2f}"
        rows.append(f"| {name} | {_fmt_ratio(m['r2'])} | {ceiling} | {m['band_coverage']:.2f} | "
                    f"{' / '.join(_fmt_ratio(v) for v in m['band_coverage_by_slope'])} | "
                    f"{' / '.join(_fmt_ratio(v) for v in m['band_coverage_by_roughness'])} |")
    return "\n".join(rows) + "\n"


def markdown_timing_table(table: dict, machine_text: str) -> str:
    """The Table 1 comparison as markdown, naming the machine."""
    rows = ["| stage | this run, mean ms | paper (Table 1), ms |", "|---|---|---|"]
    for stage in ("stabilize", "G", "O", "A"):
        if stage in table:
            rows.append(f"| {STAGE_LABELS[stage]} | {_fmt(table[stage]['mean_ms'])} | "
                        f"{_fmt(table[stage]['paper_ms'])} |")
    return "\n".join(rows) + f"\n\nMachine: {machine_text}\n"
