"""The theorem check: sweep kp and latency in closed loop on the simulated robot.

For each (kp, latency) the closed loop (eq. (12) with the paper's controller 2) regulates
the robot from rest to a fixed point ``offset`` away, and the observed error decay is
compared with the frozen-Jacobian prediction (`softservo.control.stability`):

- e_k = ‖x_k − d‖ from the robot's ground truth, e_0 the initial offset;
- the run stops as *diverged* when e_k > ``diverge_factor`` e_0 or the simulation fails;
- the observed rate ρ̂ is exp(slope) of a least-squares line through the log of the
  error's envelope (its maximum over the next 10 steps) over the later half of the steps
  after the dead time and before the envelope first falls below a floor
  (`observed_rate`); run it without sensor noise, or give the noise as the floor;
- *observed stable* means: not diverged, ρ̂ < 1, and the final envelope below e_0 / 2 (a
  run that neither grows nor settles, e.g. a limit cycle where cables go slack at every
  overshoot, is not stable). Near the bound the error halves slowly (ρ = 0.99: 69 steps),
  so each run lasts at least ``steps`` and long enough for the *predicted* envelope to fall
  to a quarter (`run_length`, at most ``max_steps``): the prediction sets how long to watch,
  the verdict is the observation's. Within about 1 % of the bound a run still cannot tell.

The predicted spectral radius uses J of the robot and Ĵ of the model at rest
(`softservo.experiments.mismatch.rest_pair`), and Theorem 1's bound 2/(1+γ) is drawn beside
both.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from softservo import FemError
from softservo.control import (
    ClosedLoopController,
    ControllerConfig,
    Line,
    ServoLoop,
    loop_gain_matrix,
    max_stable_gain,
    spectral_radius,
    theorem1_bound,
)
from softservo.control.predictor import ModelRobot
from softservo.experiments.mismatch import rest_pair
from softservo.experiments.plant_factory import truth_of
from softservo.interface import SimulatedPlant

#: Steps of the sliding maximum that removes the error's oscillation before the fit.
ENVELOPE_WINDOW = 10
#: Longest run of the sweep (steps).
MAX_STEPS = 400
#: Gains tried, as fractions of the predicted exact bound at each latency.
DEFAULT_FRACTIONS = (0.5, 0.8, 0.9, 0.95, 1.05, 1.1, 1.25)


@dataclass(frozen=True)
class SweepPoint:
    """One closed-loop run of the sweep.

    Attributes
    ----------
    kp, latency : float, int
        Gain and measurement delay (steps).
    errors : numpy.ndarray
        e_k (m) for the steps run.
    observed_rate : float
        ρ̂ (see the module docstring).
    diverged : bool
        Stopped early because the error grew past the limit, or the simulation failed.
    predicted_rate : float
        Spectral radius of the frozen-Jacobian loop at rest.
    note : str
        Why a run stopped early.
    """

    kp: float
    latency: int
    errors: np.ndarray = field(repr=False)
    observed_rate: float
    diverged: bool
    predicted_rate: float
    note: str = ""

    @property
    def stable(self) -> bool:
        """Observed stable: not diverged, ρ̂ < 1 and the final envelope below e_0 / 2."""
        settled = envelope(self.errors)[-1] < 0.5 * self.errors[0]
        return not self.diverged and self.observed_rate < 1.0 and bool(settled)

    def to_dict(self) -> dict:
        """JSON-ready (errors in mm)."""
        return {
            "kp": self.kp,
            "latency": self.latency,
            "observed_stable": self.stable,
            "observed_rate": self.observed_rate,
            "predicted_rate": self.predicted_rate,
            "predicted_stable": self.predicted_rate < 1.0,
            "diverged": self.diverged,
            "initial_error_mm": float(self.errors[0] * 1e3),
            "final_error_mm": float(self.errors[-1] * 1e3),
            "steps": int(self.errors.size),
            "note": self.note,
        }


@dataclass(frozen=True)
class SweepResult:
    """All runs, and the predictions they are compared with.

    Attributes
    ----------
    points : list of SweepPoint
    gamma : float
        ‖I − JĴ⁺‖ at rest.
    theorem_bound : float or None
        2/(1+γ).
    exact_bounds : dict
        Largest stable kp of the frozen-Jacobian loop, by latency.
    jacobian, model_jacobian : numpy.ndarray
        J and Ĵ at rest.
    """

    points: list[SweepPoint]
    gamma: float
    theorem_bound: float | None
    exact_bounds: dict[int, float]
    jacobian: np.ndarray
    model_jacobian: np.ndarray

    def observed_bounds(self) -> dict[int, tuple[float | None, float | None]]:
        """By latency: (largest kp observed stable, smallest kp observed unstable)."""
        out = {}
        for d in sorted({p.latency for p in self.points}):
            pts = [p for p in self.points if p.latency == d]
            stable = [p.kp for p in pts if p.stable]
            unstable = [p.kp for p in pts if not p.stable]
            out[d] = (max(stable, default=None), min(unstable, default=None))
        return out

    def agreement(self) -> float:
        """Fraction of runs whose observed stability is the predicted one."""
        same = [p.stable == (p.predicted_rate < 1.0) for p in self.points]
        return float(np.mean(same)) if same else float("nan")


def envelope(errors: np.ndarray, window: int = ENVELOPE_WINDOW) -> np.ndarray:
    """max(e_k, ..., e_{k+window−1}) for every k with a full window (removes oscillation).

    Examples
    --------
    >>> envelope(np.array([4.0, 1.0, 3.0, 0.5, 2.0, 0.1]), 2).tolist()
    [4.0, 3.0, 3.0, 2.0, 2.0]
    """
    e = np.asarray(errors, dtype=np.float64)
    w = min(window, e.size)
    return np.lib.stride_tricks.sliding_window_view(e, w).max(axis=1)


def observed_rate(errors: np.ndarray, latency: int = 0, floor: float | None = None) -> float:
    """ρ̂ from e_k (see the module docstring).

    The error's `envelope` is fitted for k > ``latency`` (the dead time, when nothing can
    have changed yet) up to where it first falls below ``floor`` (default e_0 / 100: below
    it lie the solver's and the actuators' resolution, or the sensor noise), over the later
    half of those steps, so that the fit sees the slowest mode rather than the first
    transient.

    Examples
    --------
    >>> round(observed_rate(0.003 * 0.6 ** np.arange(30)), 6)
    0.6
    >>> round(observed_rate(0.003 * 1.1 ** np.arange(20)), 6)
    1.1
    """
    e = np.asarray(errors, dtype=np.float64)
    floor = e[0] / 100.0 if floor is None else floor
    env = envelope(e)
    below = np.flatnonzero(env < floor)
    end = int(below[0]) if below.size else env.size
    k = np.arange(min(latency + 1, max(end - 2, 0)), end)
    k = k[k.size // 2 :] if k.size >= 4 else k
    if k.size < 2:
        k = np.arange(0, min(2, e.size))  # decayed below the floor at once: e_1 / e_0
        return float(e[1] / e[0]) if e.size > 1 and e[0] > 0 else float("nan")
    slope = np.polyfit(k, np.log(env[k]), 1)[0]
    return float(np.exp(slope))


def run_length(steps: int, rho: float, latency: int, max_steps: int = MAX_STEPS) -> int:
    """Steps of one run: at least ``steps``, and enough for ρ^n to fall to 1/4 when ρ < 1.

    Examples
    --------
    >>> run_length(60, 0.5, 0), run_length(60, 0.992, 2), run_length(60, 1.1, 0)
    (60, 213, 60)
    """
    if not 0.0 < rho < 1.0:
        return steps
    needed = int(np.ceil(np.log(0.25) / np.log(rho))) + ENVELOPE_WINDOW + 10 * (latency + 1)
    return int(min(max(steps, needed), max_steps))


def regulation_errors(
    model: ModelRobot,
    plant: SimulatedPlant,
    kp: float,
    target: np.ndarray,
    steps: int,
    diverge_factor: float = 3.0,
) -> tuple[np.ndarray, bool, str]:
    """Run the closed loop towards the fixed ``target``; return e_k, diverged, and why."""
    controller = ClosedLoopController(model, ControllerConfig(kp=kp))
    loop = ServoLoop(plant, controller, Line(target, target, 1))
    errors = []
    e0 = None
    for _ in range(steps):
        e = float(np.linalg.norm(truth_of(plant) - target))
        errors.append(e)
        e0 = e if e0 is None else e0
        if e > diverge_factor * e0:
            return np.array(errors), True, f"error grew past {diverge_factor:g} x the initial"
        try:
            loop.step()
        except (FemError, ValueError) as exc:
            return np.array(errors), True, f"simulation failed: {exc}"
    return np.array(errors), False, ""


def gain_sweep(
    model: ModelRobot,
    plant_for: Callable[[int], SimulatedPlant],
    latencies: Iterable[int] = (0, 1, 2),
    fractions: Iterable[float] = DEFAULT_FRACTIONS,
    steps: int = 60,
    offset: Iterable[float] = (0.003, 0.0, 0.0),
    extra_gains: Iterable[float] = (),
    floor: float | None = None,
    progress: Callable[[str], None] | None = None,
    max_steps: int = MAX_STEPS,
) -> SweepResult:
    """Sweep kp at each latency around the predicted bound; compare observed and predicted.

    Parameters
    ----------
    model : ModelRobot
        The controller's model (reset for every run).
    plant_for : callable
        ``plant_for(latency)`` returns a fresh simulated robot at rest with that latency.
    latencies, fractions : iterables
        Delays, and gains as fractions of the predicted exact bound at each delay.
    steps : int
        Periods per run, at least (see `run_length`).
    offset : array_like
        Target minus the model's settled effector (m).
    extra_gains : iterable of float
        Further gains run at every latency (e.g. Theorem 1's bound, the paper's 0.5).
    floor : float, optional
        Error (m) below which samples are not fitted (`observed_rate`).
    progress : callable, optional
        Called with a short text after every run.
    max_steps : int
        Longest run.
    """
    rest = rest_pair(model, plant_for(0))
    jacobian, model_jacobian, gamma = rest.jacobian, rest.model_jacobian, rest.gamma
    target = np.array(model.effector_position(), dtype=np.float64) + np.asarray(offset, float)
    m = loop_gain_matrix(jacobian, model_jacobian)
    exact = {}
    points = []
    for d in latencies:
        exact[d] = max_stable_gain(m, d)
        gains = sorted({round(f * exact[d], 4) for f in fractions} | set(extra_gains))
        for kp in gains:
            predicted = spectral_radius(m, kp, d)
            n = run_length(steps, predicted, d, max_steps)
            errors, diverged, note = regulation_errors(model, plant_for(d), kp, target, n)
            point = SweepPoint(
                kp=kp,
                latency=d,
                errors=errors,
                observed_rate=observed_rate(errors, d, floor),
                diverged=diverged,
                predicted_rate=predicted,
                note=note,
            )
            points.append(point)
            if progress is not None:
                progress(
                    f"latency {d}, kp {kp:.3f}: observed ρ {point.observed_rate:.3f} "
                    f"({'stable' if point.stable else 'unstable'}), "
                    f"predicted {point.predicted_rate:.3f}"
                )
    model.reset()
    return SweepResult(points, gamma, theorem1_bound(gamma), exact, jacobian, model_jacobian)
