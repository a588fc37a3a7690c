"""Settings of the controllers, checked once.

The defaults are the paper's law, with one addition: the steps of a switch's transition are
bounded (``switch_bound``), which changes eq. (25) only where its step would move the robot
more than the path does in a period.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from softservo.control import _checks
from softservo.control.gains import AdaptiveGain

LOSS_MODES = ("converge", "carry")
MODEL_FEEDFORWARDS = ("none", "robot-increment")
SWITCH_BLENDS = ("paper", "feedforward")


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and options of `OpenLoopController`, `ClosedLoopController`, `SwitchedController`.

    Attributes
    ----------
    kp : float
        Controller 1's gain, eq. (12) (robot follows d).
    kps : float
        Controller 2's gain, eq. (13) (model follows the measured robot).
    kpo : float
        Gain of the model's own loop towards d in open loop (Fig. 1, and while lost).
    p : float
        Blend rate in (0, 1) at each switch, eq. (25) (see `laws.blended_command`).
    loss_mode : {"converge", "carry"} or None
        While markers are lost: "converge" (the paper) moves the robot's input to the
        model's input at rate p; "carry" (beyond the paper) applies the model's increments
        to the robot's own input, keeping the closed-loop correction gathered so far. None
        (the default): the scene's ``[control] loss_mode`` where a run takes its defaults
        from a scene (`ExperimentSpec.for_scene`), else "converge"; `mode_while_lost` is
        the mode in force.
    switch_blend : {"paper", "feedforward"}
        The converge blend: "paper" is eq. (25) as printed, δ_{k+1} = δ_k + p (δ^s_k +
        Δδ^s_k − δ_k) (`laws.blended_command`); "feedforward" (beyond the paper) passes the
        model's increment on whole, δ_{k+1} = δ_k + Δδ^s_k + p (δ^s_k − δ_k)
        (`laws.feedforward_blended_command`).
    return_blend : bool
        When markers return, fade controller 1's feedback in at rate p
        (`laws.fade_in_gain`) instead of applying kp e_k at once.
    switch_bound : bool
        Bound each step of a switch's transition (beyond the paper, `softservo.control.
        switching`): after a loss, the part of eq. (25)'s step beyond the path's feed-forward
        Ĵ⁺ (d_{k+1} − d_k); after a return, controller 1's feedback kp e_k. Each is scaled
        down so that its predicted effector motion stays within ``switch_step_limit``; where
        eq. (25) or the fade-in already stays within it, they run unchanged. False: eq. (25)
        and the fade alone.
    switch_step_limit : float, optional
        That limit (m per period). None: the path's own step that period, ‖d_{k+1} − d_k‖,
        at least `switching.MIN_SWITCH_STEP`.
    model_feedforward : {"none", "robot-increment"}
        Controller 2's feed-forward y_{k+1} − y_k: "none" is the paper's simplification
        u^s = −kps Ĵ⁺ e^s; "robot-increment" predicts it as Ĵ Δδ_k from the robot's own
        increment this step (beyond the paper: the model no longer lags the robot).
    adaptive_gain : AdaptiveGain, optional
        Replace kp by λ(‖e‖); clamped to ``kp_limit`` when that is set.
    kp_limit : float, optional
        Upper clamp of controller 1's gain (e.g. from `stability.analyse`).
    ki : float
        Integral gain (0 = off, the paper).
    integral_limit : float
        Anti-windup clamp of the integrated error (m).
    jacobian_correction : float
        Broyden rate β of the online correction of Ĵ from measured motion (0 = off).
    """

    kp: float = 0.5
    kps: float = 0.5
    kpo: float = 0.5
    p: float = 0.5
    loss_mode: str | None = None
    switch_blend: str = "paper"
    return_blend: bool = True
    switch_bound: bool = True
    switch_step_limit: float | None = None
    model_feedforward: str = "none"
    adaptive_gain: AdaptiveGain | None = None
    kp_limit: float | None = None
    ki: float = 0.0
    integral_limit: float = 0.01
    jacobian_correction: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp", "kps", "kpo", "integral_limit"):
            _checks.positive(name, getattr(self, name))
        _checks.open_unit("p", self.p)
        _checks.non_negative("ki", self.ki)
        beta = _checks.non_negative("jacobian_correction", self.jacobian_correction)
        if beta > 1.0:
            raise ValueError(f"jacobian_correction must be in [0, 1], got {beta:g}")
        if self.kp_limit is not None:
            _checks.positive("kp_limit", self.kp_limit)
        if self.switch_step_limit is not None:
            _checks.positive("switch_step_limit", self.switch_step_limit)
        if self.loss_mode is not None and self.loss_mode not in LOSS_MODES:
            raise ValueError(f"loss_mode must be one of {LOSS_MODES}, got {self.loss_mode!r}")
        if self.switch_blend not in SWITCH_BLENDS:
            raise ValueError(
                f"switch_blend must be one of {SWITCH_BLENDS}, got {self.switch_blend!r}"
            )
        if self.model_feedforward not in MODEL_FEEDFORWARDS:
            raise ValueError(
                f"model_feedforward must be one of {MODEL_FEEDFORWARDS}, "
                f"got {self.model_feedforward!r}"
            )
        if self.adaptive_gain is not None and not isinstance(self.adaptive_gain, AdaptiveGain):
            raise ValueError("adaptive_gain must be an AdaptiveGain or None")

    @property
    def mode_while_lost(self) -> str:
        """The loss mode in force: `loss_mode`, "converge" when it is None.

        >>> ControllerConfig().mode_while_lost, ControllerConfig(loss_mode="carry").mode_while_lost
        ('converge', 'carry')
        """
        return self.loss_mode or "converge"

    @property
    def is_paper_law(self) -> bool:
        """True when no option beyond the paper is on (the switch bound counts as one)."""
        return (
            self.mode_while_lost == "converge"
            and not self.switch_bound
            and self.switch_blend == "paper"
            and self.model_feedforward == "none"
            and self.adaptive_gain is None
            and self.ki == 0.0
            and self.jacobian_correction == 0.0
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings (for run logs)."""
        out = asdict(self)
        if self.adaptive_gain is not None:
            out["adaptive_gain"] = asdict(self.adaptive_gain)
        return out
