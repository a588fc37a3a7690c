"""The reduced bases shipped for the built-in robots (``meshes/reduced/NAME.npz``).

`scripts/build_reduced_bases.py` builds them from the built-in scenes; each carries the
fingerprint of the scene it was sampled from (`softservo.reduction.fingerprint`), so a scene
changed since is detected when the basis is matched to it (`match_shipped`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from softservo.builtin import BUILTIN_SCENES, meshes_dir
from softservo.reduction.basis_file import is_local_file, load_basis
from softservo.reduction.fingerprint import mismatches, scene_fingerprint
from softservo.scene import Scene
from softservo.toml_check import SceneError

#: Folder of the shipped bases, inside the built-in meshes folder.
SHIPPED_FOLDER = "reduced"
#: The command that rebuilds a shipped basis (NAME: the built-in scene).
REBUILD_COMMAND = "python scripts/build_reduced_bases.py {name}"
#: The `ReduceOptions` a basis of a built-in robot is built with where they differ from the
#: defaults. The Trunk's is trained on its default run's commands (`SHIPPED_TRAINING_RUNS`),
#: with a tighter ECSW that also fits the tangents: most of its 8-cable box folds the body,
#: and a basis of the box within a tension bound was 100-200% off in J where runs go
#: (docs/reduction.md, "The Trunk").
SHIPPED_OPTIONS: dict[str, dict[str, float | int]] = {
    "trunk": {"modes": 40, "ecsw_tol": 1e-3, "ecsw_tangent_states": 10},
}
#: Built-in robots whose basis is trained on the commands of their default closed-loop run
#: on the simulated robot (``softservo run NAME --steps N``), every `run_commands`
#: DEFAULT_EVERY-th, instead of on the command box: NAME -> N.
SHIPPED_TRAINING_RUNS: dict[str, int] = {"trunk": 300}
#: Seed of the points a shipped basis is checked at (its training uses seed 0).
HELD_OUT_SEED = 1000


def shipped_basis_path(name: str) -> Path | None:
    """Where the shipped basis of built-in scene ``name`` is, or None (no such file).

    Parameters
    ----------
    name : str
        A built-in scene name (``"diamond"``, ``"trunk"``, ``"finger"``); any other name
        gives None.
    """
    if name not in BUILTIN_SCENES:
        return None
    try:
        path = meshes_dir() / SHIPPED_FOLDER / f"{name}.npz"
    except SceneError:
        return None
    return path if path.is_file() else None


@dataclass(frozen=True)
class BasisMatch:
    """Whether a basis file fits a scene.

    Attributes
    ----------
    path : Path
        The basis file.
    matches : bool
        True when every fingerprinted part equals the scene's.
    differs : tuple of str
        The parts that differ (mesh, material, fixed, gravity, cables, effectors).
    built_from : str
        The scene name recorded in the file.
    """

    path: Path
    matches: bool
    differs: tuple[str, ...]
    built_from: str


def match_basis(scene: Scene, path: str | Path) -> BasisMatch:
    """Compare the fingerprint of the basis at ``path`` with ``scene``'s.

    Raises
    ------
    SceneError
        If the file is missing or not a reduced model file (the message names it).
    """
    path = Path(path)
    if is_local_file(path):
        from softservo.reduction.local_file import load_local

        first = load_local(path).parts[0]
        fingerprint, built_from = first.fingerprint, first.scene_name
    else:
        basis = load_basis(path)
        fingerprint, built_from = basis.fingerprint, basis.scene_name
    bad = mismatches(scene_fingerprint(scene, scene.load_mesh()), fingerprint)
    return BasisMatch(path, not bad, tuple(bad), built_from)


def rebuild_command(name: str) -> str:
    """The command that rebuilds the shipped basis of built-in scene ``name``."""
    return REBUILD_COMMAND.format(name=name)
