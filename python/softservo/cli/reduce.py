"""``softservo reduce``: build the reduced-order model of a scene (docs/reduction.md).

Samples the workspace with the full model (progress bar), takes the POD basis and the ECSW
element set, writes one ``.npz`` file and prints what it cost and what to add to the scene.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeElapsedColumn
from rich.table import Table

import softservo
from softservo.builtin import meshes_dir
from softservo.cli.common import (
    CliError,
    from_options,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
    print_json,
)
from softservo.reduction.basis_file import ReducedBasis
from softservo.reduction.build import (
    DEFAULT_ECSW_TANGENT_STATES,
    DEFAULT_ECSW_TOL,
    DEFAULT_J_TOL,
    DEFAULT_MAX_MODES,
    DEFAULT_SAMPLES,
    ReduceOptions,
    reduce_scene,
)
from softservo.reduction.local_build import (
    DEFAULT_ERROR_BLEND,
    DEFAULT_ERROR_HYSTERESIS,
    DEFAULT_HYSTERESIS,
    LocalOptions,
    reduce_scene_local,
)
from softservo.reduction.local_file import LocalBasis
from softservo.reduction.region_errors import (
    BLEND_FRACTION,
    BLEND_LEVEL_FLOOR,
    DEFAULT_NEIGHBOURS,
)
from softservo.reduction.regions import CHOICES
from softservo.reduction.run_commands import DEFAULT_EVERY, read_run_commands


def modes_arg(text: str) -> int | None:
    """``auto`` (None) or a number of modes > 0 (an argparse type)."""
    return None if text == "auto" else positive_int(text)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``softservo reduce``."""
    parser.add_argument("scene", help="built-in name or .toml file")
    parser.add_argument("--out", required=True, metavar="NAME.npz", help="file to write")
    _add_basis_arguments(parser)
    _add_region_training_arguments(parser)
    _add_region_choice_arguments(parser)
    _add_region_blend_arguments(parser)
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of the sampled commands"
    )
    parser.add_argument(
        "--snapshots",
        default=None,
        metavar="FILE.npz",
        help="the full-model snapshots: read from FILE if it exists (no full solve; it must "
        "match the scene and --samples/--faces/--seed), else sampled and written there, so "
        "other --modes, --ecsw-tol or --regions reuse the same solves",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="print one JSON summary on stdout")


def _add_basis_arguments(parser: argparse.ArgumentParser) -> None:
    """The training samples, the POD modes and the ECSW element set of one basis."""
    parser.add_argument(
        "--samples",
        type=positive_int,
        default=DEFAULT_SAMPLES,
        help=f"workspace commands solved with the full model (default {DEFAULT_SAMPLES})",
    )
    parser.add_argument(
        "--modes",
        type=modes_arg,
        default=None,
        metavar="N|auto",
        help="reduced coordinates; auto (default): the fewest of 8, 12, ... up to --max-modes "
        "whose Galerkin Jacobian is within --j-tol of the full model's at every training state",
    )
    parser.add_argument(
        "--faces",
        type=non_negative_int,
        default=0,
        help="of the samples, how many on the faces of the command box (one cable let out or "
        "at its limit), after the corners (default 0)",
    )
    parser.add_argument(
        "--max-modes",
        type=positive_int,
        default=DEFAULT_MAX_MODES,
        help=f"most modes --modes auto may take (default {DEFAULT_MAX_MODES})",
    )
    parser.add_argument(
        "--ecsw-tol",
        type=positive_float,
        default=DEFAULT_ECSW_TOL,
        help="relative error bound of the sampled element forces on the training states "
        f"(default {DEFAULT_ECSW_TOL:g})",
    )
    parser.add_argument(
        "--j-tol",
        type=positive_float,
        default=DEFAULT_J_TOL,
        metavar="TOL",
        help=f"relative Jacobian error --modes auto aims at (default {DEFAULT_J_TOL:g})",
    )
    parser.add_argument(
        "--max-tension",
        type=positive_float,
        default=None,
        metavar="N",
        help="sample only the part of the command box whose equilibria keep every cable's "
        "tension within N newtons (a command beyond is pulled back towards zero): for a robot "
        "whose box mostly has no equilibrium, such as the Trunk (default: the whole box)",
    )
    parser.add_argument(
        "--from-run",
        action="append",
        default=None,
        metavar="RUN_DIR",
        help="train on the commands of a logged run (its steps.jsonl; repeatable) instead of "
        "the command box: the basis fits where runs go (--samples then does not apply)",
    )
    parser.add_argument(
        "--every",
        type=positive_int,
        default=DEFAULT_EVERY,
        metavar="N",
        help=f"with --from-run: every N-th logged command (default {DEFAULT_EVERY})",
    )
    parser.add_argument(
        "--ecsw-tangent-states",
        type=non_negative_int,
        default=DEFAULT_ECSW_TANGENT_STATES,
        metavar="N",
        help="training states at which ECSW also fits the tangent in the cables' directions, "
        f"so that J holds with fewer modes' error (default {DEFAULT_ECSW_TANGENT_STATES})",
    )


def _add_region_training_arguments(parser: argparse.ArgumentParser) -> None:
    """Local bases: how many regions, and the samples each one's basis is fitted on."""
    parser.add_argument(
        "--regions",
        type=positive_int,
        default=1,
        metavar="K",
        help="local bases: split the command box into K regions, one basis each, switched "
        "online (default 1: one basis)",
    )
    parser.add_argument(
        "--region-samples",
        type=non_negative_int,
        default=0,
        metavar="N",
        help="with --regions: training samples per region (default 0: twice samples / K)",
    )
    parser.add_argument(
        "--region-ecsw-samples",
        type=non_negative_int,
        default=0,
        metavar="N",
        help="with --regions: fit each region's ECSW element set on the N samples nearest its "
        "centre (with its own), its basis still on --region-samples (default 0: the same "
        "samples as its basis)",
    )


def _add_region_choice_arguments(parser: argparse.ArgumentParser) -> None:
    """Local bases: which region solves a command, and the error table that decides it."""
    parser.add_argument(
        "--region-choice",
        choices=CHOICES,
        default="error",
        help="with --regions: solve a command in the region whose reduced J error at the "
        "samples around it is smallest (error, the default: every region is solved at every "
        "sample offline), in the region of the nearest centre (centre), or in the region "
        "whose training samples are nearest it on average (samples)",
    )
    parser.add_argument(
        "--region-neighbours",
        type=positive_int,
        default=DEFAULT_NEIGHBOURS,
        metavar="N",
        help="with --region-choice error: predict a region's error from the N samples nearest "
        f"the command (default {DEFAULT_NEIGHBOURS})",
    )
    parser.add_argument(
        "--region-error-samples",
        type=non_negative_int,
        default=0,
        metavar="N",
        help="with --regions: solve the full model at N more commands (sampled as --samples, "
        "same seed) for the error table of --region-choice error only (default 0: the "
        "training samples only)",
    )
    parser.add_argument(
        "--region-error-faces",
        type=non_negative_int,
        default=0,
        metavar="F",
        help="with --region-error-samples: F of them on the faces of the box (as --faces)",
    )


def _add_region_blend_arguments(parser: argparse.ArgumentParser) -> None:
    """Local bases: blending the best regions near a boundary, and staying in one."""
    parser.add_argument(
        "--region-blend",
        type=positive_int,
        default=None,
        metavar="B",
        help="with --regions: solve each displacement command in the B best regions of "
        "--region-choice and blend their readings, weights continuous in the command (B "
        "times the step's cost where they blend; default "
        f"{DEFAULT_ERROR_BLEND} with --region-choice error, else 1: one region)",
    )
    parser.add_argument(
        "--region-blend-above",
        type=non_negative_float,
        default=None,
        metavar="L",
        help="with --region-blend: blend only where the best region's score (with "
        "--region-choice error its predicted relative J error) is above L, the others joining "
        "while within (score - L) of it; below L one region, one solve (default with "
        f"--region-choice error: the level {100 * BLEND_FRACTION:g}%% of the command box is "
        f"predicted above, at least {BLEND_LEVEL_FLOOR:g}; else always blend)",
    )
    parser.add_argument(
        "--hysteresis",
        type=non_negative_float,
        default=None,
        help="with --regions: keep the current region while its score is at most this much "
        "above the best: its distance (fraction of the cables' ranges; default "
        f"{DEFAULT_HYSTERESIS}), or with --region-choice error its predicted relative J error "
        f"(default {DEFAULT_ERROR_HYSTERESIS})",
    )


def training_rows(info: dict) -> list[tuple[str, str]]:
    """Table rows of the compliance check at the training states (none if it did not run)."""
    check = info.get("training_j_error")
    if not check:
        return []
    k = check["ranks"].index(info["modes"])
    return [
        (
            f"training-state J error, {info['modes']} modes (median / max)",
            f"{100 * check['j_median'][k]:.2f}% / {100 * check['j_max'][k]:.2f}%",
        ),
        ("compliance check s", f"{info['compliance_check_seconds']:.1f}"),
    ]


def main(args: argparse.Namespace) -> int:
    """Run ``softservo reduce``."""
    out, snapshots = _checked_files(args)
    scene = softservo.find_scene(args.scene)
    options = _reduce_options(args, scene)
    local_options = _local_options(args)
    if args.regions > 1:
        with _progress(args.quiet) as report:
            local = reduce_scene_local(scene, options, local_options, report, snapshots)
        return print_local(local, out, scene.name, args.json, scene.path)
    with _progress(args.quiet) as report:
        basis = reduce_scene(scene, options, report, snapshots)
    return print_basis(basis, out, scene.name, args.json, scene.path)


def _checked_files(args: argparse.Namespace) -> tuple[Path, Path | None]:
    """The file to write and the snapshot file, refused before any work if they cannot be."""
    out = Path(args.out)
    if out.suffix != ".npz":
        raise CliError(f"--out must name a .npz file, got {args.out!r}")
    if args.samples < 2:
        raise CliError(f"--samples must be >= 2, got {args.samples}")
    if not out.parent.exists():
        raise CliError(f"--out: folder {out.parent} does not exist")
    snapshots = None if args.snapshots is None else Path(args.snapshots)
    if snapshots is not None and snapshots.suffix != ".npz":
        raise CliError(f"--snapshots must name a .npz file, got {args.snapshots!r}")
    return out, snapshots


def _reduce_options(args: argparse.Namespace, scene: softservo.Scene) -> ReduceOptions:
    """The options of one basis, checked against what the scene's snapshots can span."""
    commands = _run_commands(args, scene)
    samples = args.samples if commands is None else 1 + len(commands)
    given = f"--samples {args.samples}" if commands is None else f"{samples} run commands"
    # The basis spans the snapshots: each sample gives its displacement and one static
    # response per cable. Refused now, not after the full solves.
    most = samples * (1 + len(scene.cables))
    if args.modes is not None and args.modes > most:
        raise CliError(
            f"--modes {args.modes} is more than the {most} snapshots {given} "
            f"gives ({len(scene.cables)} cables); sample more or ask fewer modes"
        )
    return ReduceOptions(
        samples=args.samples,
        modes=args.modes,
        max_modes=args.max_modes,
        faces=args.faces,
        ecsw_tol=args.ecsw_tol,
        seed=args.seed,
        j_tol=args.j_tol,
        max_tension=args.max_tension,
        ecsw_tangent_states=args.ecsw_tangent_states,
        train_commands=commands,
    )


def _run_commands(args: argparse.Namespace, scene: softservo.Scene) -> np.ndarray | None:
    """The training commands of ``--from-run`` (`read_run_commands`), None without it."""
    if not args.from_run:
        return None
    if args.regions > 1:
        raise CliError("--from-run trains one basis: it does not combine with --regions")
    runs = [read_run_commands(run, len(scene.cables), args.every) for run in args.from_run]
    return np.vstack(runs)


def _local_options(args: argparse.Namespace) -> LocalOptions:
    """The options of the local bases (one region: a single basis)."""
    if args.regions > args.samples:
        raise CliError(f"--regions {args.regions} is more than the --samples {args.samples}")
    with from_options():
        return LocalOptions(
            args.regions,
            args.region_samples,
            args.hysteresis,
            ecsw_samples=args.region_ecsw_samples,
            choice=args.region_choice,
            neighbours=args.region_neighbours,
            blend=args.region_blend,
            blend_above=args.region_blend_above,
            error_samples=args.region_error_samples,
            error_faces=args.region_error_faces,
        )


@contextmanager
def _progress(quiet: bool) -> Iterator[Callable[[str, int, int], None]]:
    """A progress bar on stderr, one task per stage; yields the build's report callback."""
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        disable=quiet,
    ) as progress:
        tasks: dict[str, TaskID] = {}

        def report(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = progress.add_task(stage, total=total)
            progress.update(tasks[stage], completed=done)

        yield report


def print_basis(
    basis: ReducedBasis, out: Path, scene: str, as_json: bool, scene_file: Path | None = None
) -> int:
    """Save one basis and print what it cost (a table, or one JSON summary)."""
    path = basis.save(out)
    info = dict(basis.info, file=str(path), scene=scene, n_elements=basis.n_elements_full)
    if as_json:
        print_json(info)
        return 0
    table = Table(title=f"Reduced model of {scene} -> {path}")
    table.add_column("item")
    table.add_column("value", justify="right")
    rows = [
        ("samples solved (failed)", f"{info['samples']} ({info['samples_failed']})"),
        ("trained on", "runs" if info.get("trained_on") == "commands" else "the command box"),
        ("modes", str(info["modes"])),
        ("POD energy kept", f"{info['pod_energy_kept']:.8f}"),
        ("ECSW elements / mesh", f"{info['ecsw_elements']} / {basis.n_elements_full}"),
        ("ECSW training error (bound)", f"{info['ecsw_error']:.2e} ({info['ecsw_tol']:g})"),
        ("sampling s", sampling_text(info)),
        *training_rows(info),
        ("total s", f"{info['reduce_seconds']:.1f}"),
    ]
    for row in rows:
        table.add_row(*row)
    Console().print(table)
    print_scene_hint(path, scene_file)
    return 0


def sampling_text(info: dict) -> str:
    """The sampling cost, and whether the snapshots were read from a file instead."""
    seconds = f"{info['sample_seconds']:.1f}"
    if info.get("snapshots_loaded"):
        return f"{seconds} (when sampled; read from {info['snapshots_file']})"
    if info.get("snapshots_file"):
        return f"{seconds} (snapshots written to {info['snapshots_file']})"
    return seconds


def print_scene_hint(path: Path, scene_file: Path | None = None) -> None:
    """What to add to the scene file (a built-in scene's file is the package's, not the user's).

    The path as the scene resolves it: relative to the scene's folder when the file is in
    it, else absolute (a path relative to the working directory would point elsewhere).
    """
    # markup off: rich would take "[reduction]" (and brackets in the path) for a style tag
    if scene_file is not None and scene_file.resolve().parent == meshes_dir().resolve():
        Console().print(
            f"Use it with: softservo bench {scene_file.stem} --reduced {path}; or in a scene of "
            f"your own (a copy of {scene_file.name}, softservo.builtin_scene_path"
            f'("{scene_file.stem}"), with its mesh path made absolute): '
            f'[reduction] file = "{path.resolve()}"',
            markup=False,
        )
        return
    shown = path.resolve()
    if scene_file is not None and shown.is_relative_to(Path(scene_file).resolve().parent):
        shown = shown.relative_to(Path(scene_file).resolve().parent)
    Console().print(f'Add to the scene file:  [reduction] file = "{shown}"', markup=False)


def print_local(
    local: LocalBasis, out: Path, scene: str, as_json: bool, scene_file: Path | None = None
) -> int:
    """Save a set of local bases and print one row per region."""
    path = local.save(out)
    info: dict[str, Any] = dict(local.info, file=str(path), scene=scene, regions=local.regions)
    if as_json:
        print_json(info)
        return 0
    table = Table(title=f"Local reduced bases of {scene} -> {path}")
    columns = ("region", "centre (mm)", "samples", "ECSW samples", "modes", "ECSW elements")
    for col in (*columns, "training J max"):
        table.add_column(col, justify="right")
    ecsw_samples = info.get("ecsw_region_samples", info["region_samples"])
    for k, part in enumerate(local.parts):
        check = part.info.get("training_j_error")
        j_max = check["j_max"][check["ranks"].index(part.modes)] if check else None
        table.add_row(
            str(k),
            ", ".join(f"{1e3 * c:.1f}" for c in local.centres[k]),
            str(info["region_samples"][k]),
            str(ecsw_samples[k]),
            str(part.modes),
            str(len(part.elements)),
            "-" if j_max is None else f"{100 * j_max:.2f}%",
        )
    Console().print(table)
    choice = local.choice
    if choice == "error":
        choice += f" (from the {local.neighbours} nearest samples)"
    if local.blend > 1:
        choice += f", {local.blend} regions blended"
        if not math.isinf(local.blend_above):
            choice += f" where the best scores above {local.blend_above:.3g}"
    Console().print(
        f"region choice: {choice}, hysteresis {local.hysteresis:g}; regions' J error at "
        f"{info['error_states']} states: median {100 * info['error_table_median']:.2f}%",
        markup=False,
    )
    Console().print(
        f"{info['samples']} samples ({info['samples_failed']} failed), sampling "
        f"{sampling_text(info)} s, bases {info['build_seconds']:.1f} s",
        markup=False,
    )
    print_scene_hint(path, scene_file)
    return 0
