"""Picture of the model/plant mismatch along a command sequence (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from softservo.plots.common import new_figure, save
from softservo.plots.data import MismatchSeries


def plot_mismatch(report: MismatchSeries, path: str | Path, title: str | None = None) -> Path:
    """Save a two-panel PNG: open-loop error (mm) and γ over the steps.

    Parameters
    ----------
    report : MismatchSeries
        E.g. `softservo.experiments.mismatch.MismatchReport`.
    path : str or Path
        Output PNG.
    title : str, optional
        Figure title.

    Returns
    -------
    Path
        The file written.
    """
    fig = new_figure(9.0, 5.5)
    ax_err, ax_gamma = fig.subplots(2, 1, sharex=True)
    steps = np.arange(len(report.commands))
    err = report.open_loop_error * 1e3
    ax_err.plot(steps, err, color="tab:red", label="‖y_plant − ŷ_model‖")
    ax_err.axhline(report.rest_offset * 1e3, color="0.5", ls=":", label="at rest")
    ax_err.set_ylabel("open-loop error (mm)")
    ax_err.legend(loc="upper right")
    ax_err.grid(alpha=0.3)
    if len(report.gamma):
        ax_gamma.plot(report.gamma_steps, report.gamma, "o-", color="tab:blue", label="γ")
    ax_gamma.axhline(1.0, color="k", ls="--", lw=1, label="γ = 1 (Theorem 1 says nothing)")
    ax_gamma.set_ylim(0.0, max(1.1, float(np.max(report.gamma, initial=0.0)) * 1.1))
    ax_gamma.set_ylabel("γ = ‖I − J Ĵ⁺‖")
    ax_gamma.set_xlabel("step")
    ax_gamma.legend(loc="upper right")
    ax_gamma.grid(alpha=0.3)
    fig.suptitle(title or "Model against plant, same commands")
    return save(fig, Path(path))
