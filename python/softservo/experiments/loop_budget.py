"""The real-time budget of a hardware period: what each part took, the slack, the misses.

Every period of a run on hardware reads the newest marker frame, steps the controller (the
model's solve and Ĵ, then the control law and allocation) and does one bus transaction
(a sync write of the goals, a sync read of the present positions). `step_budget` gives the
step line's fields: ``marker_read_s``, ``model_s``, ``control_s`` (the controller apart
from the model), ``bus_write_s``, ``bus_read_s``, ``other_s`` (the rest of the send:
clamping, units, taking in the marker frames that arrived meanwhile), ``slack_s`` (the
period left over) and ``deadline_miss`` (no slack left). `budget_summary` gives the run's
p50 / p99 / max of each with the miss count and rate.

On a miss the late period is skipped, never queued (`SkippingPacer`): the next step starts
at the next tick of the period grid, so the goals written keep the period and no burst of
commands follows a slow step.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from softservo.experiments.log import STEPS_FILE
from softservo.experiments.realtime import Pacer

#: The step line's budget fields, in the period's order.
BUDGET_FIELDS = (
    "marker_read_s",
    "model_s",
    "control_s",
    "bus_write_s",
    "bus_read_s",
    "other_s",
    "slack_s",
)
#: What the loop does when a period's work outlasts it.
MISS_POLICY = (
    "skip the late period: the next step starts at the next tick of the period grid; "
    "commands are never queued"
)
#: A step that starts later than this fraction of a period after its tick skips to the next.
LATE_FRACTION = 0.25
_MODEL_PARTS = ("model_solve", "jacobian", "compliance")


def step_budget(
    times: Mapping[str, float], bus: Mapping[str, Any], period_s: float
) -> dict[str, Any]:
    """The budget fields of one hardware period.

    Parameters
    ----------
    times : mapping
        The step record's times (s): ``read``, ``control`` (which includes the model's
        ``model_solve``, ``jacobian``, ``compliance``) and ``send``.
    bus : mapping
        The robot's step log: ``bus_write_s``, ``bus_read_s``.
    period_s : float
        The control period (s).
    """
    model = sum(float(times.get(k, 0.0)) for k in _MODEL_PARTS)
    control = max(0.0, float(times.get("control", 0.0)) - model)
    write = float(bus.get("bus_write_s") or 0.0)
    read_back = float(bus.get("bus_read_s") or 0.0)
    send_rest = max(0.0, float(times.get("send", 0.0)) - write - read_back)
    used = float(times.get("read", 0.0)) + model + control + write + read_back + send_rest
    slack = period_s - used
    return {
        "marker_read_s": float(times.get("read", 0.0)),
        "model_s": model,
        "control_s": control,
        "bus_write_s": write,
        "bus_read_s": read_back,
        "other_s": send_rest,
        "slack_s": slack,
        "deadline_miss": bool(slack < 0.0),
    }


def _stats(values: Iterable[Any], scale: float = 1.0) -> dict[str, float] | None:
    """p50 / p99 / max of the finite values times ``scale`` (None without any)."""
    arr = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if arr.size == 0:
        return None
    arr = arr * scale
    p50, p99 = np.percentile(arr, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(arr.max())}


def read_step_lines(folder: str | Path) -> list[dict[str, Any]]:
    """The step lines of a run folder's ``steps.jsonl`` (a last line cut short is dropped)."""
    lines = []
    with open(Path(folder) / STEPS_FILE) as f:
        for text in f:
            try:
                lines.append(json.loads(text))
            except json.JSONDecodeError:
                break
    return lines


def budget_summary(lines: list[dict[str, Any]], period_s: float, skipped: int) -> dict[str, Any]:
    """p50 / p99 / max (ms) of every budget field, the misses and the policy.

    Parameters
    ----------
    lines : list of dict
        The run's step lines (with the `BUDGET_FIELDS` and ``deadline_miss``).
    period_s : float
        The control period (s).
    skipped : int
        Periods skipped after late steps (`SkippingPacer.skipped`).
    """
    misses = sum(bool(line.get("deadline_miss")) for line in lines)
    out: dict[str, Any] = {
        "period_ms": period_s * 1e3,
        "steps": len(lines),
        "deadline_misses": misses,
        "deadline_miss_rate": misses / len(lines) if lines else None,
        "periods_skipped": int(skipped),
        "miss_policy": MISS_POLICY,
    }
    for name in BUDGET_FIELDS:
        out[name.removesuffix("_s") + "_ms"] = _stats((line.get(name) for line in lines), 1e3)
    ages = _stats(line.get("model_age_periods") for line in lines)
    if ages is not None:  # the model stepped in the background
        out["model_age_periods"] = ages
    return out


class SkippingPacer:
    """Paces steps on a fixed period grid, skipping the ticks a late step has missed.

    Step k starts at its tick; a step that starts more than `LATE_FRACTION` of a period
    after its tick (the one before it overran) waits for the next tick on the grid
    instead, and the ticks passed count as skipped. Deadline misses are booked by
    `finish` as in `softservo.experiments.realtime.Pacer`, whose summary it also gives.

    Parameters
    ----------
    hz : float
        Control rate, > 0.
    clock, sleep : callables
        Time source and sleep (for tests).
    """

    def __init__(
        self,
        hz: float,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self._pacer = Pacer(hz, clock, sleep)
        self._clock, self._sleep = clock, sleep
        self.period = self._pacer.period
        self.hz = self._pacer.hz
        self.skipped = 0

    def wait(self) -> float:
        """Sleep until this step's tick (the next free one when late); return the sleep."""
        pacer = self._pacer
        now = self._clock()
        if pacer._t0 is not None:
            late = now - (pacer._t0 + pacer.k * self.period)
            if late > LATE_FRACTION * self.period:
                ahead = math.ceil(late / self.period)
                self.skipped += ahead
                pacer.k += ahead
        return pacer.wait()

    def finish(self, compute_s: float, loop_s: float) -> bool:
        """Book the step's compute and loop time; True on a deadline miss."""
        return self._pacer.finish(compute_s, loop_s)

    def summary(self) -> dict[str, Any]:
        """The pacer's summary plus the periods skipped."""
        out = self._pacer.summary()
        out["periods_skipped"] = self.skipped
        return out
