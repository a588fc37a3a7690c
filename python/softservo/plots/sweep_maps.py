"""Maps of a ``softservo sweep``: error and verdict over kp × latency and kp × mismatch.

Each map has one cell per (kp, y) value; runs that differ in the other axes (seed, noise,
...) share a cell: the error drawn is their median ``mean_error_mm``, the verdict their
share of observed-stable runs. On every row the exact frozen-loop bound is a black bar and
Theorem 1's bound 2/(1+γ) a dashed blue bar (the smallest of the cell's runs: the bound
that holds for all of them). Theorem 1 ignores measurement delay: with latency > 0 its
bar is drawn as the theorem states it, which the exact bound shows to be optimistic.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm

from softservo.plots.common import new_figure, save

#: Mismatch axes drawn against kp, with the label of a value.
MISMATCH_AXES: dict[str, tuple[str, Callable[[Any], str]]] = {
    "modulus_scale": ("plant Young's modulus / model's", lambda v: f"{v:g}"),
    "attach_offset": ("attachment offset (mm)", lambda v: ",".join(f"{x:g}" for x in v)),
}
FAILED = ("failed", "diverged")


def plot_sweep_maps(rows: Sequence[dict[str, Any]], folder: str | Path) -> list[Path]:
    """Write the maps the rows allow into ``folder``; return the PNG paths.

    ``map_kp_latency.png`` when kp or the latency takes several values, and
    ``map_kp_<axis>.png`` for each mismatch axis (`MISMATCH_AXES`) with several values.
    """
    folder = Path(folder)
    out = []
    if _distinct(rows, "kp") > 1 or _distinct(rows, "effective_latency") > 1:
        out.append(
            _draw(
                rows,
                "effective_latency",
                "measurement latency (steps)",
                str,
                folder / "map_kp_latency.png",
            )
        )
    for key, (label, text) in MISMATCH_AXES.items():
        if _distinct(rows, key) > 1:
            out.append(_draw(rows, key, label, text, folder / f"map_kp_{key}.png"))
    return out


def _distinct(rows: Sequence[dict[str, Any]], key: str) -> int:
    return len({_hashable(r.get(key)) for r in rows if r.get(key) is not None})


def _hashable(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _draw(
    rows: Sequence[dict[str, Any]],
    y_key: str,
    y_label: str,
    text: Callable[[Any], str],
    path: Path,
) -> Path:
    cells: dict[tuple[float, Any], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        if r.get("kp") is not None and r.get(y_key) is not None:
            cells[(float(r["kp"]), _hashable(r[y_key]))].append(r)
    y_values = sorted({y for _, y in cells})
    y_pos = {y: i for i, y in enumerate(y_values)}
    fig = new_figure(13.0, 1.6 + 0.75 * max(3, len(y_values)))
    ax_err, ax_ok = fig.subplots(1, 2, sharey=True)
    _error_panel(fig, ax_err, cells, y_pos)
    _verdict_panel(ax_ok, cells, y_pos)
    for ax in (ax_err, ax_ok):
        _bounds(ax, cells, y_pos)
        ax.set_yticks(range(len(y_values)), [text(y) for y in y_values])
        ax.set_ylim(-0.6, len(y_values) - 0.4)
        ax.set_xlabel("kp")
        ax.grid(True, axis="x", alpha=0.3)
    ax_err.set_ylabel(y_label)
    ax_ok.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    n = sum(len(v) for v in cells.values())
    fig.suptitle(f"sweep: {n} runs over kp × {y_label}")
    return save(fig, path)


def _error_panel(fig: Any, ax: Axes, cells: dict, y_pos: dict) -> None:
    xs, ys, errs, fx, fy = [], [], [], [], []
    for (kp, y), runs in cells.items():
        values = [r["mean_error_mm"] for r in runs if r.get("mean_error_mm") is not None]
        values = [v for v in values if np.isfinite(v) and v > 0]
        if values and not all(r.get("verdict") in FAILED for r in runs):
            xs.append(kp)
            ys.append(y_pos[y])
            errs.append(float(np.median(values)))
        else:
            fx.append(kp)
            fy.append(y_pos[y])
    if errs:
        norm = LogNorm(vmin=min(errs), vmax=max(max(errs), min(errs) * 1.01))
        sc = ax.scatter(xs, ys, c=errs, norm=norm, cmap="viridis", marker="s", s=260)
        fig.colorbar(sc, ax=ax, label="median mean error robot − desired (mm)")
    if fx:
        ax.scatter(fx, fy, marker="s", s=260, facecolor="0.85", edgecolor="0.4", hatch="///")
    ax.set_title("tracking error (hatched: no finished run)")


def _verdict_panel(ax: Axes, cells: dict, y_pos: dict) -> None:
    styles = {
        "all stable": ("o", "tab:green"),
        "some stable": ("D", "tab:orange"),
        "none stable": ("x", "tab:red"),
        "failed or diverged": ("^", "0.4"),
    }
    groups: dict[str, list[tuple[float, int]]] = defaultdict(list)
    for (kp, y), runs in cells.items():
        share = np.mean([bool(r.get("observed_stable")) for r in runs])
        if all(r.get("verdict") in FAILED for r in runs):
            name = "failed or diverged"
        elif share == 1.0:
            name = "all stable"
        else:
            name = "some stable" if share > 0 else "none stable"
        groups[name].append((kp, y_pos[y]))
    for name, (marker, colour) in styles.items():
        if groups.get(name):
            x, yy = zip(*groups[name], strict=True)
            ax.plot(x, yy, marker, color=colour, ms=9, mew=2, ls="none", label=f"observed: {name}")
    ax.set_title("observed verdict")


def _bounds(ax: Axes, cells: dict, y_pos: dict) -> None:
    """The exact bound and Theorem 1's on every row (the smallest of the row's runs)."""
    exact: dict[int, float] = {}
    theorem: dict[int, float] = {}
    for (_, y), runs in cells.items():
        i = y_pos[y]
        for r in runs:
            if r.get("exact_bound") is not None:
                exact[i] = min(exact.get(i, np.inf), float(r["exact_bound"]))
            if r.get("theorem1_bound") is not None:
                theorem[i] = min(theorem.get(i, np.inf), float(r["theorem1_bound"]))
    for n, (i, b) in enumerate(sorted(exact.items())):
        ax.plot([b, b], [i - 0.42, i + 0.42], "k-", lw=2.5, label="exact bound" if n == 0 else None)
    for n, (i, b) in enumerate(sorted(theorem.items())):
        ax.plot(
            [b, b],
            [i - 0.42, i + 0.42],
            "--",
            color="tab:blue",
            lw=2,
            label="Theorem 1: 2/(1+γ)" if n == 0 else None,
        )
