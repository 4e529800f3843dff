"""Table 2 outputs: JSON with every number and a markdown report with the paper's numbers beside ours."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from trainer.eval.report import clean_json
from trainer.eval.task_metrics import WRITING_TOLERANCE, writing_success
from trainer.eval.tasks import WITH, WITHOUT, TaskCell, TaskResults


def _cell_dict(c: TaskCell | None) -> dict | None:
    if c is None:
        return None
    return {
        "bundle": c.bundle,
        "episodes": len(c.episodes),
        "success_rate": c.success_rate,
        "success_ci": list(c.success_ci),
        "final_err_cm": c.final_err_cm,
        "failures": dict(Counter(e.reason or "missed" for e in c.episodes if not e.success)),
        "per_episode": [e.__dict__ for e in c.episodes],
    }


def tasks_json(results: TaskResults, header: dict) -> dict:
    rows = []
    for r in results.rows:
        rows.append(
            {
                "key": r.row.key,
                "label": r.row.label,
                "task": r.row.task,
                "family": r.row.family,
                "paper": {WITHOUT: r.row.paper_without, WITH: r.row.paper_with},
                "ours": {k: _cell_dict(c) for k, c in r.cells.items()},
            }
        )
    return clean_json({"table": "tasks", **header, "rows": rows})


def _sr(c: TaskCell | None, why_not: str) -> str:
    if c is None:
        return f"not run ({why_not})"
    lo, hi = c.success_ci
    return f"{c.success_rate:.2f} [{lo:.1f}, {hi:.1f}] (n={len(c.episodes)})"


#: Reach target heights (m above the ground) at which the by-height table splits; targets lie in 0.7-1.25 m.
REACH_HEIGHT_EDGES = (0.85, 1.05)


def _reach_by_height(results: TaskResults) -> list[str]:
    """Reach episodes of all scene families, grouped by the target's height: success and final error per band."""
    bounds = ("..", *(f"{h:.2f}" for h in REACH_HEIGHT_EDGES), "..")
    lines = []
    for column in (WITHOUT, WITH):
        cells = [r.cells.get(column) for r in results.rows if r.row.task == "reach"]
        eps = [e for c in cells if c is not None for e in c.episodes if e.target_m is not None]
        band = np.digitize([e.target_m[2] for e in eps], REACH_HEIGHT_EDGES)
        for b in range(len(bounds) - 1):
            sel = [e for e, k in zip(eps, band, strict=True) if k == b]
            if sel:
                sr, med = 100.0 * np.mean([e.success for e in sel]), np.median([e.final_err_cm for e in sel])
                lines.append(
                    f"| {bounds[b]}-{bounds[b + 1]} | {column.replace('_', ' ')} | {len(sel)} | {sr:.1f} | {med:.2f} |"
                )
    if not lines:
        return []
    head = ["", "## Reach by target height", "", "All reach rows together; the target's height above the ground."]
    return [
        *head,
        "",
        "| height m | policy | episodes | SR % | median final POI err. cm |",
        "|---|---|---|---|---|",
        *lines,
    ]


def _writing_phases(results: TaskResults) -> list[str]:
    """Writing episodes split at the word's first point: where each word's largest error falls."""
    lines = []
    for r in results.rows:
        for column, c in r.cells.items():
            eps = [e for e in c.episodes if e.word_max_err_cm is not None] if c is not None else []
            if not eps:
                continue
            lead = [e.lead_in_max_err_cm if e.lead_in_max_err_cm is not None else 0.0 for e in eps]
            word = [e.word_max_err_cm for e in eps]
            in_lead = sum(a > b for a, b in zip(lead, word, strict=True))
            within = sum(writing_success([w / 100.0], e.terminated) for w, e in zip(word, eps, strict=True))
            lines.append(
                f"| {column.replace('_', ' ')} | {len(eps)} | {np.median(lead):.2f} | {np.median(word):.2f} "
                f"| {in_lead} | {within} |"
            )
    if not lines:
        return []
    return [
        "",
        "## Writing: the lead-in and the word",
        "",
        "Each word's largest POI error over the lead-in (the move from the wrist's start to the word's first point) and "
        "over the rest (strokes, pen-up moves, the final hold). Success judges both; the last column counts the words "
        f"that would succeed if the lead-in were not judged (within {100 * WRITING_TOLERANCE:.0f} cm over the rest, "
        "no fall).",
        "",
        "| policy | words | largest err. lead-in cm (median) | largest err. word cm (median) "
        "| words whose largest err. is in the lead-in | words within tolerance after the lead-in |",
        "|---|---|---|---|---|---|",
        *lines,
    ]


def tasks_markdown(results: TaskResults, header: dict, plots: list[str]) -> str:
    ck = header["checkpoints"]
    cfg = header["config"]
    out = ["# Table 2: downstream-task success without / with latent-space RL", ""]
    out.append(f"- Stage-2 KP5 bundle (w/o RL): `{ck['kp5']['path']}` (iteration {ck['kp5']['iteration']})")
    for b in ck["stage3"]:
        out.append(f"- Stage-3 bundle for `{b['task']}` (w/ RL): `{b['path']}` (iteration {b['iteration']})")
    if not ck["stage3"]:
        out.append("- No stage-3 bundles given: the w/ RL column is not run.")
    if not cfg["baseline"]:
        out.append("- --no-baseline: the w/o RL column is not run.")
    out += [
        f"- {cfg['episodes']} episodes per row and policy, seed {cfg['seed']}; "
        f"{int(round(100 * cfg['ci_level']))}% percentile-bootstrap intervals. Definitions: docs/evaluation.md.",
        "",
        "| Task | SR % w/o RL (ours) | (paper) | SR % w/ RL (ours) | (paper) |",
        "|---|---|---|---|---|",
    ]
    for r in results.rows:
        out.append(
            f"| {r.row.label} | {_sr(r.cells.get(WITHOUT), '--no-baseline')} | {r.row.paper_without:.2f} "
            f"| {_sr(r.cells.get(WITH), 'no stage-3 bundle')} | {r.row.paper_with:.2f} |"
        )
    out += [
        "",
        "## Episodes in detail",
        "",
        "| Task | policy | mean final POI err. cm | failures |",
        "|---|---|---|---|",
    ]
    for r in results.rows:
        for column, c in r.cells.items():
            if c is None:
                continue
            fails = Counter(e.reason or "missed the tolerance" for e in c.episodes if not e.success)
            text = ", ".join(f"{k} {v}" for k, v in sorted(fails.items())) or "-"
            err = f"{c.final_err_cm:.2f}" if math.isfinite(c.final_err_cm) else "n/a"
            out.append(f"| {r.row.label} | {column.replace('_', ' ')} | {err} | {text} |")
    out += _reach_by_height(results)
    out += _writing_phases(results)
    out += ["", "## Plots", ""] + [f"![{p}]({p})" for p in plots]
    out += ["", f"Wall time: {results.seconds:.1f} s.", ""]
    return "\n".join(out)
