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
import numpy as np  # noqa: E402

from forcelab import manifest, plots, tasks  # noqa: E402
from grader import feedback_estimation_contact  # noqa: E402
from grader.rubric import PART_TITLES, TITLES, CriterionResult  # noqa: E402


def _png(figure) -> str:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=80)
    plt.close(figure)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def criterion_plots(result: CriterionResult) -> list[dict]:
    """[{"title", "png"}] for the runs a criterion kept (base64 PNG)."""
    out = []
    runs = result.figures
    if result.name == "impedance" and {"step4_soft", "step4_stiff"} <= set(runs):
        figure, ax = plt.subplots(figsize=(7, 3), layout="constrained")
        plots.compare_runs(
            {"K = 200 N/m": runs["step4_soft"].trace, "K = 2000 N/m": runs["step4_stiff"].trace},
            ax=ax,
            title="Step 4: your contact force, compliant vs stiff",
        )
        out.append({"title": "Step 4 contact force", "png": _png(figure)})
    if result.name == "force_control" and "regulation_10N" in runs:
        run = runs["regulation_10N"]
        figure, ax = plt.subplots(figsize=(7, 3), layout="constrained")
        plots.force_vs_time(
            run.trace.time,
            run.trace.normal_force,
            target=run.experiment.force,
            ax=ax,
            title="Step 5: your force on the table (with an unmodelled 1.5 N load)",
        )
        out.append({"title": "Force regulation, 10 N", "png": _png(figure)})
    if result.name == "surface_following":
        for label, run in runs.items():
            experiment = run.experiment
            from forcelab import sim

            model, data = sim.start(experiment.episode)
            path = tasks.circle_path(experiment.center(model, data), experiment.radius)
            figure, (left, right) = plt.subplots(
                1, 2, figsize=(9, 3.4), layout="constrained", gridspec_kw={"width_ratios": [1, 1.6]}
            )
            in_contact = run.trace.n_contacts > 0
            xy = np.where(in_contact[:, None], run.trace.tip_pos[:, :2], np.nan)
            plots.xy_path(xy[:, 0], xy[:, 1], path, ax=left, label="tip (in contact)", title=f"{label}: path")
            plots.force_vs_time(
                run.trace.time,
                run.trace.normal_force,
                target=experiment.force,
                ax=right,
                title=f"{label}: normal force",
                band=0.1,
            )
            out.append({"title": label, "png": _png(figure)})
    out.extend(feedback_estimation_contact.plots_for(result, _png))
    own = getattr(_check_module(result.name), "feedback_plots", None)  # a check module that draws its own plots
    if own is not None:
        out.extend({"title": title, "png": _png(figure)} for title, figure in own(runs))
    return out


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
