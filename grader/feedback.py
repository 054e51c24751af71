"""Feedback a student reads: per criterion, the checks with measured vs expected, and plots of their runs.

The plots show the student's own behaviour (the grader's replay of it)
beside the target: force against time with the set-point, the tip's path
against the commanded circle. They are rendered once, at grading time, to
PNG (so the grade cache and the nbgrader cells carry them, and feedback
needs no re-run).
"""

from __future__ import annotations

import base64
import html
import importlib
import io

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from forcelab import manifest  # noqa: E402
from grader.rubric import PART_TITLES, TITLES, CriterionResult  # noqa: E402


def _png(figure) -> str:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=80)
    plt.close(figure)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def criterion_plots(result: CriterionResult) -> list[dict]:
    """[{"title", "png"}] for the runs a criterion kept (base64 PNG), drawn by its check module's ``feedback_plots``.

    Each check module (the manifest's ``checks``) may define ``feedback_plots(runs) ->
    [(title, matplotlib figure)]`` next to the checks that keep those runs (``keep=``).
    """
    draw = getattr(_check_module(result.name), "feedback_plots", None)
    if draw is None or not result.runs:
        return []
    return [{"title": title, "png": _png(figure)} for title, figure in draw(result.runs)]


def _check_module(criterion: str):
    """The check module the manifest names for ``criterion`` (of whichever assignment has it), or None."""
    for assignment in manifest.ASSIGNMENTS.values():
        if criterion in assignment.criterion_names:
            return importlib.import_module(assignment.criterion(criterion).checks)
    return None


def _title(name: str) -> str:
    """The title of a criterion or of a part of one (an autograder cell's name without its prefix)."""
    return TITLES.get(name) or PART_TITLES.get(name, name)


def criterion_html(name: str, criterion: dict, plot_list: list[dict] | None = None) -> str:
    """The feedback of one criterion as HTML (for a notebook cell's output)."""
    rows = []
    for check in criterion["checks"]:
        ok = check["score"] >= check["max"] - 1e-9
        colour = "#1a7f37" if ok else ("#9a6700" if check["score"] > 0 else "#cf222e")
        mark = "&#10003;" if ok else ("~" if check["score"] > 0 else "&#10007;")
        rows.append(
            f"<tr><td style='color:{colour};font-weight:bold'>{mark}</td><td>{html.escape(check['name'])}</td>"
            f"<td style='text-align:right'>{check['score']:g} / {check['max']:g}</td>"
            f"<td>{html.escape(check['message'])}</td></tr>"
        )
    notes = "".join(f"<p><em>{html.escape(note)}</em></p>" for note in criterion.get("notes", []))
    images = "".join(
        f"<figure><img src='data:image/png;base64,{p['png']}' alt='{html.escape(p['title'])}'/>"
        f"<figcaption>{html.escape(p['title'])}</figcaption></figure>"
        for p in plot_list or []
    )
    return (
        f"<h4>ForceLab grader: {html.escape(_title(name))}: {criterion['score']:g} / {criterion['max']:g}</h4>"
        f"{notes}<table><tr><th></th><th>check</th><th>points</th><th>what was measured</th></tr>"
        + "".join(rows)
        + f"</table>{images}"
    )


def criterion_text(name: str, criterion: dict) -> str:
    lines = [f"ForceLab grader: {_title(name)}: {criterion['score']:g} / {criterion['max']:g}"]
    lines += [f"  note: {note}" for note in criterion.get("notes", [])]
    for check in criterion["checks"]:
        lines.append(f"  [{check['score']:g}/{check['max']:g}] {check['name']}: {check['message']}")
    return "\n".join(lines)
