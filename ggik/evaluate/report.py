"""Tables I and II as Markdown and CSV, with the paper's figures beside ours."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

from .protocol import PAPER_TABLE_I, PAPER_TABLE_II, STATS, RobotResult, protocol_name

__all__ = [
    "markdown_table",
    "table_i_markdown",
    "table_i_rows",
    "table_ii_markdown",
    "table_ii_rows",
    "write_csv",
    "write_table_ii",
]


def _fmt(value, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, str):
        return value
    return f"{value:.{digits}f}"


def _pct(value) -> str:
    return "–" if value is None or math.isnan(value) else f"{100 * value:.1f} %"


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub Markdown table (also readable as plain text)."""
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(headers)]

    def line(cells):
        return "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)) + " |"

    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(headers), sep, *(line(r) for r in rows)])


def write_csv(rows: Sequence[dict], path: Path) -> Path:
    """Write dict rows (the union of their keys as columns, first-seen order)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    columns: list[str] = []
    for row in rows:
        columns.extend(k for k in row if k not in columns)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for row in rows:
            w.writerow(row)
    return path


def table_i_rows(results: Sequence[RobotResult]) -> list[dict]:
    """CSV rows: our figures per robot and the paper's (``paper_*``, empty where it has none)."""
    rows = []
    for r in results:
        row = r.as_row()
        paper = PAPER_TABLE_I.get(r.robot)
        for i, stat in enumerate(STATS):
            row[f"paper_pos_mm_{stat}"] = paper["pos"][i] if paper else ""
            row[f"paper_rot_deg_{stat}"] = paper["rot"][i] if paper else ""
        rows.append(row)
    return rows


def table_i_markdown(results: Sequence[RobotResult]) -> str:
    """Table I (raw samples, mm / deg, mean over problems of per-problem statistics) with the
    paper's rows, then the refined figures and diversity."""
    pos_h = ["pos mean", "min", "max", "Q1", "Q3"]
    rot_h = ["rot mean", "min", "max", "Q1", "Q3"]
    headers = ["robot", "source", *pos_h, *rot_h, "success 1 cm/1°", "in limits"]
    rows = []
    for r in results:
        rows.append(
            [r.robot, "ggik"]
            + [_fmt(r.pos_mm[s]) for s in STATS]
            + [_fmt(r.rot_deg[s], 2) for s in STATS]
            + [_pct(r.success_raw), _pct(r.within_limits)]
        )
        if r.ranked_pos_mm:
            rows.append(
                [r.robot, "ggik, ranked"]
                + [_fmt(r.ranked_pos_mm[s]) for s in STATS]
                + [_fmt(r.ranked_rot_deg[s], 2) for s in STATS]
                + ["–", "–"]
            )
        paper = PAPER_TABLE_I.get(r.robot)
        if paper:
            rows.append(
                [r.robot, "paper"]
                + [_fmt(v) for v in paper["pos"]]
                + [_fmt(v, 2) for v in paper["rot"]]
                + ["–", "–"]
            )
    s = results[0].num_samples if results else 0
    title = (
        f"Table I: position error (mm) and rotation error (deg) of {s} samples per problem, "
        f"mean over problems of each problem's mean, min, max, Q1, Q3 (no trimming); "
        f"{', '.join(f'{r.robot} {r.num_problems}' for r in results)} problems"
    )
    ranked = [r for r in results if r.ranked_pos_mm]
    if ranked:
        r0 = ranked[0]
        kept = ", ".join(f"{r.robot} {_pct(r.ranked_kept)}" for r in ranked)
        title += (
            f". Rows 'ggik, ranked': the original implementation's protocol, "
            f"{protocol_name(r0.num_samples, r0.oversample, r0.trim_quantile)} (kept: {kept})"
        )
    parts = [title, "", markdown_table(headers, rows)]
    if results:
        best = ", ".join(f"{r.robot} {_fmt(r.best_pos_mm_median)} mm" for r in results)
        parts += [
            "",
            f"Best-of-{s} position error, median over problems (the validation metric "
            f"val/pos_err_mm): {best}",
        ]
    if any(r.refined for r in results):
        thr = results[0].distinct_threshold_rad
        headers2 = [
            "robot",
            "refined pos mean",
            "max",
            "refined rot mean",
            "max",
            "success 1 mm/0.1°",
            "distinct raw",
            "distinct refined",
            "pairwise raw (rad)",
            "pairwise refined (rad)",
            "sample ms/goal",
            "refine ms/goal",
        ]
        rows2 = [
            [
                r.robot,
                _fmt(r.refined_pos_mm.get("mean"), 4),
                _fmt(r.refined_pos_mm.get("max"), 3),
                _fmt(r.refined_rot_deg.get("mean"), 4),
                _fmt(r.refined_rot_deg.get("max"), 3),
                _pct(r.success_refined),
                _fmt(r.distinct_raw, 1),
                _fmt(r.distinct_refined, 1),
                _fmt(r.mean_pairwise_rad_raw, 2),
                _fmt(r.mean_pairwise_rad_refined, 2),
                _fmt(1000 * r.time_per_goal_s, 1),
                _fmt(1000 * r.refine_time_per_goal_s, 1),
            ]
            for r in results
        ]
        parts += [
            "",
            "After Levenberg–Marquardt refinement of every sample (inside the joint limits); "
            f"distinct: successful solutions pairwise ≥ {thr:g} rad apart (wrapped joint-space "
            "distance), mean per problem; pairwise: mean wrapped joint-space distance between "
            "a problem's solutions (raw: all samples, refined: the successful ones).",
            "",
            markdown_table(headers2, rows2),
        ]
    return "\n".join(parts)


def table_ii_rows(entries: Sequence[dict]) -> list[dict]:
    """CSV rows of Table II from entries ``{label, arch, ckpt, summary, elbo}``."""
    rows = []
    for e in entries:
        paper = PAPER_TABLE_II.get(e.get("arch") or "", {})
        row = {"label": e["label"], "arch": e.get("arch"), "ckpt": e.get("ckpt")}
        row.update(e["summary"])
        for key, value in (e.get("elbo") or {}).items():
            row[f"test_{key}"] = value
        row["paper_pos_mm_mean"] = paper.get("pos_mean_mm", "")
        row["paper_test_elbo"] = paper.get("test_elbo", "")
        rows.append(row)
    return rows


def table_ii_markdown(entries: Sequence[dict]) -> str:
    """Table II: all robots together, one row per checkpoint, with the paper's figures."""
    headers = ["model", "arch", "pos mean", "min", "max", "Q1", "Q3", "rot mean", "min", "max",
               "Q1", "Q3", "success 1 cm/1°", "refined 1 mm/0.1°", "test ELBO", "paper pos mean",
               "paper ELBO"]  # fmt: skip
    rows = []
    for e in entries:
        s, paper = e["summary"], PAPER_TABLE_II.get(e.get("arch") or "", {})
        elbo = (e.get("elbo") or {}).get("elbo")
        paper_pos = paper.get("pos_mean_mm")
        rows.append(
            [e["label"], e.get("arch") or "?"]
            + [_fmt(s[f"pos_mm_{k}"]) for k in STATS]
            + [_fmt(s[f"rot_deg_{k}"], 2) for k in STATS]
            + [_pct(s["success_raw"]), _pct(s["success_refined"]), _fmt(elbo, 3)]
            + [
                ("no valid output" if paper and paper_pos is None else _fmt(paper_pos)),
                _fmt(paper.get("test_elbo"), 2),
            ]
        )
    title = (
        "Table II: every robot's problems together (mm / deg, mean over problems of "
        "per-problem statistics); test ELBO = mean of the model's `elbo` over the test set"
    )
    return "\n".join([title, "", markdown_table(headers, rows)])


def write_table_ii(entries: Sequence[dict], directory: Path) -> str:
    """Write Table II of ``entries`` as ``table_ii.md`` and ``table_ii.csv`` in ``directory``;
    returns the Markdown."""
    md = table_ii_markdown(entries)
    (Path(directory) / "table_ii.md").write_text(md + "\n")
    write_csv(table_ii_rows(entries), Path(directory) / "table_ii.csv")
    return md
