"""Feedback plots of extensions 09 (sensorless force) and 10 (multi-point contact), from the runs their checks kept.

09: the force the student's sensorless controller applied on the table (MuJoCo's contact force, the
sensor off) beside its own estimate; the estimate's error while the arm swings. 10: each foot's normal
force on the table against time, and the true CoP against its target.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from forcelab import estimation_contact, plots, scene


def plots_for(result, png) -> list[dict]:
    """[{"title", "png"}] for a ``sensorless_force`` or ``multi_contact`` criterion result; ``png(figure)`` encodes."""
    runs = result.figures
    out = []
    if result.name == "sensorless_force":
        if "regulation" in runs:
            run = runs["regulation"]
            figure, ax = plt.subplots(figsize=(7, 3), layout="constrained")
            plots.force_vs_time(run.trace.time, run.trace.normal_force, target=run.experiment.force, ax=ax,
                                label="your push on the table (MuJoCo)",
                                title="Sensorless force control, 10 N, F/T sensor off")  # fmt: skip
            estimate = estimation_contact.returned_array(run.returned, "force_estimate")
            if estimate is not None and estimate.shape == (len(run.trace),):
                ax.plot(run.trace.time, -estimate, "--", label="your estimate")
                ax.legend(loc="lower right")
            out.append({"title": "Sensorless force regulation", "png": png(figure)})
        if "swing" in runs:
            run = runs["swing"]
            estimate = estimation_contact.returned_array(run.returned, "wrench", 6)
            if estimate is not None and len(estimate) == len(run.trace):
                figure, ax = plt.subplots(figsize=(7, 3), layout="constrained")
                ax.plot(run.trace.time, np.linalg.norm(estimate[:, :3], axis=1), label="|your estimate|")
                ax.axhline(0.0, color="k", lw=0.5)
                ax.set_xlabel("time [s]"), ax.set_ylabel("force [N]")
                ax.set_title("The arm swings, nothing touches it: the estimate should stay near 0")
                out.append({"title": "Estimate in motion", "png": png(figure)})
    if result.name == "multi_contact":
        for label, run in runs.items():
            if run.trace.foot_forces is None:
                continue
            figure, (left, right) = plt.subplots(1, 2, figsize=(10, 3.2), layout="constrained")
            left.plot(run.trace.time, run.trace.foot_forces)
            left.legend(scene.FOOT_GEOMS, loc="upper left", fontsize=7)
            left.set_xlabel("time [s]"), left.set_ylabel("foot normal force [N]")
            left.set_title(f"{label}: each foot (MuJoCo's contacts)")
            target = np.zeros(2) if run.experiment.cop is None else np.asarray(run.experiment.cop)
            touching = run.trace.normal_force > 1.0
            cop = np.where(touching[:, None], run.trace.contact_cop, np.nan) * 1e3
            right.plot(run.trace.time, cop[:, 0], label="CoP x")
            right.plot(run.trace.time, cop[:, 1], label="CoP y")
            for value in target * 1e3:
                right.axhline(value, color="k", lw=0.5, ls="--")
            right.set_xlabel("time [s]"), right.set_ylabel("true CoP from the tool centre [mm]")
            right.set_title(f"{label}: centre of pressure vs target"), right.legend(loc="upper right")
            out.append({"title": f"Multi-point contact, {label}", "png": png(figure)})
    return out
