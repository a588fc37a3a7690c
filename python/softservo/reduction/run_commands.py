"""Training commands read from logged runs: a basis trained where the robot's runs go.

Sampling the command box suits a robot whose box is its workspace (the Diamond, the
Finger). The Trunk's is not: most of its 8-cable box folds the body, and a basis trained on
the rest is far from the full model where runs go (docs/reduction.md, "The Trunk"). A
basis trained on the commands of runs instead (every `DEFAULT_EVERY`-th command the model
was given, ``delta_a_model`` of ``steps.jsonl``) fits those states, and the commands half
way between consecutive training ones are its held-out check (`midpoint_commands`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from softservo.toml_check import SceneError

#: Every how many logged steps a command is taken for training.
DEFAULT_EVERY = 10
#: The command of the model a step line logs (m, one per cable).
COMMAND_KEY = "delta_a_model"


def steps_file(run: str | Path) -> Path:
    """The ``steps.jsonl`` of a run folder (or the file itself)."""
    path = Path(run)
    return path / "steps.jsonl" if path.is_dir() else path


def read_run_commands(run: str | Path, n_cables: int, every: int = DEFAULT_EVERY) -> np.ndarray:
    """Every `every`-th model command of a run's ``steps.jsonl`` (m), shape (N, n_cables).

    Raises
    ------
    SceneError
        If the file is missing, a line is not JSON or lacks ``delta_a_model``, a command has
        another number of cables or a value that is not finite (naming the file and line),
        or the file holds no command.
    """
    path = steps_file(run)
    if every < 1:
        raise SceneError(f"every must be >= 1, got {every}")
    if not path.is_file():
        raise SceneError(f"{path}: no such run log (a run folder holds steps.jsonl)")
    rows = []
    with path.open(encoding="utf-8", errors="replace") as lines:
        for number, line in enumerate(lines, start=1):
            if line.strip() and (number - 1) % every == 0:
                rows.append(_command(line, path, number, n_cables))
    if not rows:
        raise SceneError(f"{path}: the run logged no step")
    return np.array(rows)


def _command(line: str, path: Path, number: int, n_cables: int) -> list[float]:
    where = f"{path}:{number}"
    try:
        record = json.loads(line)
    except ValueError as exc:
        raise SceneError(f"{where}: not a JSON line ({exc.args[0]})") from None
    value = record.get(COMMAND_KEY) if isinstance(record, dict) else None
    if not isinstance(value, list):
        raise SceneError(f"{where}: no {COMMAND_KEY} list (is it a softservo run's steps.jsonl?)")
    if len(value) != n_cables:
        raise SceneError(
            f"{where}: {COMMAND_KEY} has {len(value)} values, the scene {n_cables} cables "
            "(a run of another robot?)"
        )
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value):
        raise SceneError(f"{where}: {COMMAND_KEY} holds a value that is not a finite number")
    return [float(v) for v in value]


def midpoint_commands(commands: np.ndarray, n: int) -> np.ndarray:
    """`n` commands half way between consecutive ones of ``commands``, evenly spread.

    The held-out check of a basis trained on runs: states on the runs' way that its training
    did not see.

    Examples
    --------
    >>> midpoint_commands(np.array([[0.0], [2.0], [4.0], [6.0]]), 2)
    array([[1.],
           [5.]])
    """
    mids = 0.5 * (commands[1:] + commands[:-1])
    if len(mids) == 0:
        return mids
    picks = np.unique(np.linspace(0, len(mids) - 1, min(n, len(mids))).round().astype(int))
    return mids[picks]
