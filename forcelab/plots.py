"""Plots of what a controller did, beside what it should have done (matplotlib).

Every function draws on ``ax`` when given (or on a new figure) and returns the axes.
"""

from __future__ import annotations

import matplotlib

if matplotlib.get_backend().lower() not in ("module://matplotlib_inline.backend_inline", "inline"):
    import os

    if not os.environ.get("DISPLAY") and "ipykernel" not in __import__("sys").modules:
        matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np


def _axes(ax, figsize=(7, 3.2)):
    if ax is None:
        _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def force_vs_time(time, normal_force, target=None, ax=None, label="normal force", title=None, band=0.05):
    """Normal force [N] (positive = pushing) against time [s], with the target and a ±``band`` tolerance."""
    ax = _axes(ax)
    ax.plot(time, normal_force, lw=1.2, label=label)
    if target is not None:
        ax.axhline(target, color="k", ls="--", lw=1, label=f"target {target:g} N")
        if band:
            ax.axhspan(target * (1 - band), target * (1 + band), color="k", alpha=0.08, label=f"±{band:.0%}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("force on the table [N]")
    ax.set_title(title or "Contact force")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def xy_path(x, y, path_xy=None, ax=None, label="tip", title=None):
    """The tip's path in the table plane [mm], beside the commanded path."""
    ax = _axes(ax, figsize=(4.2, 4.2))
    if path_xy is not None:
        path_xy = np.asarray(path_xy)
        ax.plot(path_xy[:, 0] * 1e3, path_xy[:, 1] * 1e3, "k--", lw=1, label="commanded path")
    ax.plot(np.asarray(x) * 1e3, np.asarray(y) * 1e3, lw=1.2, label=label)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(title or "Path on the table")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def stiffness_comparison(commanded, measured, ax=None, unit="N/m", title=None, tolerance=0.05):
    """Measured against commanded stiffness, on log axes, with the ``tolerance`` band round the ideal line."""
    ax = _axes(ax, figsize=(4.2, 4.2))
    commanded = np.asarray(commanded, dtype=float)
    measured = np.asarray(measured, dtype=float)
    span = np.array([commanded.min() * 0.7, commanded.max() * 1.4])
    ax.plot(span, span, "k--", lw=1, label="measured = commanded")
    ax.fill_between(
        span, span * (1 - tolerance), span * (1 + tolerance), color="k", alpha=0.08, label=f"±{tolerance:.0%}"
    )
    ax.plot(commanded, measured, "o", label="measured")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"commanded stiffness [{unit}]")
    ax.set_ylabel(f"measured stiffness [{unit}]")
    ax.set_title(title or "Static stiffness")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="best", fontsize=8)
    return ax


def position_vs_time(time, x, x_des=None, axis=2, ax=None, title=None):
    """One coordinate [mm] of the tip (and of its set-point) against time [s]."""
    ax = _axes(ax)
    name = "xyz"[axis]
    ax.plot(time, np.asarray(x)[:, axis] * 1e3, lw=1.2, label=f"tip {name}")
    if x_des is not None:
        ax.plot(time, np.asarray(x_des)[:, axis] * 1e3, "k--", lw=1, label=f"set-point {name}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{name} [mm]")
    ax.set_title(title or f"Tip {name}")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def compare_runs(traces: dict, target=None, ax=None, title=None):
    """Normal force of several :class:`~forcelab.sim.Trace` runs, one line each (``{label: trace}``)."""
    ax = _axes(ax)
    for label, trace in traces.items():
        ax.plot(trace.time, trace.normal_force, lw=1.2, label=label)
    if target is not None:
        ax.axhline(target, color="k", ls="--", lw=1, label=f"target {target:g} N")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("force on the table [N]")
    ax.set_title(title or "Contact force")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def curves(x, series: dict, xlabel: str, ylabel: str, ax=None, title=None, styles: dict | None = None):
    """Several curves against one abscissa: ``series`` is ``{label: (N,) values}`` (``styles``: ``{label: fmt}``)."""
    ax = _axes(ax)
    styles = styles or {}
    for label, values in series.items():
        ax.plot(x, values, styles.get(label, "-"), lw=1.2, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def tip_velocity_check(time, v_measured, v_predicted, ax=None, title=None):
    """The tip's velocity (N, 3) [m/s], measured and predicted (e.g. by J qdot), one colour per world axis."""
    ax = _axes(ax)
    v_measured, v_predicted = np.asarray(v_measured), np.asarray(v_predicted)
    for axis, name in enumerate("xyz"):
        (line,) = ax.plot(time, v_measured[:, axis], lw=2.5, alpha=0.45, label=f"measured {name}")
        ax.plot(time, v_predicted[:, axis], "--", lw=1.2, color=line.get_color(), label=f"J qdot, {name}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tip velocity [m/s]")
    ax.set_title(title or "Tip velocity: measured vs predicted")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8, ncol=3)
    return ax


def plain_log_ticks(ax, ticks):
    """Label both axes of a log-log plot with plain numbers at ``ticks`` (no 2x10^2-style minor labels)."""
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(FixedLocator(list(ticks)))
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_formatter(NullFormatter())
    return ax
