"""The bound on a switch's transition: no more unwanted motion per period than the path's step.

At a switch the switched controller moves the robot between two inputs: after a loss,
eq. (25) closes the gap δ^s − δ between the model's input and the robot's; after a return,
controller 1's feedback −kp e corrects the error gathered in open loop. Both steps are
geometric (a fraction p of the gap, a fraction of kp e), so the first one grows with the
gap, that is with the model's open-loop error: a robot whose model is 5 mm off in open loop
moves 2.5 mm in one period at p = 0.5. Eq. (25) is there to avoid such abrupt motion at
the switch (paper, section V); the bound makes that hold whatever the gap: the part r of a
transition step beyond the path's own feed-forward (Ĵ⁺ (d_{k+1} − d_k) after a loss,
d_{k+1} − d_k in controller 1's request after a return) is scaled down so that its
predicted effector motion, Ĵ r or kp e_k, is at most the limit.
The limit is the path's own step that period, ‖d_{k+1} − d_k‖ (a switch moves the robot
no faster than the path does), and at least `MIN_SWITCH_STEP` (a point path has no step).
Where the geometric step is within the limit the laws run unchanged.
"""

from __future__ import annotations

import numpy as np

from softservo.control.config import ControllerConfig

#: Smallest per-period limit of a transition (m): paths that stand still still switch.
MIN_SWITCH_STEP = 1e-4


def switch_limit(config: ControllerConfig, desired: np.ndarray, desired_next: np.ndarray) -> float:
    """Return the largest unwanted effector motion a transition step may add (m); inf if off.

    Parameters
    ----------
    config : ControllerConfig
        ``switch_bound`` off gives inf; ``switch_step_limit`` a fixed limit; else the path's
        step ‖d_{k+1} − d_k‖, at least `MIN_SWITCH_STEP`.
    desired, desired_next : numpy.ndarray
        d_k and d_{k+1} (m).

    Examples
    --------
    >>> switch_limit(ControllerConfig(), np.zeros(3), np.array([3e-4, 4e-4, 0.0]))
    0.0005
    >>> switch_limit(ControllerConfig(), np.zeros(3), np.zeros(3))
    0.0001
    """
    if not config.switch_bound:
        return float("inf")
    if config.switch_step_limit is not None:
        return float(config.switch_step_limit)
    return max(float(np.linalg.norm(desired_next - desired)), MIN_SWITCH_STEP)


def bounded_correction(
    jacobian: np.ndarray, correction: np.ndarray, limit: float
) -> tuple[np.ndarray, bool]:
    """Scale a cable correction r so that ‖Ĵ r‖ <= limit; return it and whether it was scaled.

    Parameters
    ----------
    jacobian : numpy.ndarray
        Ĵ, shape (n_effector_dofs, n_actuators).
    correction : numpy.ndarray
        r (m of cable), shape (n_actuators,).
    limit : float
        Largest predicted effector motion (m); inf leaves r as it is.

    Examples
    --------
    >>> r, scaled = bounded_correction(np.eye(2), np.array([3e-3, 4e-3]), 1e-3)
    >>> r.round(6).tolist(), scaled
    ([0.0006, 0.0008], True)
    """
    motion = float(np.linalg.norm(jacobian @ correction))
    if motion <= limit:
        return correction, False
    return correction * (limit / motion), True


def bounded_feedback_gain(gain: float, error_norm: float, limit: float) -> tuple[float, bool]:
    """Lower a feedback gain so that gain · ‖e‖ <= limit; return it and whether it was lowered.

    Examples
    --------
    >>> bounded_feedback_gain(0.25, 4e-3, 5e-4)
    (0.125, True)
    >>> bounded_feedback_gain(0.25, 1e-3, 5e-4)
    (0.25, False)
    """
    if gain * error_norm <= limit:
        return gain, False
    return limit / error_norm, True
