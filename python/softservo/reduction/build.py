"""``softservo reduce``: sample a scene offline, build the POD basis and the ECSW element set.

The result is a `ReducedBasis` saved as one ``.npz`` file (`basis_file`): everything the
online model needs (maps of the sampled elements, cables, effectors, reduced gravity), the
fingerprint of the model it was built for, and what building it cost.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from softservo import _fem
from softservo.errors import SettingError
from softservo.reduction.basis_file import ReducedBasis
from softservo.reduction.blas_threads import single_blas_thread
from softservo.reduction.compliance import ComplianceCheck, check_compliance
from softservo.reduction.ecsw import sparse_nnls
from softservo.reduction.fingerprint import scene_fingerprint
from softservo.reduction.kinematics import (
    corotational_forces,
    element_chunks,
    element_maps,
    embedded_map,
    node_basis,
)
from softservo.reduction.robot import check_unit_spools
from softservo.reduction.sampling import Snapshots
from softservo.reduction.snapshot_file import sampled_snapshots
from softservo.robot import Robot
from softservo.scene import Scene
from softservo.toml_check import SceneError

#: Defaults of ``softservo reduce`` (docs/reduction.md explains the choice).
DEFAULT_SAMPLES = 40
#: A fixed rank's usual size (the benchmarks' reduced models built in a run use it).
#: `ReduceOptions` (and ``softservo reduce``) default to ``modes=None`` (automatic):
#: the fewest of 8, 12, ... up to DEFAULT_MAX_MODES whose Galerkin J is within
#: DEFAULT_J_TOL of the full one at every training state (`compliance`).
DEFAULT_MODES = 28
DEFAULT_MAX_MODES = 48
DEFAULT_J_TOL = 1e-2
DEFAULT_ECSW_TOL = 5e-3
#: Training states whose tangent (in the directions of the static responses) ECSW also fits.
DEFAULT_ECSW_TANGENT_STATES = 0
#: Fewest modes the automatic choice considers (then every 4th up to ``max_modes``).
MIN_AUTO_MODES = 8

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class ReduceOptions:
    """Settings of the offline reduction."""

    samples: int = DEFAULT_SAMPLES
    #: Reduced coordinates; None: chosen by `j_tol` up to `max_modes`.
    modes: int | None = None
    ecsw_tol: float = DEFAULT_ECSW_TOL
    seed: int = 0
    ecsw_tangent_states: int = DEFAULT_ECSW_TANGENT_STATES
    corners: bool = True
    #: Samples on the faces of the box (`sampling.face_commands`), after the corners.
    faces: int = 0
    max_modes: int = DEFAULT_MAX_MODES
    #: With ``modes=None``: the fewest modes whose Galerkin J error at every training state
    #: is within it (`compliance`); `max_modes` if none.
    j_tol: float = DEFAULT_J_TOL
    #: With a fixed `modes`: measure its Galerkin J error at the training states (info).
    check_compliance: bool = True
    #: None: sample the box [0, max_displacement]. A tension (N): its part whose equilibria
    #: keep every cable within it (a command beyond is pulled back along its ray from zero,
    #: `sampling.Continuation.reach`): for a robot whose box mostly has no equilibrium
    #: (docs/reduction.md, "The Trunk").
    max_tension: float | None = None
    #: None: sample the box (above). (N, n_cables) commands (m): sample the zero command and
    #: these instead, e.g. the commands of logged runs (`run_commands`): for a robot whose
    #: runs stay in a small part of a box that does not fit one basis (the Trunk).
    train_commands: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        for name in ("modes", "max_modes"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise SettingError(name, f"must be >= 1, got {value}")
        if self.faces < 0:
            raise SettingError("faces", f"must be >= 0, got {self.faces}")
        if not self.j_tol > 0:
            raise SettingError("j_tol", f"must be > 0, got {self.j_tol}")
        if self.max_tension is not None and not 0 < self.max_tension < float("inf"):
            raise SettingError("max_tension", f"must be > 0 and finite, got {self.max_tension}")
        if self.train_commands is not None:
            cmds = np.asarray(self.train_commands, dtype=np.float64)
            if cmds.ndim != 2 or len(cmds) == 0 or not np.all(np.isfinite(cmds)):
                raise SettingError(
                    "train_commands", "must be a non-empty (N, n_cables) array of finite commands"
                )

    @property
    def commands_digest(self) -> str | None:
        """A digest of `train_commands` (snapshot files record it), None without them."""
        if self.train_commands is None:
            return None
        data = np.ascontiguousarray(self.train_commands, dtype=np.float64).tobytes()
        return hashlib.sha256(data).hexdigest()[:16]


def pod_basis(
    snap: Snapshots, modes: int, leading: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal basis (n_free, modes) of the displacements and the static responses.

    The two sets are scaled to the same total energy (unit Frobenius norm) before the SVD, so
    that the local responses under the cable attachments count as much as the global shapes.
    With `leading` (orthonormal columns, e.g. a global basis that local bases share), the basis
    is those columns and then the leading left singular vectors of what they leave of the data.

    Returns
    -------
    basis : numpy.ndarray
        (n_free, modes), orthonormal columns.
    energy : numpy.ndarray
        Share of the data's squared norm each column holds (the squared singular values,
        normalised to sum to 1, without `leading`).
    """
    u = snap.displacements.T
    y = snap.responses.reshape(-1, snap.responses.shape[-1]).T
    data = np.hstack([u / np.linalg.norm(u), y / np.linalg.norm(y)])
    total = float(np.sum(data**2))
    first = np.zeros((data.shape[0], 0)) if leading is None else leading
    if first.shape[1] > modes:
        raise SettingError("modes", f"{modes} is fewer than the {first.shape[1]} shared modes")
    kept = first.T @ data
    left, sv, _ = np.linalg.svd(data - first @ kept, full_matrices=False)
    if modes > first.shape[1] + left.shape[1]:
        raise SettingError(
            "modes", f"{modes} is more than the {left.shape[1]} snapshots hold; sample more"
        )
    energy = np.concatenate([np.sum(kept**2, axis=1), sv**2]) / total
    basis = np.hstack([first, left[:, : modes - first.shape[1]]])
    return np.ascontiguousarray(basis), energy


def compliance_check(
    robot: Robot,
    snap: Snapshots,
    basis: np.ndarray,
    options: ReduceOptions,
    progress: Progress | None = None,
) -> ComplianceCheck | None:
    """The Galerkin J error at the training states of the ranks `options` asks about.

    Automatic modes: 8, 12, ... up to the columns of `basis`; a fixed rank: that one only (or
    nothing when ``check_compliance`` is off).
    """
    r_max = basis.shape[1]
    if options.modes is None:
        ranks = sorted({*range(min(MIN_AUTO_MODES, r_max), r_max, 4), r_max})
    elif options.check_compliance:
        ranks = [r_max]
    else:
        return None
    return check_compliance(
        robot,
        snap,
        basis,
        np.array(ranks),
        (lambda i, n: progress("compliance check", i, n)) if progress else None,
    )


def tangent_directions(
    snap: Snapshots, basis: np.ndarray, q_train: np.ndarray, n_states: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Directions in which ECSW also fits the tangent: (q_s, z) pairs.

    `n_states` training states spread over the set and, at each, the unit reduced static
    responses z = Vᵀ K⁻¹Haᵀ e_c of every cable (the directions Waa, Wea and J are made of).
    """
    if n_states <= 0:
        return []
    picks = np.unique(np.linspace(0, len(q_train) - 1, min(n_states, len(q_train))).round())
    out = []
    for s in picks.astype(int):
        for y in snap.responses[s]:
            z = basis.T @ y
            norm = float(np.linalg.norm(z))
            if norm > 0:
                out.append((q_train[s], z / norm))
    return out


def ecsw_training(
    model: _fem.Model,
    vnodes: np.ndarray,
    q_train: np.ndarray,
    progress: Progress | None = None,
    directions: list[tuple[np.ndarray, np.ndarray]] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Gᵀ (n_elements, rows), each block scaled to a unit total, and b = G 1.

    The blocks are the reduced element forces g_e(q_s) at every training state and, for each
    (q, z) of `directions`, the reduced element tangents times z, K_e(q) z, by central
    differences of the forces (the consistent tangent is their exact derivative): fitting
    those makes the hyper-reduced tangent, hence Waa, Wea and J, match in the directions the
    cables load, not only the forces.
    """
    n_el = int(model.n_elements)
    s, r = q_train.shape
    directions = directions or []
    blocks = s + len(directions)
    volumes = np.asarray(model.volumes)
    gt = np.empty((n_el, blocks * r), dtype=np.float32)
    b = np.zeros(blocks * r)
    done = 0
    mu, lam = model.mu, model.lame_lambda
    for chunk in element_chunks(n_el):
        maps = element_maps(model, vnodes, chunk)
        vol = volumes[chunk]
        for k, q in enumerate(q_train):
            g = corotational_forces(maps, q, vol, mu, lam)
            gt[chunk, k * r : (k + 1) * r] = g
            b[k * r : (k + 1) * r] += g.sum(axis=0)
        for k, (q, z) in enumerate(directions, start=s):
            h = 1e-6 * max(float(np.linalg.norm(q)), 1e-9)
            g = corotational_forces(maps, q + h * z, vol, mu, lam)
            g -= corotational_forces(maps, q - h * z, vol, mu, lam)
            g /= 2 * h
            gt[chunk, k * r : (k + 1) * r] = g
            b[k * r : (k + 1) * r] += g.sum(axis=0)
        done += len(chunk)
        if progress is not None:
            progress("element forces", done, n_el)
    scale = np.repeat(
        [1.0 / max(float(np.linalg.norm(b[k * r : (k + 1) * r])), 1e-300) for k in range(blocks)], r
    )
    gt *= scale.astype(np.float32)
    return gt, b * scale


def reduce_scene(
    scene: Scene,
    options: ReduceOptions = ReduceOptions(),
    progress: Progress | None = None,
    snapshots: str | Path | None = None,
) -> ReducedBasis:
    """Build the reduced-order model of a scene (see the module docstring).

    Parameters
    ----------
    scene : Scene
        A scene with the corotational law and a finite ``max_displacement`` on every cable.
    options : ReduceOptions
        Samples, modes, ECSW tolerance, seed.
    progress : callable, optional
        ``progress(stage, done, total)`` as the work goes.
    snapshots : path, optional
        A snapshot file (`snapshot_file`): read when it exists (no full solve), else written
        after the sampling.

    Raises
    ------
    SceneError
        If the scene cannot be reduced (another law, an unbounded cable), or `snapshots` was
        sampled for another model or with other sampling settings.
    """
    with single_blas_thread():
        return _reduce(scene, options, progress, snapshots)


def _reduce(
    scene: Scene,
    options: ReduceOptions,
    progress: Progress | None,
    snapshots: str | Path | None,
) -> ReducedBasis:
    t0 = time.perf_counter()
    robot, snap, info = sample_scene(scene, options, progress, snapshots)
    basis = build_from_snapshots(scene, robot, snap, options, progress, t0)
    basis.info.update(info)
    return basis


def sample_scene(
    scene: Scene,
    options: ReduceOptions,
    progress: Progress | None = None,
    snapshots: str | Path | None = None,
) -> tuple[Robot, Snapshots, dict]:
    """The first half of a reduction: the full model and its snapshots (`sampled_snapshots`).

    Returns the robot, the snapshots, and what a model's info records of them (the file,
    whether it was read, the sampling's wall time).

    Raises
    ------
    SceneError
        If the scene's law is not the corotational one, a cable has a spool scale, or
        `snapshots` was sampled for another model or with other sampling settings.
    """
    if scene.law != "corotational":
        raise SceneError(
            f"{scene.path}: reduction supports the corotational law, not {scene.law!r}"
        )
    check_unit_spools(scene)
    robot = Robot(scene)
    snap, seconds, loaded = sampled_snapshots(
        scene,
        robot,
        options,
        snapshots,
        (lambda i, n: progress("sampling", i, n)) if progress else None,
    )
    info = {
        "snapshots_file": None if snapshots is None else str(snapshots),
        "snapshots_loaded": bool(loaded),
        "sample_seconds": float(seconds),
    }
    return robot, snap, info


def checked_basis(
    robot: Robot,
    snap: Snapshots,
    options: ReduceOptions,
    progress: Progress | None = None,
    leading: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, ComplianceCheck | None, float]:
    """The POD basis of `snap` with the modes `options` ask for, and its compliance check.

    With automatic modes the basis keeps the fewest whose Galerkin J error at the training
    states is within ``j_tol`` (`compliance_check`; all of them if none is).

    Returns
    -------
    basis : numpy.ndarray
        Orthonormal columns, shape (n_free, modes).
    energy : numpy.ndarray
        The POD's energy fraction per column (`pod_basis`), before any truncation.
    check : ComplianceCheck or None
        The check, None when it was not run.
    seconds : float
        Its wall time.
    """
    columns = snap.displacements.shape[0] * (1 + snap.responses.shape[1])
    columns += 0 if leading is None else leading.shape[1]
    asked = options.modes if options.modes is not None else min(options.max_modes, columns)
    basis, energy = pod_basis(snap, asked, leading)
    t0 = time.perf_counter()
    check = compliance_check(robot, snap, basis, options, progress)
    seconds = time.perf_counter() - t0
    if options.modes is None and check is not None:
        kept = check.smallest_rank(options.j_tol) or asked
        basis = np.ascontiguousarray(basis[:, :kept])
    return basis, energy, check, seconds


def build_from_snapshots(
    scene: Scene,
    robot: Robot,
    snap: Snapshots,
    options: ReduceOptions,
    progress: Progress | None = None,
    started: float | None = None,
    leading: np.ndarray | None = None,
) -> ReducedBasis:
    """The POD basis and ECSW elements of sampled snapshots (the second half of `reduce_scene`).

    `leading`: orthonormal columns the basis starts with (`pod_basis`; the shared modes of
    local bases).
    """
    t0 = time.perf_counter() if started is None else started
    t_sample = time.perf_counter() - t0
    model = robot.model
    mesh = scene.load_mesh()
    basis, energy, check, t_check = checked_basis(robot, snap, options, progress, leading)
    vnodes = node_basis(model, basis)
    q_train = snap.displacements @ basis
    directions = tangent_directions(snap, basis, q_train, options.ecsw_tangent_states)
    gt, b = ecsw_training(model, vnodes, q_train, progress, directions)
    if progress is not None:
        progress("ECSW", 0, 1)
    ecsw = sparse_nnls(gt, b, options.ecsw_tol)
    del gt
    elements = ecsw.elements
    maps = element_maps(model, vnodes, elements)
    volumes = np.asarray(model.volumes)[elements]
    rest = np.asarray(model.rest_positions)
    gravity = np.asarray(model.nodal_mass)[:, None] * np.asarray(scene.gravity)[None, :]
    effectors = [
        embedded_map(model, vnodes, model.effector_embedding(k))
        for k in range(len(scene.effectors))
    ]
    return ReducedBasis(
        fingerprint=scene_fingerprint(scene, mesh),
        scene_name=scene.name,
        basis=basis,
        dof_index=np.asarray(model.dof_index),
        rest_positions=rest,
        n_elements_full=int(model.n_elements),
        elements=elements,
        element_weights=ecsw.weights * volumes,
        element_maps=maps,
        mu=float(model.mu),
        lame_lambda=float(model.lame_lambda),
        gravity=np.einsum("nir,ni->r", vnodes, gravity),
        cables=cable_maps(scene, model, vnodes),
        effector_names=[e.name for e in scene.effectors],
        effector_rest=np.array([p for p, _ in effectors]).reshape(-1, 3),
        effector_map=np.vstack([m for _, m in effectors])
        if effectors
        else np.zeros((0, basis.shape[1])),
        info={
            "samples": len(snap.commands),
            "samples_failed": int(snap.failed),
            "modes": int(basis.shape[1]),
            "pod_energy_kept": float(energy[: basis.shape[1]].sum()),
            "ecsw_error": float(ecsw.error),
            "ecsw_elements": len(elements),
            **options_info(options),
            "sample_seconds": float(t_sample),
            "training_j_error": check.summary() if check is not None else None,
            "compliance_check_seconds": float(t_check),
            "reduce_seconds": float(time.perf_counter() - t0),
        },
        train_commands=snap.commands,
    )


def cable_maps(scene: Scene, model: _fem.Model, vnodes: np.ndarray) -> list[dict]:
    """Each cable of a reduced basis: its attachments' rest points and maps, its lengths."""
    cables = []
    for c, spec in enumerate(scene.cables):
        points = [embedded_map(model, vnodes, emb) for emb in model.cable_embedding(c)]
        cables.append(
            {
                "name": spec.name,
                "pull_point": np.asarray(spec.pull_point, dtype=np.float64),
                "attach_rest": np.array([p for p, _ in points]),
                "attach_maps": np.array([m for _, m in points]),
                "rest_length": float(model.cable_rest_lengths[c]),
                "max_displacement": float(model.cable_max_displacements[c]),
            }
        )
    return cables


def options_info(options: ReduceOptions) -> dict:
    """What a basis's info records of the options it was built with."""
    return {
        "ecsw_tol": float(options.ecsw_tol),
        "ecsw_tangent_states": int(options.ecsw_tangent_states),
        "seed": int(options.seed),
        "corners": bool(options.corners),
        "faces": int(options.faces),
        "modes_asked": "auto" if options.modes is None else int(options.modes),
        "max_modes": int(options.max_modes),
        "j_tol": float(options.j_tol),
        "max_tension": None if options.max_tension is None else float(options.max_tension),
        "trained_on": "box" if options.train_commands is None else "commands",
    }
