"""Control of soft robots from a simulation-based predictor (paper sections III-V).

The public names, by file:

- `trajectories`: `Circle`, `Line`, `FigureEight`, `Excitation`, `Waypoints` (d_k per step, m).
- `laws`: eqs. (12), (13), the open-loop law and the switching blend (25).
- `allocation`, `limits`: the pseudo-inverse of eq. (11) and a QP that keeps cables taut.
- `gains`, `corrections`: fixed/adaptive gains, integral action, Jacobian correction.
- `predictor`: the model robot driven by controller 2, giving Ĵ(x̂).
- `controllers`: open-loop, closed-loop and switched controllers; `config` their settings.
- `switching`: the bound on a switch's transition (no faster than the path a period).
- `loop`: `ServoLoop`, which talks to a robot only through `RobotInterface`.
- `stability`: Theorem 1, the exact loop with latency (python-control); its figure is
  `softservo.plots.plot_stable_region`.
- `analytic`: a small analytic robot and plant for tests and examples.
"""

from softservo.control.allocation import (
    RCOND,
    ActuatorLoadState,
    AllocationResult,
    Allocator,
    BoundedAllocator,
    ConstrainedAllocation,
    InfeasibleAllocationError,
    PseudoInverseAllocation,
    pseudo_inverse,
)
from softservo.control.analytic import AnalyticPlant, AnalyticRobot
from softservo.control.config import ControllerConfig
from softservo.control.controllers import (
    CONTROLLERS,
    ClosedLoopController,
    Controller,
    OpenLoopController,
    SwitchedController,
    make_controller,
)
from softservo.control.corrections import BroydenCorrection, IntegralAction
from softservo.control.gains import AdaptiveGain, FixedGain, GainSchedule
from softservo.control.laws import (
    blended_command,
    controller1_allocation,
    controller1_increment,
    controller2_allocation,
    controller2_increment,
    fade_in_gain,
    feedforward_blended_command,
    tracking_request,
)
from softservo.control.limits import ActuatorLimits
from softservo.control.loop import ServoLoop
from softservo.control.predictor import (
    FreshJacobianModel,
    ModelRobot,
    ModelState,
    SimulationPredictor,
)
from softservo.control.records import StepOutcome, StepRecord, StepTimes
from softservo.control.stability import (
    StabilityReport,
    analyse,
    analyse_worst,
    loop_gain_matrix,
    loop_matrix,
    loop_system,
    max_stable_gain,
    mismatch_gamma,
    recommended_gain,
    spectral_radius,
    theorem1_bound,
)
from softservo.control.trajectories import (
    Circle,
    Excitation,
    FigureEight,
    Line,
    Trajectory,
    Waypoints,
    plane_basis,
)

__all__ = [
    "CONTROLLERS",
    "RCOND",
    "ActuatorLimits",
    "ActuatorLoadState",
    "AdaptiveGain",
    "AllocationResult",
    "Allocator",
    "AnalyticPlant",
    "AnalyticRobot",
    "BoundedAllocator",
    "BroydenCorrection",
    "Circle",
    "ClosedLoopController",
    "ConstrainedAllocation",
    "Controller",
    "ControllerConfig",
    "Excitation",
    "FigureEight",
    "FixedGain",
    "FreshJacobianModel",
    "GainSchedule",
    "InfeasibleAllocationError",
    "IntegralAction",
    "Line",
    "ModelRobot",
    "ModelState",
    "OpenLoopController",
    "PseudoInverseAllocation",
    "ServoLoop",
    "SimulationPredictor",
    "StabilityReport",
    "StepOutcome",
    "StepRecord",
    "StepTimes",
    "SwitchedController",
    "Trajectory",
    "Waypoints",
    "analyse",
    "analyse_worst",
    "blended_command",
    "controller1_allocation",
    "controller1_increment",
    "controller2_allocation",
    "controller2_increment",
    "fade_in_gain",
    "feedforward_blended_command",
    "loop_gain_matrix",
    "loop_matrix",
    "loop_system",
    "make_controller",
    "max_stable_gain",
    "mismatch_gamma",
    "plane_basis",
    "pseudo_inverse",
    "recommended_gain",
    "spectral_radius",
    "theorem1_bound",
    "tracking_request",
]
