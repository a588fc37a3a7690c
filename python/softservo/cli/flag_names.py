"""The one place the command line names the library's settings by its options.

The library's errors name a setting by its key (`softservo.errors.KeyedError`: ``loss``,
``blend_above``), as Python, scene and campaign files know it. Each command sets some of
those keys through options; `error_text` renders an error with them, so ``softservo run
--loss 5`` is told about ``--loss`` while `softservo.experiments.parse_loss` says ``loss``.
A key a command has no option for keeps its name.
"""

from __future__ import annotations

from collections.abc import Mapping

from softservo.errors import KeyedError

#: The run's settings (`softservo.experiments.ExperimentSpec`, its path and gains) and the
#: run folder (``run_experiment(out=...)``).
_RUN = {
    "controller": "--controller",
    "steps": "--steps",
    "loss": "--loss",
    "sensor": "--sensor",
    "seed": "--seed",
    "allocation": "--allocation",
    "settle_steps": "--settle",
    "realtime_hz": "--realtime",
    "radius": "--radius",
    "period_steps": "--period",
    "lift": "--lift",
    "plane": "--plane",
    "normal": "--normal",
    "centre": "--centre",
    "axes": "--axes",
    "kp": "--kp",
    "kpo": "--kpo",
    "kps": "--kps",
    "p": "--p",
    "latency": "--latency",
    "loss_mode": "--loss-mode",
    "switch_blend": "--switch-blend",
    "switch_step_limit": "--switch-step",
    "model_feedforward": "--model-feedforward",
    "out": "--out",
    "model_order": "--model-order",
    "model_file": "--model",
    "robot_file": "--robot",
    "rate_hz": "--rate",
}
#: The offline reduction (`softservo.reduction.ReduceOptions`), its local bases
#: (`softservo.reduction.local_build.LocalOptions`, `LocalBasis`) and the snapshot file.
_REDUCE = {
    "samples": "--samples",
    "max_tension": "--max-tension",
    "train_commands": "--from-run",
    "ecsw_tangent_states": "--ecsw-tangent-states",
    "modes": "--modes",
    "max_modes": "--max-modes",
    "faces": "--faces",
    "ecsw_tol": "--ecsw-tol",
    "j_tol": "--j-tol",
    "seed": "--seed",
    "snapshots": "--snapshots",
    "regions": "--regions",
    "per_region": "--region-samples",
    "ecsw_samples": "--region-ecsw-samples",
    "choice": "--region-choice",
    "neighbours": "--region-neighbours",
    "error_samples": "--region-error-samples",
    "error_faces": "--region-error-faces",
    "blend": "--region-blend",
    "blend_above": "--region-blend-above",
    "hysteresis": "--hysteresis",
}

#: Per command: setting key -> the option that sets it (`tests/test_library_strings.py`
#: checks that every option exists).
FLAGS: dict[str, dict[str, str]] = {
    "run": _RUN,
    "reduce": _REDUCE,
    # the reduced model a benchmark builds itself (`ReduceOptions`)
    "bench": {"samples": "--reduce-samples", "modes": "--reduce-modes"},
    "emulate": {
        "loss": "--loss",
        "fault": "--fault",
        "serial": "--serial",
        "seed": "--seed",
        "sensor": "--sensor",
    },
}


def flag_names(command: str) -> Mapping[str, str]:
    """The options of ``command`` by the keys they set (empty for a command without any)."""
    return FLAGS.get(command, {})


def error_text(command: str, err: BaseException) -> str:
    """``err``'s message with the settings it names as ``command``'s options.

    A keyed error the command caught and re-raised in its own words (``CliError(str(exc))``,
    ``f"{exc} (nothing moved)"``) is its cause or context: its text is renamed where the
    message quotes it.

    Examples
    --------
    >>> from softservo.experiments import parse_loss
    >>> try:
    ...     parse_loss("5")
    ... except ValueError as exc:
    ...     print(error_text("run", exc))
    --loss interval '5' is not START:STOP with whole step numbers (e.g. 100:120,350:600)
    """
    names = flag_names(command)
    text = str(err)
    seen: set[int] = set()
    current: BaseException | None = err
    while current is not None and id(current) not in seen:
        seen.add(id(current))
        if isinstance(current, KeyedError) and current.template:
            text = text.replace(str(current), current.message(names))
        current = current.__cause__ or current.__context__
    return text


__all__ = ["FLAGS", "error_text", "flag_names"]
