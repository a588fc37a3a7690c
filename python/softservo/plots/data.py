"""What the figures draw: the shape of their inputs, declared here as protocols.

The figures sit below the experiments that produce these results (a run's log, the theorem
check, the model/plant mismatch), so they name only the fields they read:
`softservo.experiments.RunLog`, `softservo.experiments.sweep.SweepResult` and
`softservo.experiments.mismatch.MismatchReport` satisfy them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np


class RunSeries(Protocol):
    """One servo run, step by step (`softservo.experiments.RunLog`)."""

    @property
    def step(self) -> np.ndarray:
        """Step numbers k."""
        ...

    @property
    def valid(self) -> np.ndarray:
        """Whether the markers were seen at each step."""
        ...

    @property
    def event(self) -> Sequence[str]:
        """Per step: "lost", "regained" or ""."""
        ...

    @property
    def metadata(self) -> Mapping[str, Any]:
        """The run's settings (controller, scene, cable names, ...)."""
        ...

    def __getitem__(self, name: str) -> np.ndarray:
        """A logged vector per step, e.g. ``"desired"``, ``"truth"``, ``"delta_a"``."""
        ...


class SweepRun(Protocol):
    """One closed-loop run of the theorem check."""

    @property
    def kp(self) -> float:
        """Gain."""
        ...

    @property
    def latency(self) -> int:
        """Measurement delay (steps)."""
        ...

    @property
    def stable(self) -> bool:
        """Observed stable."""
        ...

    @property
    def observed_rate(self) -> float:
        """Fitted error decay rate per step."""
        ...


class GainSweepResult(Protocol):
    """The theorem check (`softservo.experiments.sweep.SweepResult`)."""

    @property
    def points(self) -> Sequence[SweepRun]:
        """Every run."""
        ...

    @property
    def gamma(self) -> float:
        """‖I − JĴ⁺‖ at rest."""
        ...

    @property
    def theorem_bound(self) -> float | None:
        """2/(1+γ), None when γ >= 1."""
        ...

    @property
    def exact_bounds(self) -> Mapping[int, float]:
        """Largest stable kp of the frozen-Jacobian loop, by latency."""
        ...

    @property
    def jacobian(self) -> np.ndarray:
        """J of the robot at rest."""
        ...

    @property
    def model_jacobian(self) -> np.ndarray:
        """Ĵ of the model at rest."""
        ...


class MismatchSeries(Protocol):
    """Model against plant along commands (`softservo.experiments.mismatch.MismatchReport`)."""

    @property
    def commands(self) -> np.ndarray:
        """(n_steps, n_actuators) m."""
        ...

    @property
    def open_loop_error(self) -> np.ndarray:
        """‖y_plant − ŷ_model‖ per step (m)."""
        ...

    @property
    def rest_offset(self) -> float:
        """The same at rest (m)."""
        ...

    @property
    def gamma_steps(self) -> np.ndarray:
        """Steps at which γ was evaluated."""
        ...

    @property
    def gamma(self) -> np.ndarray:
        """γ at those steps."""
        ...
