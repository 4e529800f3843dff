"""Table 1 outputs: JSON with every number and a markdown report with the paper's numbers beside ours."""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

from anybody_studio.atomic_io import atomic_write_text
from trainer.eval.joint_errors import joint_error_markdown
from trainer.eval.metrics import Summary
from trainer.eval.tracking import TrackingResults


def clean_json(x):
    """JSON-safe: NaN/inf become null."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: clean_json(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [clean_json(v) for v in x]
    return x


def tracking_json(results: TrackingResults, header: dict) -> dict:
    """Every number of a table-1 run: per row (overall, per family, per variant) and per episode."""
    rows = []
    for r in results.rows:
        rows.append(
            {
                "key": r.row.key,
                "label": r.row.label,
                "points": r.row.points,
                "policy": r.row.policy,
                "variants": [name for name, _ in r.row.variants],
                "paper": dict(r.row.paper.__dict__) if r.row.paper else None,
                "ours": r.overall.to_dict() if r.overall else None,
                "by_family": {k: v.to_dict() for k, v in r.by_family.items()},
                "by_variant": {k: v.to_dict() for k, v in r.by_variant.items()},
                "joint_error": r.joint_errors.to_dict() if r.joint_errors else None,
            }
        )
    episodes = []
    for rec in results.episodes:
        e, res = rec.episode, rec.result
        row = results.rows[e.row].row
        episodes.append(
            {
                "row": row.key,
                "variant": row.variants[e.variant][0],
                "clip": results.clips[e.clip],
                "family": results.families[e.clip],
                **res.__dict__,
            }
        )
    families = Counter(results.families)
    return clean_json(
        {
            "table": "tracking",
            **header,
            "num_clips": len(results.clips),
            "families": dict(sorted(families.items())),
            "rows": rows,
            "episodes": episodes,
        }
    )


def _cell(s: Summary | None, key: str, ci_key: str, fmt: str) -> str:
    if s is None:
        return "not run"
    v, (lo, hi) = getattr(s, key), getattr(s, ci_key)
    if not math.isfinite(v):
        return "n/a"
    return f"{v:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"


def _paper(p, key: str, fmt: str) -> str:
    return "--" if p is None else f"{getattr(p, key):{fmt}}"


def tracking_markdown(results: TrackingResults, header: dict, plots: list[str]) -> str:
    """The report: table 1 ours vs paper, then per family, per variant, failure reasons and the plots."""
    ci = int(round(100 * header["config"]["ci_level"]))
    out = ["# Table 1: tracking under keypoint command modes", ""]
    out += [
        f"- KP5 bundle: `{header['checkpoints']['kp5']['path']}` (iteration {header['checkpoints']['kp5']['iteration']})",
    ]
    jc = header["checkpoints"].get("jc")
    out.append(
        f"- JC bundle: `{jc['path']}` (iteration {jc['iteration']})" if jc else "- JC bundle: none (JC rows not run)"
    )
    teacher = header["checkpoints"].get("teacher")
    if teacher:
        out.append(f"- Teacher bundle: `{teacher['path']}` (iteration {teacher['iteration']}), in the last row")
    fams = ", ".join(f"{k} {v}" for k, v in sorted(Counter(results.families).items()))
    out += [
        f"- Motions: {', '.join(header['motions'])} (split `{header['split']}`): {len(results.clips)} clips ({fams})",
        f"- Seed {header['config']['seed']}; {ci}% percentile-bootstrap intervals over clips "
        f"({header['config']['bootstrap']} resamples). Definitions: docs/evaluation.md.",
        "",
        "| Command mode | # Points | SR % (ours) | SR % (paper) | POI pos. err. cm (ours) | (paper) "
        "| POI vel. err. m/s (ours) | (paper) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results.rows:
        p, s = r.row.paper, r.overall
        out.append(
            f"| {r.row.label} | {r.row.points} | {_cell(s, 'success_rate', 'success_ci', '.1f')} "
            f"| {_paper(p, 'success_rate', '.1f')} | {_cell(s, 'pos_err_cm', 'pos_err_ci', '.2f')} "
            f"| {_paper(p, 'pos_err_cm', '.2f')} | {_cell(s, 'vel_err', 'vel_err_ci', '.3f')} "
            f"| {_paper(p, 'vel_err', '.3f')} |"
        )
    out += ["", "## Per motion family", ""]
    families = sorted(set(results.families))
    for fam in families:
        out += [
            f"### {fam}",
            "",
            "| Command mode | clips | SR % | POI pos. err. cm | POI vel. err. m/s |",
            "|---|---|---|---|---|",
        ]
        for r in results.rows:
            s = r.by_family.get(fam)
            if s is None:
                continue
            out.append(
                f"| {r.row.label} | {s.n} | {_cell(s, 'success_rate', 'success_ci', '.1f')} "
                f"| {_cell(s, 'pos_err_cm', 'pos_err_ci', '.2f')} | {_cell(s, 'vel_err', 'vel_err_ci', '.3f')} |"
            )
        out.append("")
    variant_rows = [r for r in results.rows if r.by_variant]
    if variant_rows:
        out += ["## Variants averaged in a row", "", "| Row | variant | SR % | POI pos. err. cm | POI vel. err. m/s |"]
        out.append("|---|---|---|---|---|")
        for r in variant_rows:
            for name, s in r.by_variant.items():
                out.append(
                    f"| {r.row.label} | {name} | {_cell(s, 'success_rate', 'success_ci', '.1f')} "
                    f"| {_cell(s, 'pos_err_cm', 'pos_err_ci', '.2f')} | {_cell(s, 'vel_err', 'vel_err_ci', '.3f')} |"
                )
        out.append("")
    out += ["## Failures by termination", "", "| Row | episodes | failed | reasons |", "|---|---|---|---|"]
    for i, r in enumerate(results.rows):
        recs = [x for x in results.episodes if x.episode.row == i]
        if not recs:
            continue
        reasons = Counter(x.result.reason for x in recs if not x.result.success)
        text = ", ".join(f"{k} {v}" for k, v in sorted(reasons.items())) or "-"
        out.append(f"| {r.row.label} | {len(recs)} | {sum(reasons.values())} | {text} |")
    out.append("")
    out += joint_error_markdown([(r.row.label, r.joint_errors) for r in results.rows if r.joint_errors])
    out += ["## Plots", ""]
    out += [f"![{p}]({p})" for p in plots]
    out += ["", f"Wall time: {results.seconds:.1f} s.", ""]
    return "\n".join(out)


def write_json(path: Path, data: dict) -> Path:
    return atomic_write_text(path, json.dumps(data, indent=1, sort_keys=False) + "\n")
