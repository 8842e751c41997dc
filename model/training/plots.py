"""Convergence pictures of a run, written as PNG beside its weights (paper Figs. ILConv, RLConv).

Left panel: R_0 and R_∞ on the validation scenarios with the expert's and the baseline's as
reference lines; right panel: what the loop optimises (the IL losses, the ES training reward).
matplotlib is imported only here, and only when a picture is drawn.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sim.files import atomic_write


def _figure(panels: int = 2):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.5 * panels, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, *fig.subplots(1, panels)


def _validation_panel(ax, x: Sequence, rows: Sequence[dict], reference: dict, who: str, **style) -> None:
    """R_0 / R_∞ of ``rows`` against ``x``, and the reference policies as horizontal lines."""
    for key, label, colour in (("R0", "$R_0$", "tab:red"), ("Rinf", r"$R_\infty$", "tab:blue")):
        ax.plot(x, [r[key] for r in rows], "o-", **style, color=colour, label=f"{label} {who}")
        for policy, ls in (("expert", "--"), ("baseline", ":"), ("guard", "-.")):
            if policy in reference:
                ax.axhline(reference[policy][key], color=colour, ls=ls, lw=1, label=f"{label} {policy}")


def _save(fig, path: Path) -> None:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    atomic_write(path, buffer.getvalue())


def plot_imitation(history: Sequence[dict], reference: dict, path: Path) -> None:
    """R_0 and R_∞ on validation per DAgger round (paper Fig. ILConv), and the IL losses."""
    from matplotlib.ticker import MaxNLocator

    fig, ax, bx = _figure()
    rounds = [h["round"] for h in history]
    _validation_panel(ax, rounds, history, reference, "learned")
    ax.set(xlabel="IL round", ylabel="fraction of travel (validation)", title="DAgger convergence")
    for axis in (ax, bx):
        axis.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.legend(fontsize=7)
    for key, label in (("loss_after", "data set, after fit"), ("val_loss", "validation states")):
        bx.plot(rounds, [h[key] for h in history], "o-", label=label)
    bx.set(xlabel="IL round", ylabel=r"$|\pi-\pi^*|^2 / v_{max}^2$", yscale="log", title="IL loss")
    bx.legend(fontsize=7)
    _save(fig, path)


def plot_evolution(validation: Sequence[dict], history: Sequence[dict], reference: dict, path: Path,
                   smooth: int = 25) -> None:
    """Validation R_0 / R_∞ per ES iteration (paper Fig. RLConv), the training reward, and α / η.

    The reference lines are ``reference``'s policies on the same validation episodes: the
    baseline's from the run; an expert's only where it was scored apart from the run
    (``bench/rl_plot.py``), since ES itself never builds the expert.

    Args:
        validation: one score per validation (``iteration``, ``R0``, ``Rinf``, ...).
        history: one report per iteration (``R0_train``, ``Rinf_train``, ``reward_mean``).
        smooth: the training curves are moving means over this many iterations.
    """
    fig, ax, bx, cx = _figure(3)
    _validation_panel(ax, [v["iteration"] for v in validation], validation, reference, "RL", ms=3)
    ax.set(xlabel="ES iteration", ylabel="fraction of travel (validation)", title="ES convergence")
    ax.legend(fontsize=7)
    t = np.array([h["iteration"] for h in history])
    for key, label in (("R0_train", "$R_0$ (population mean)"), ("Rinf_train", r"$R_\infty$ (population mean)"),
                       ("reward_mean", r"$R_\alpha$ (fitness mean)")):
        y = np.array([h[key] for h in history], dtype=np.float64)
        if len(y) >= smooth:
            kernel = np.ones(smooth) / smooth
            bx.plot(t[smooth - 1:], np.convolve(np.nan_to_num(y), kernel, mode="valid"), label=label)
        elif len(y):
            bx.plot(t, y, label=label)
    bx.set(xlabel="ES iteration", ylabel=f"training scenarios (moving mean of {smooth})", title="training reward")
    bx.legend(fontsize=7)
    cx.plot(t, [h["alpha"] for h in history], color="tab:purple", label=r"$\alpha$ (soft-min)")
    cx.set(xlabel="ES iteration", ylabel=r"$\alpha$", title=r"schedules: $\alpha$ and $\eta$")
    ex = cx.twinx()
    ex.plot(t, [h["lr"] for h in history], color="tab:green", label=r"$\eta$ (step size)")
    ex.set(ylabel=r"$\eta$", yscale="log")
    cx.legend(handles=[*cx.get_lines(), *ex.get_lines()], fontsize=7, loc="center right")
    _save(fig, path)
