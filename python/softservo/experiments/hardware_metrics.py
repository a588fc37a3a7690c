"""The bus and marker timings of a run on hardware, from its step log.

Each step line of a hardware run carries ``bus_s`` (sync write + sync read), ``marker_age_s``
(how old the marker frame was when the controller used it) and, paced, ``deadline_miss``.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from softservo.experiments.log import STEPS_FILE, RunLog


def percentiles_ms(values: list[float]) -> dict[str, float] | None:
    """Median, 99th percentile and maximum in ms (None without values)."""
    arr = np.array([v for v in values if v is not None and np.isfinite(v)], dtype=np.float64)
    if arr.size == 0:
        return None
    p50, p99 = np.percentile(arr * 1e3, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(arr.max() * 1e3)}


def hardware_timings(log: RunLog) -> dict[str, Any]:
    """Bus round trip and marker age (ms percentiles), deadline misses per 1,000 steps."""
    lines = []
    with open(log.folder / STEPS_FILE) as f:
        for text in f:
            try:
                lines.append(json.loads(text))
            except json.JSONDecodeError:
                break  # a last line cut short
    misses = [bool(line.get("deadline_miss")) for line in lines]
    return {
        "bus_ms": percentiles_ms([line.get("bus_s") for line in lines]),
        "marker_age_ms": percentiles_ms([line.get("marker_age_s") for line in lines]),
        "commands_clamped": int(sum(bool(line.get("command_clamped")) for line in lines)),
        "deadline_misses_per_1000": 1000.0 * sum(misses) / len(misses) if misses else None,
    }
