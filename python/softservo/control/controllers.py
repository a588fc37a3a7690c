"""The three controllers of the paper: open loop (Fig. 1), closed loop (Fig. 2), switched (V).

Each owns a `SimulationPredictor` (the model robot) and the robot's current input δ, and
maps one measurement plus d_k, d_{k+1} to the next robot command and a `StepRecord`:

- `OpenLoopController`: the model runs controller 1 on itself towards d with gain kpo
  (Δδ^s = −Ĵ⁺(kpo(ŷ_k − d_k) + d_k − d_{k+1})); the robot receives the same input.
- `ClosedLoopController`: controller 1, eq. (12), on the robot with the model's Ĵ;
  controller 2, eq. (13), drives the model towards the measured y with gain kps.
- `SwitchedController`: closed loop while the markers are valid; while lost, the model's
  target switches from y to d (open loop, gain kpo) and the robot's input either converges
  to the model's at rate p (eq. (25), ``loss_mode="converge"``) or keeps its closed-loop
  offset and follows the model's increments (``loss_mode="carry"``); when the markers
  return, the model's target is y again and controller 1 resumes, its feedback faded in at
  rate p (``return_blend``). Both transitions move the robot, beyond the path's own
  feed-forward, by at most the path's step per period (``switch_bound``, `switching`).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from typing import ClassVar, TypedDict, Unpack

import numpy as np

from softservo.control import _checks
from softservo.control.allocation import (
    ActuatorLoadState,
    Allocator,
    BoundedAllocator,
    PseudoInverseAllocation,
    pseudo_inverse,
)
from softservo.control.config import ControllerConfig
from softservo.control.corrections import BroydenCorrection, IntegralAction
from softservo.control.laws import (
    blended_command,
    controller1_allocation,
    fade_in_gain,
    feedforward_blended_command,
)
from softservo.control.predictor import ModelRobot, ModelState, SimulationPredictor
from softservo.control.records import StepOutcome, StepRecord, StepTimes
from softservo.control.switching import bounded_correction, bounded_feedback_gain, switch_limit
from softservo.interface import Measurement

#: The return fade-in stops once the remaining fraction (1 − p)^(n+1) is below this.
_FADE_DONE = 1e-6


class Controller(ABC):
    """Common state and bookkeeping of the controllers.

    Parameters
    ----------
    model : ModelRobot
        The model robot (docs/contracts.md, "Model robot"); the controller resets it and owns it.
    config : ControllerConfig, optional
        Gains and options; the paper's law by default.
    allocator : Allocator, optional
        Turns controller 1's effector request into cable increments; the pseudo-inverse of
        eq. (11) by default, or `ConstrainedAllocation`.
    model_allocator : Allocator, optional
        The same for the model's increments. Default: the pseudo-inverse (eq. (13) as in
        the paper), whatever ``allocator`` is: the robot's displacement limits do not apply
        to the model's input, which differs from the robot's by the mismatch.
    initial_command : array_like, optional
        Cable displacements of robot and model at the start (m; default zeros).
    fresh_jacobian : bool or None
        See `SimulationPredictor`.
    """

    kind: ClassVar[str]

    def __init__(
        self,
        model: ModelRobot,
        config: ControllerConfig | None = None,
        allocator: Allocator | None = None,
        model_allocator: Allocator | None = None,
        initial_command: object = None,
        fresh_jacobian: bool | None = None,
    ) -> None:
        self.config = config if config is not None else ControllerConfig()
        if not isinstance(self.config, ControllerConfig):
            raise ValueError("config must be a ControllerConfig")
        self.allocator = allocator if allocator is not None else PseudoInverseAllocation()
        self.model_allocator = (
            model_allocator if model_allocator is not None else PseudoInverseAllocation()
        )
        self.predictor = SimulationPredictor(
            model, with_tension=True, fresh_jacobian=fresh_jacobian
        )
        self.reset(initial_command)

    @property
    def n_actuators(self) -> int:
        """Number of cables."""
        return self.predictor.n_actuators

    @property
    def n_effector_dofs(self) -> int:
        """Length of the effector vector."""
        return self.predictor.n_effector_dofs

    def reset(self, initial_command: object = None) -> None:
        """Model to rest, robot and model inputs to ``initial_command`` (zeros by default)."""
        n = self.predictor.n_actuators
        cmd = np.zeros(n) if initial_command is None else initial_command
        self.command = _checks.vector("initial_command", cmd, n)
        self.predictor.reset(self.command if initial_command is not None else None)
        cfg = self.config
        self.integral = IntegralAction(cfg.ki, cfg.integral_limit) if cfg.ki > 0 else None
        beta = cfg.jacobian_correction
        self.jacobian_correction = BroydenCorrection(beta) if beta > 0 else None
        self._last_seen: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._was_valid = True
        self._since_return: int | None = None
        self._return_bounded = False
        self._lost_for = 0  # periods of the current (or last) loss
        self._carry_offset = np.zeros(self.predictor.n_effector_dofs)
        self._k = 0

    def step(self, measurement: Measurement, desired: object, desired_next: object) -> StepRecord:
        """One control step: the next robot command (``record.delta_a``) and its record.

        Parameters
        ----------
        measurement : softservo.interface.Measurement
            y_k from the robot (its position is ignored when not valid).
        desired, desired_next : array_like
            d_k and d_{k+1} (m), shape (n_effector_dofs,).
        """
        t0 = time.perf_counter()
        n_e = self.n_effector_dofs
        d = _checks.vector("desired", desired, n_e)
        d_next = _checks.vector("desired_next", desired_next, n_e)
        valid = bool(measurement.valid)
        if valid:
            y = _checks.vector("measurement.position", measurement.position, n_e)
        else:
            y = np.full(n_e, np.nan)
        self.predictor.pop_times()
        before = self.predictor.state()
        out = self._step(y, valid, d, d_next, before)
        times = self.predictor.pop_times()
        record = StepRecord(
            step=self._k,
            time=float(measurement.time),
            mode=out.mode,
            event=out.event,
            valid=valid,
            desired=d,
            desired_next=d_next,
            measured=y,
            model_effector=before.effector,
            delta_a=self.command.copy(),
            delta_a_model=self.predictor.command.copy(),
            model_tension=before.tension
            if before.tension is not None
            else np.full(self.n_actuators, np.nan),
            kp=out.kp,
            model_gain=out.model_gain,
            residual=out.residual,
            active_constraints=out.active_constraints,
            times=StepTimes(
                control=time.perf_counter() - t0,
                model_solve=times.solve,
                jacobian=times.jacobian,
                compliance=times.compliance,
                allocation=out.allocation_seconds,
            ),
        )
        self._k += 1
        self._was_valid = valid
        return record

    def accept_sent(self, sent: np.ndarray) -> None:
        """Take what the robot sent (after its range and speed clamps) as the robot's input.

        The loop calls it when the robot clamped the command: the next step then starts
        from the input the robot really has, so a cable held at a limit does not wind up
        (its command stays at the limit and the error bounded).
        """
        self.command = _checks.vector("sent", sent, self.n_actuators).copy()

    @abstractmethod
    def _step(
        self, y: np.ndarray, valid: bool, d: np.ndarray, d_next: np.ndarray, st: ModelState
    ) -> StepOutcome:
        """Update self.command and the model; return what the law did."""

    # The two halves every controller combines.
    def _closed_loop(
        self,
        y: np.ndarray,
        d: np.ndarray,
        d_next: np.ndarray,
        st: ModelState,
        fade: int | None,
        event: str = "",
    ) -> StepOutcome:
        """Run controller 1 on the robot (eq. (12)) and controller 2 on the model (eq. (13))."""
        cfg = self.config
        e = y - d
        kp = self._gain(float(np.linalg.norm(e)))
        returning = False
        if fade is not None:
            kp = self._return_gain(kp, fade, float(np.linalg.norm(e)), d, d_next)
            returning = cfg.return_blend or self._return_bounded
        integral = self.integral.request(e) if self.integral is not None else None
        jac = st.jacobian
        if self.jacobian_correction is not None:
            self._learn_jacobian(y)
            jac = self.jacobian_correction.corrected(st.jacobian)
        res = controller1_allocation(
            jac, y, d, d_next, kp, self.allocator, self._robot_actuator_state(st), integral
        )
        # Controller 2: the model follows the measured robot; feed-forward y_{k+1} − y_k is
        # unknown (paper: dropped) or predicted from the robot's own increment.
        y_next = y + jac @ res.increment if cfg.model_feedforward == "robot-increment" else None
        res_s = self.predictor.allocate_following(self.model_allocator, y, cfg.kps, y_next)
        self._last_seen = (y.copy(), self.command.copy(), st.jacobian)
        self.command = self.command + res.increment
        self.predictor.advance(res_s.increment)
        return StepOutcome(
            # after a regain, until controller 1's feedback is faded back in (return_blend)
            # and within the switch bound
            mode="blending" if returning else "closed-loop",
            model_gain=cfg.kps,
            kp=kp,
            residual=res.residual,
            active_constraints=res.active,
            allocation_seconds=res.seconds + res_s.seconds,
            event=event,
        )

    def _return_gain(
        self, kp: float, n: int, error_norm: float, d: np.ndarray, d_next: np.ndarray
    ) -> float:
        """Controller 1's gain n steps after the markers returned: faded in, then bounded."""
        cfg = self.config
        if cfg.return_blend:
            kp = fade_in_gain(kp, cfg.p, n)
        # the correction of the error gathered while lost: at most the switch limit a period
        kp, self._return_bounded = bounded_feedback_gain(
            kp, error_norm, switch_limit(cfg, d, d_next)
        )
        return kp

    def _robot_actuator_state(self, st: ModelState) -> ActuatorLoadState:
        """Return the allocator's view of the robot: its input, and the model's tension there.

        The robot's input δ differs from the model's δ^s (controller 2 matches effectors, not
        inputs). The model's tension prediction at the robot's input is, linearised for
        displacement-controlled cables, λ^s + Waa⁻¹ (δ − δ^s): exact to first order when
        model and robot agree, and a prediction (with the model's error) when they do not.
        """
        if st.tension is None or st.actuator_compliance is None:
            return ActuatorLoadState(self.command)
        shift = np.linalg.solve(st.actuator_compliance, self.command - st.command)
        return ActuatorLoadState(self.command, st.tension + shift, st.actuator_compliance)

    def _model_open_loop(self, d: np.ndarray, d_next: np.ndarray) -> tuple[np.ndarray, float]:
        """Return the model's increment towards d (Fig. 1), not yet applied, and its time."""
        res_s = self.predictor.allocate_towards(self.model_allocator, d, self.config.kpo, d_next)
        return res_s.increment, res_s.seconds

    def _gain(self, error_norm: float) -> float:
        cfg = self.config
        kp = cfg.adaptive_gain(error_norm) if cfg.adaptive_gain is not None else cfg.kp
        return min(kp, cfg.kp_limit) if cfg.kp_limit is not None else kp

    def _learn_jacobian(self, y: np.ndarray) -> None:
        """Broyden update from the motion since the previous valid step."""
        if self._last_seen is None or self.jacobian_correction is None:
            return
        y_prev, cmd_prev, jac_prev = self._last_seen
        self.jacobian_correction.update(jac_prev, self.command - cmd_prev, y - y_prev)


class OpenLoopController(Controller):
    """Fig. 1: the model tracks d in closed loop on itself; the robot gets the same input.

    Examples
    --------
    >>> from softservo.control.analytic import AnalyticRobot
    >>> from softservo.interface import Measurement
    >>> ctrl = OpenLoopController(AnalyticRobot())
    >>> rec = ctrl.step(Measurement(0.0, np.full(3, np.nan), False),
    ...                 [0.001, 0.0, 0.1], [0.001, 0.0, 0.1])
    >>> bool(np.allclose(rec.delta_a, rec.delta_a_model)), rec.mode
    (True, 'open-loop')
    """

    kind = "open-loop"

    def _step(
        self, y: np.ndarray, valid: bool, d: np.ndarray, d_next: np.ndarray, st: ModelState
    ) -> StepOutcome:
        inc, secs = self._model_open_loop(d, d_next)
        self.command = self.predictor.advance(inc)
        return StepOutcome("open-loop", self.config.kpo, allocation_seconds=secs)


class ClosedLoopController(Controller):
    """Fig. 2: controller 1 on the robot with the predictor's Ĵ, controller 2 on the model.

    Without a valid measurement it holds robot and model inputs (mode "hold"); use
    `SwitchedController` when markers may be lost.
    """

    kind = "closed-loop"

    def _step(
        self, y: np.ndarray, valid: bool, d: np.ndarray, d_next: np.ndarray, st: ModelState
    ) -> StepOutcome:
        if not valid:
            return StepOutcome("hold", self.config.kps)
        return self._closed_loop(y, d, d_next, st, fade=None)


class SwitchedController(Controller):
    """Section V: closed loop while the markers are seen, open loop while they are lost."""

    kind = "switched"

    def _step(
        self, y: np.ndarray, valid: bool, d: np.ndarray, d_next: np.ndarray, st: ModelState
    ) -> StepOutcome:
        cfg = self.config
        if valid:
            event = "" if self._was_valid else "regained"
            if event and (cfg.return_blend or cfg.switch_bound):
                self._since_return = 0
            out = self._closed_loop(y, d, d_next, st, fade=self._since_return, event=event)
            if self._since_return is not None:
                self._since_return += 1
                faded = (
                    not cfg.return_blend or (1.0 - cfg.p) ** (self._since_return + 1) < _FADE_DONE
                )
                # the bound pulls back what drifted while lost, at least one period per
                # period lost: past that a robot whose closed-loop error stays above it
                # (noise, a fast path) would keep a lowered gain for good
                if faded and (not self._return_bounded or self._since_return > self._lost_for):
                    self._since_return = None
            return out
        event = "lost" if self._was_valid else ""
        self._lost_for = 1 if event else self._lost_for + 1
        if event:
            # carry: the model keeps its offset to the robot at the loss, so its increments
            # are the robot's, without the model's own catch-up towards d. The robot now is
            # predicted from the last reading y_L and the input sent since: y_L + Ĵ (δ − δ_L).
            self._carry_offset = np.zeros_like(d)
            if cfg.mode_while_lost == "carry" and self._last_seen is not None:
                y_seen, cmd_seen, jac_seen = self._last_seen
                robot_now = y_seen + jac_seen @ (self.command - cmd_seen)
                self._carry_offset = st.effector - robot_now
        self._last_seen = None  # no Broyden update across a loss
        self._since_return = None
        offset = self._carry_offset
        inc, secs = self._model_open_loop(d + offset, d_next + offset)
        if cfg.mode_while_lost == "converge":
            self.command = self._converged_command(inc, st, d, d_next)
        else:
            self.command = self.command + inc
        self.predictor.advance(inc)
        return StepOutcome("open-loop", cfg.kpo, allocation_seconds=secs, event=event)

    def _converged_command(
        self, inc: np.ndarray, st: ModelState, d: np.ndarray, d_next: np.ndarray
    ) -> np.ndarray:
        """The robot's next input while lost in converge mode: eq. (25) (or its variant)."""
        cfg = self.config
        blend = blended_command if cfg.switch_blend == "paper" else feedforward_blended_command
        command = blend(self.command, st.command, inc, cfg.p)
        # the blend's step beyond the path's feed-forward Ĵ⁺ (d_{k+1} − d_k): at most the
        # switch limit (in steady open loop that part is the model's catch-up, about 0)
        along = pseudo_inverse(st.jacobian) @ (d_next - d)
        extra, scaled = bounded_correction(
            st.jacobian, command - self.command - along, switch_limit(cfg, d, d_next)
        )
        if scaled:
            command = self.command + along + extra
        if isinstance(self.allocator, BoundedAllocator):
            lower, upper, _ = self.allocator.limits.bounds(self.n_actuators)
            command = np.clip(command, lower, upper)
        return command


class ControllerOptions(TypedDict, total=False):
    """The keyword arguments of a controller after its model, config and allocator."""

    model_allocator: Allocator | None
    initial_command: object
    fresh_jacobian: bool | None


CONTROLLERS: dict[str, type[Controller]] = {
    c.kind: c for c in (OpenLoopController, ClosedLoopController, SwitchedController)
}


def make_controller(
    kind: str,
    model: ModelRobot,
    config: ControllerConfig | None = None,
    allocator: Allocator | None = None,
    **options: Unpack[ControllerOptions],
) -> Controller:
    """Build the controller named ``kind`` ("open-loop", "closed-loop" or "switched").

    ``options`` are the controller's other keyword arguments (`ControllerOptions`).
    """
    cls = CONTROLLERS.get(kind)
    if cls is None:
        raise ValueError(f"controller must be one of {sorted(CONTROLLERS)}, got {kind!r}")
    return cls(model, config, allocator, **options)
