"""Scene files: the TOML description of a robot (format: docs/scenes.md).

Every coordinate, point, box corner and displacement in a file is in its ``length_unit``
(default ``"m"``); every other quantity is SI. `read_scene` converts everything to SI in the
world frame; `build_model` turns a scene into the C++ model.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from softservo import _fem
from softservo.axes import parse_axes
from softservo.mesh_io import MeshError, SurfaceMesh, TetMesh, read_surface, read_tet_mesh
from softservo.solver_settings import SETTING_NAMES, read_solver_settings
from softservo.toml_check import SceneError, SourceText, TableReader, read_text

LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
TOP_KEYS = (
    "length_unit", "name", "description", "mesh", "material", "gravity", "fixed", "effector",
    "cable", "cavity", "solver", "plant", "sensor", "reduction", "control",
)  # fmt: skip
CAVITY_CONTROLS = ("pressure", "volume")
LAWS = ("corotational", "neohookean")

#: ``[control] loss_mode`` values: the switched controller's (softservo.control.LOSS_MODES).
SCENE_LOSS_MODES = ("converge", "carry")


@dataclass(frozen=True)
class CableSpec:
    """A cable: pull point and attachment points (m, world frame)."""

    name: str
    pull_point: np.ndarray
    attach: np.ndarray  # (k, 3), in order from the pull point
    max_displacement: float = float("inf")  # m, of the cable itself
    #: Cable displacement per unit commanded (a spool larger or worn: `Robot` applies it).
    spool_scale: float = 1.0
    #: Lowest displacement (m, <= 0); default -max_displacement (a release as far as a pull).
    min_displacement: float = float("-inf")


@dataclass(frozen=True)
class MaterialRegion:
    """A ``[[material.region]]``: a box of stiffer or softer elements.

    The elements whose centroid lies in the box (m) take ``ratio`` times the material's
    Young's modulus (the same Poisson ratio).
    """

    box_min: np.ndarray
    box_max: np.ndarray
    ratio: float


@dataclass(frozen=True)
class FixedPart:
    """One ``[[fixed]]`` table: nodes in a box (m) and/or listed, fixed along `axes`."""

    box: tuple[np.ndarray, np.ndarray] | None
    nodes: np.ndarray
    axes: str = "xyz"  # the fixed components: "xyz" clamps, fewer make a roller


@dataclass(frozen=True)
class CavitySpec:
    """A pressure cavity: a closed triangulated surface inside the body.

    Attributes
    ----------
    name : str
        Cavity name.
    surface_file : pathlib.Path
        The surface (STL, VTK, anything meshio reads), in the mesh file's frame and unit
        (placed as the mesh is).
    control : str
        ``"pressure"`` (the input is the pressure, Pa) or ``"volume"`` (the input is the
        volume change, m^3).
    min_input, max_input : float
        Bounds of the input (Pa, or m^3 for volume control).
    """

    name: str
    surface_file: Path
    control: str = "pressure"
    min_input: float = 0.0
    max_input: float = float("inf")


@dataclass(frozen=True)
class EffectorSpec:
    """A point effector (m, world frame)."""

    name: str
    point: np.ndarray


@dataclass(frozen=True)
class Scene:
    """A robot scene in SI units and the world frame.

    Transform it with `dataclasses.replace` (the simulated robot derives its plant that way).

    Attributes
    ----------
    name : str
        Scene name (built-in name or file stem).
    path : pathlib.Path or None
        The scene file.
    mesh_file : pathlib.Path
        Tetrahedral mesh, placed by ``mesh_scale`` (to m), ``rotation_deg`` and ``translation``.
    law, young_modulus, poisson_ratio, total_mass, density
        Material (Pa; one of total_mass in kg or density in kg/m^3).
    material_regions : tuple of MaterialRegion
        Boxes whose elements are stiffer or softer (``[[material.region]]``); later regions
        win where they overlap.
    gravity : numpy.ndarray
        Acceleration (m/s^2), shape (3,).
    fixed_box : tuple of numpy.ndarray or None
        Nodes inside this box (m) are fixed.
    fixed_nodes : numpy.ndarray
        Further fixed node indices.
    fixed_parts : tuple of FixedPart
        ``[[fixed]]`` as an array of tables: each a box and/or nodes, with the axes it fixes
        (``fixed_box`` is then None and ``fixed_nodes`` empty).
    cables, effectors : tuple
        Actuators and point effectors.
    cavities : tuple of CavitySpec
        Pressure cavities, actuators after the cables (``[[cavity]]``).
    solver : dict
        The solver settings the ``[solver]`` table sets (names and values of
        `softservo.solver_settings.SETTINGS`; the core's defaults for the others).
    plant, sensor : dict
        The ``[plant]`` and ``[sensor]`` tables as written (validated by the simulated robot,
        lengths still in ``length_unit``).
    reduction_file : pathlib.Path or None
        ``[reduction] file``: a reduced-order model (``softservo reduce``) that `load_scene`
        runs instead of the full model (docs/reduction.md).
    control_axes : tuple of int
        Entries of the effector vector the controllers servo (``[control] axes``); empty:
        all of them.
    control_allocation : str or None
        The allocation runs use by default (``[control] allocation``: "pinv", "qp" or "auto";
        None: "auto").
    control_plane : str or None
        The default path's plane (``[control] plane``: "xy", "yz" or "xz"); None: the plane
        across gravity.
    control_radius : float or None
        The default path's size (m; ``[control] radius`` in the file's length unit); None:
        the paper's 15 mm.
    control_lift : float or None
        The default path's centre from the settled effector against gravity (m; ``[control]
        lift``, negative: with gravity); None: the lowest lift that passes the path check.
    control_loss_mode : str or None
        What the switched controller does while the markers are lost (``[control]
        loss_mode``: "converge", eq. (25), or "carry", the closed-loop correction kept);
        None: "converge".
    """

    name: str
    path: Path | None
    length_unit: str
    mesh_file: Path
    mesh_scale: float
    rotation_deg: np.ndarray
    translation: np.ndarray
    law: str
    young_modulus: float
    poisson_ratio: float
    total_mass: float
    density: float
    gravity: np.ndarray
    fixed_box: tuple[np.ndarray, np.ndarray] | None
    fixed_nodes: np.ndarray
    cables: tuple[CableSpec, ...]
    effectors: tuple[EffectorSpec, ...]
    embed_tolerance: float = float("nan")
    solver: dict[str, Any] = field(default_factory=dict)
    plant: dict[str, Any] = field(default_factory=dict)
    sensor: dict[str, Any] = field(default_factory=dict)
    reduction_file: Path | None = None
    control_axes: tuple[int, ...] = ()
    control_allocation: str | None = None
    control_plane: str | None = None
    control_radius: float | None = None
    control_lift: float | None = None
    control_loss_mode: str | None = None
    cavities: tuple[CavitySpec, ...] = ()
    fixed_parts: tuple[FixedPart, ...] = ()
    material_regions: tuple[MaterialRegion, ...] = ()

    @property
    def unit_scale(self) -> float:
        """Metres per unit of the file's lengths."""
        return LENGTH_UNITS[self.length_unit]

    def load_mesh(self) -> TetMesh:
        """The mesh placed in the world frame, in metres."""
        mesh = read_tet_mesh(self.mesh_file)
        rot = Rotation.from_euler("xyz", self.rotation_deg, degrees=True).as_matrix()
        points = (mesh.points * self.mesh_scale) @ rot.T + self.translation
        return replace(mesh, points=np.ascontiguousarray(points))

    def load_cavity_surface(self, cavity: CavitySpec) -> SurfaceMesh:
        """A cavity's surface placed in the world frame as the mesh is, in metres."""
        surface = read_surface(cavity.surface_file)
        rot = Rotation.from_euler("xyz", self.rotation_deg, degrees=True).as_matrix()
        points = (surface.points * self.mesh_scale) @ rot.T + self.translation
        return replace(surface, points=np.ascontiguousarray(points))

    def with_mesh(self, mesh_file: str | Path) -> Scene:
        """The same scene on another mesh file (same placement)."""
        return replace(self, mesh_file=Path(mesh_file))


def _read_regions(
    t: TableReader, scale: float, young: float, nu: float
) -> tuple[MaterialRegion, ...]:
    raw = t.table.get("region", [])
    if not isinstance(raw, list):
        raise t.error("region", "material regions must be an array of tables: [[material.region]]")
    out: list[MaterialRegion] = []
    for i, table in enumerate(raw):
        r = TableReader(table, "material.region", t.source, index=i)
        r.reject_unknown(("box_min", "box_max", "young_modulus", "poisson_ratio"))
        lo, hi = r.vector("box_min") * scale, r.vector("box_max") * scale
        if np.any(lo > hi):
            raise r.error("box_max", f"{r.label('box_max')} must be >= box_min in every coordinate")
        if r.has("poisson_ratio") and r.number("poisson_ratio") != nu:
            raise r.error(
                "poisson_ratio",
                f"{r.label('poisson_ratio')} must equal [material] poisson_ratio ({nu:g}): "
                "regions differ in Young's modulus only",
            )
        out.append(MaterialRegion(lo, hi, r.number("young_modulus", positive=True) / young))
    return tuple(out)


def _read_material(t: TableReader, scale: float = 1.0) -> dict[str, Any]:
    t.reject_unknown(("law", "young_modulus", "poisson_ratio", "total_mass", "density", "region"))
    law = t.string("law", "corotational", choices=LAWS)
    if t.has("total_mass") == t.has("density"):
        raise t.error(None, "[material] needs exactly one of total_mass (kg) or density (kg/m^3)")
    nu = t.number("poisson_ratio")
    if not -1.0 < nu < 0.5:
        raise t.error(
            "poisson_ratio",
            f"[material] poisson_ratio must be in (-1, 0.5), got {nu:g} (0.5 is "
            "incompressible, which this displacement formulation cannot model)",
        )
    # A massless robot would ignore [gravity] without a word: refuse it instead.
    mass_key = "total_mass" if t.has("total_mass") else "density"
    mass = t.number(mass_key)
    if not mass > 0:
        raise t.error(
            mass_key,
            f"[material] {mass_key} must be > 0, got {mass:g} (for a robot without weight "
            "set [gravity] acceleration = [0, 0, 0])",
        )
    young = t.number("young_modulus", positive=True)
    return {
        "law": law,
        "material_regions": _read_regions(t, scale, young, nu),
        "young_modulus": young,
        "poisson_ratio": nu,
        "total_mass": mass if mass_key == "total_mass" else float("nan"),
        "density": mass if mass_key == "density" else float("nan"),
    }


def _read_fixed(t: TableReader, scale: float, array: bool = False) -> dict[str, Any]:
    t.reject_unknown(
        ("box_min", "box_max", "nodes", "axes") if array else ("box_min", "box_max", "nodes")
    )
    if t.has("box_min") != t.has("box_max"):
        raise t.error(None, "[fixed] needs both box_min and box_max")
    box = None
    if t.has("box_min"):
        lo, hi = t.vector("box_min") * scale, t.vector("box_max") * scale
        if np.any(lo > hi):
            raise t.error("box_max", "[fixed] box_max must be >= box_min in every coordinate")
        box = (lo, hi)
    nodes = t.int_list("nodes") if t.has("nodes") else np.zeros(0, dtype=np.int64)
    if box is None and len(nodes) == 0:
        raise t.error(None, "[fixed] selects no nodes: give box_min/box_max or nodes")
    out: dict[str, Any] = {"fixed_box": box, "fixed_nodes": nodes}
    if array:
        axes = t.string("axes", "xyz")
        if not axes or any(a not in "xyz" for a in axes) or len(set(axes)) != len(axes):
            raise t.error("axes", f"[[fixed]] axes must be distinct letters of 'xyz', got {axes!r}")
        out["axes"] = "".join(sorted(axes))
    return out


def _read_fixed_any(raw: Any, source: SourceText, scale: float) -> dict[str, Any]:
    """``[fixed]`` (one table, every component) or ``[[fixed]]`` (boxes with axes)."""
    if isinstance(raw, dict):
        return _read_fixed(TableReader(raw, "fixed", source), scale)
    if not isinstance(raw, list) or not raw:
        raise source.error("fixed", None, "[fixed] must be a table or an array of tables")
    parts = []
    for i, table in enumerate(raw):
        f = _read_fixed(TableReader(table, "fixed", source, index=i), scale, array=True)
        parts.append(FixedPart(f["fixed_box"], f["fixed_nodes"], f["axes"]))
    return {
        "fixed_box": None,
        "fixed_nodes": np.zeros(0, dtype=np.int64),
        "fixed_parts": tuple(parts),
    }


def _read_cables(raw: Any, source: SourceText, scale: float) -> tuple[CableSpec, ...]:
    if not isinstance(raw, list):
        raise source.error("cable", None, "cables must be an array of tables: [[cable]]")
    cables: list[CableSpec] = []
    for i, table in enumerate(raw):
        t = TableReader(table, "cable", source, index=i)
        t.reject_unknown(
            ("name", "pull_point", "attach", "max_displacement", "min_displacement", "spool_scale")
        )
        max_disp = (
            t.number("max_displacement", positive=True) * scale
            if t.has("max_displacement")
            else float("inf")  # no limit (a default of inf would fail the finiteness check)
        )
        min_disp = -max_disp
        if t.has("min_displacement"):
            min_disp = t.number("min_displacement") * scale
            if min_disp > 0:
                raise t.error(
                    "min_displacement",
                    f"{t.label('min_displacement')} must be <= 0 (the cable starts at 0), "
                    f"got {min_disp / scale:g}",
                )
        name = _unique_name(t, [c.name for c in cables])
        cables.append(
            CableSpec(
                name=name,
                pull_point=t.vector("pull_point") * scale,
                attach=t.points("attach") * scale,
                max_displacement=max_disp,
                spool_scale=t.number("spool_scale", 1.0, positive=True),
                min_displacement=min_disp,
            )
        )
    return tuple(cables)


def _read_cavities(raw: Any, source: SourceText, scale: float) -> tuple[CavitySpec, ...]:
    if not isinstance(raw, list):
        raise source.error("cavity", None, "cavities must be an array of tables: [[cavity]]")
    out: list[CavitySpec] = []
    for i, table in enumerate(raw):
        t = TableReader(table, "cavity", source, index=i)
        t.reject_unknown(
            ("name", "surface", "control", "max_pressure", "min_pressure", "max_volume",
             "min_volume")
        )  # fmt: skip
        name = _unique_name(t, [c.name for c in out])
        control = t.string("control", "pressure", choices=CAVITY_CONTROLS)
        other = "volume" if control == "pressure" else "pressure"
        for key in (f"max_{other}", f"min_{other}"):
            if t.has(key):
                raise t.error(key, f"{t.label(key)} does not apply to control = {control!r}")
        unit = 1.0 if control == "pressure" else scale**3  # Pa, or the length unit cubed
        hi = t.number(f"max_{control}", positive=True) * unit if t.has(f"max_{control}") else np.inf
        lo = t.number(f"min_{control}") * unit if t.has(f"min_{control}") else 0.0
        if not lo < hi:
            raise t.error(
                f"min_{control}", f"{t.label(f'min_{control}')} must be below max_{control}"
            )
        surface = Path(t.string("surface"))
        if not surface.is_absolute():
            surface = Path(source.path).parent / surface
        out.append(CavitySpec(name, surface, control, float(lo), float(hi)))
    return tuple(out)


def _read_effectors(raw: Any, source: SourceText, scale: float) -> tuple[EffectorSpec, ...]:
    if not isinstance(raw, list):
        raise source.error("effector", None, "effectors must be an array of tables: [[effector]]")
    out: list[EffectorSpec] = []
    for i, table in enumerate(raw):
        t = TableReader(table, "effector", source, index=i)
        t.reject_unknown(("name", "point"))
        name = _unique_name(t, [e.name for e in out])
        out.append(EffectorSpec(name=name, point=t.vector("point") * scale))
    return tuple(out)


def _unique_name(t: TableReader, taken: list[str]) -> str:
    """The table's ``name``: not empty, and not one an earlier table of the array took."""
    name = t.string("name")
    if not name.strip():
        raise t.error("name", f"{t.label('name')} is empty")
    if name in taken:
        first = taken.index(name)
        raise t.error(
            "name", f"{t.label('name')} {name!r} is already the name of [{t.where}] #{first}"
        )
    return name


def _read_solver(t: TableReader | None) -> dict[str, Any]:
    if t is None:
        return {}
    t.reject_unknown(SETTING_NAMES)
    return read_solver_settings(t)


def _read_reduction(t: TableReader | None, path: Path) -> Path | None:
    if t is None:
        return None
    t.reject_unknown(("file",))
    file = Path(t.string("file"))
    return file if file.is_absolute() else path.parent / file


def _read_control(t: TableReader | None, n_effectors: int, scale: float) -> dict[str, Any]:
    if t is None:
        return {}
    t.reject_unknown(("axes", "allocation", "plane", "radius", "lift", "loss_mode"))
    out: dict[str, Any] = {}
    if t.has("allocation"):
        out["control_allocation"] = t.string("allocation", choices=("pinv", "qp", "auto"))
    if t.has("loss_mode"):
        out["control_loss_mode"] = t.string("loss_mode", choices=SCENE_LOSS_MODES)
    if t.has("plane"):
        out["control_plane"] = t.string("plane", choices=("xy", "yz", "xz"))
    if t.has("radius"):
        out["control_radius"] = t.number("radius", positive=True) * scale
    if t.has("lift"):
        out["control_lift"] = t.number("lift") * scale
    if t.has("axes"):
        try:
            out["control_axes"] = parse_axes(t.table["axes"], 3 * n_effectors)
        except ValueError as err:
            raise t.error("axes", f"[control] axes: {err}") from None
    return out


def parse_scene(text: str, path: Path, name: str | None = None) -> Scene:
    """Parse the text of a scene file (see `read_scene`)."""
    source = SourceText(path, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{path}: not valid TOML: {err}") from None
    top = TableReader(data, "", source)
    top.reject_unknown(TOP_KEYS)
    unit = top.string("length_unit", "m", choices=tuple(LENGTH_UNITS))
    scale = LENGTH_UNITS[unit]
    for required in ("mesh", "material", "fixed"):
        if required not in data:
            raise source.error("", None, f"missing table [{required}]")

    mesh = TableReader(data["mesh"], "mesh", source)
    mesh.reject_unknown(("file", "rotation_deg", "translation", "embed_tolerance"))
    mesh_file = Path(mesh.string("file"))
    if not mesh_file.is_absolute():
        mesh_file = path.parent / mesh_file
    gravity = TableReader(data.get("gravity", {}), "gravity", source)
    gravity.reject_unknown(("acceleration",))
    embed_tol = (
        mesh.number("embed_tolerance", float("nan"), positive=True) * scale
        if mesh.has("embed_tolerance")
        else float("nan")
    )
    plant = data.get("plant", {})
    sensor = data.get("sensor", {})
    for key, table in (("plant", plant), ("sensor", sensor)):
        if not isinstance(table, dict):
            raise source.error(key, None, f"[{key}] must be a table")
    effectors = _read_effectors(data.get("effector", []), source, scale)
    return Scene(
        name=name or path.stem,
        path=path,
        length_unit=unit,
        mesh_file=mesh_file,
        mesh_scale=scale,
        rotation_deg=mesh.vector("rotation_deg", default=[0.0, 0.0, 0.0]),
        translation=mesh.vector("translation", default=[0.0, 0.0, 0.0]) * scale,
        **_read_material(TableReader(data["material"], "material", source), scale),
        gravity=gravity.vector("acceleration", default=[0.0, 0.0, 0.0]),
        **_read_fixed_any(data["fixed"], source, scale),
        cables=_read_cables(data.get("cable", []), source, scale),
        cavities=_read_cavities(data.get("cavity", []), source, scale),
        effectors=effectors,
        embed_tolerance=embed_tol,
        solver=_read_solver(top.subtable("solver")),
        plant=plant,
        sensor=sensor,
        reduction_file=_read_reduction(top.subtable("reduction"), path),
        **_read_control(top.subtable("control"), len(effectors), scale),
    )


def read_scene(path: str | Path, name: str | None = None) -> Scene:
    """Read and check a scene file.

    Parameters
    ----------
    path : str or pathlib.Path
        A TOML scene file (docs/scenes.md).
    name : str, optional
        Name to give the scene (default: the file stem).

    Returns
    -------
    Scene
        The scene in SI units and the world frame.

    Raises
    ------
    SceneError
        If the file is missing or not valid TOML, or a key is unknown, missing or of the wrong
        type; the message names the file, the line and the key.
    """
    path = Path(path)
    return parse_scene(read_text(path, "scene file"), path, name)


def _in_box(box: tuple[np.ndarray, np.ndarray], points: np.ndarray) -> np.ndarray:
    lo, hi = box
    eps = 1e-9 * max(1.0, float(np.abs(points).max()))
    return np.flatnonzero(np.all((points >= lo - eps) & (points <= hi + eps), axis=1))


def _part_nodes(
    scene: Scene,
    nodes: np.ndarray,
    box: tuple[np.ndarray, np.ndarray] | None,
    points: np.ndarray,
) -> np.ndarray:
    selected = [np.asarray(nodes, dtype=np.int64)]
    if box is not None:
        selected.append(_in_box(box, points))
    out = np.unique(np.concatenate(selected))
    if len(out) and out.max() >= len(points):
        raise SceneError(
            f"{_model_error_location(scene, 'fixed node')}: [fixed] node {int(out.max())} "
            f"does not exist (the mesh has {len(points)} nodes)"
        )
    return out


def fixed_node_indices(scene: Scene, points: np.ndarray) -> np.ndarray:
    """Indices of the nodes the scene fixes in every component.

    For mesh points in metres (world frame).
    """
    selected = [_part_nodes(scene, scene.fixed_nodes, scene.fixed_box, points)]
    selected += [
        _part_nodes(scene, p.nodes, p.box, points) for p in scene.fixed_parts if p.axes == "xyz"
    ]
    nodes = np.unique(np.concatenate(selected))
    if len(nodes) == 0 and not fixed_dof_pairs(scene, points):
        raise SceneError(
            f"{_model_error_location(scene, 'no fixed nodes')}: [fixed] selects no node of mesh "
            f"{scene.mesh_file} "
            "(the robot would move as a rigid body)"
        )
    return nodes


def fixed_dof_pairs(scene: Scene, points: np.ndarray) -> list[tuple[int, int]]:
    """(node, axis) of every component a ``[[fixed]]`` table with fewer axes than xyz holds."""
    out = []
    for part in scene.fixed_parts:
        if part.axes == "xyz":
            continue
        for node in _part_nodes(scene, part.nodes, part.box, points):
            out += [(int(node), "xyz".index(a)) for a in part.axes]
    return out


def element_young_modulus(scene: Scene, mesh: TetMesh) -> np.ndarray:
    """Each element's Young's modulus (Pa) by the scene's material regions; empty without."""
    if not scene.material_regions:
        return np.zeros(0)
    centroid = mesh.points[mesh.tets].mean(axis=1)
    ratio = np.ones(len(mesh.tets))
    for region in scene.material_regions:
        inside = np.all((centroid >= region.box_min) & (centroid <= region.box_max), axis=1)
        ratio[inside] = region.ratio
    return scene.young_modulus * ratio


def build_model(scene: Scene) -> _fem.Model:
    """Build the C++ model of a scene.

    Raises
    ------
    SceneError
        If the mesh cannot be read, the scene does not fit it, or the model is invalid; the
        message names the file and the element, node, cable or value.
    """
    check_physical_range(scene)
    try:
        mesh = scene.load_mesh()
    except MeshError as err:
        raise SceneError(f"{_model_error_location(scene, 'the mesh')}: {err}") from None
    fixed = fixed_node_indices(scene, mesh.points)
    cavities = []
    for k, c in enumerate(scene.cavities):
        try:
            surface = scene.load_cavity_surface(c)
        except MeshError as err:
            where = _model_error_location(scene, f"cavity {k} ")
            raise SceneError(f"{where}: cavity {k} {c.name!r}: {err}") from None
        cavities.append(
            (c.name, surface.points, surface.triangles, c.control, c.min_input, c.max_input)
        )
    try:
        return _fem.Model(
            mesh.points,
            mesh.tets,
            law=scene.law,
            young_modulus=scene.young_modulus,
            poisson_ratio=scene.poisson_ratio,
            density=scene.density,
            total_mass=scene.total_mass,
            gravity=np.asarray(scene.gravity, dtype=np.float64),
            fixed_nodes=fixed.tolist(),
            fixed_dofs=fixed_dof_pairs(scene, mesh.points),
            cables=[(c.name, c.pull_point, c.attach, c.max_displacement) for c in scene.cables],
            effectors=[(e.name, e.point) for e in scene.effectors],
            embed_tolerance=scene.embed_tolerance,
            cavities=cavities,
            element_young_modulus=element_young_modulus(scene, mesh),
        )
    except _fem.InputError as err:
        raise SceneError(f"{_model_error_location(scene, str(err))}: {err}") from None


#: Largest material and load values a model is built with: beyond them no material or
#: robot exists, and the solver's products overflow (a modulus of 1e300 Pa never settles).
PHYSICAL_LIMITS = {
    "young_modulus": (1e13, "Pa"),  # ten times diamond's
    "density": (1e5, "kg/m^3"),  # four times osmium's
    "total_mass": (1e6, "kg"),
    "gravity": (1e4, "m/s^2"),  # a thousand g
}


def check_physical_range(scene: Scene) -> None:
    """Refuse material and gravity values beyond `PHYSICAL_LIMITS` (or not finite).

    Raises
    ------
    SceneError
        Naming the scene file's line, the key, the value and the limit.
    """
    values = {
        "young_modulus": scene.young_modulus,
        "density": scene.density,
        "total_mass": scene.total_mass,
        "gravity": float(np.max(np.abs(np.asarray(scene.gravity, dtype=np.float64)))),
    }
    for key, value in values.items():
        limit, unit = PHYSICAL_LIMITS[key]
        if math.isnan(value) and key in ("density", "total_mass"):
            continue  # the scene gives the other one
        if not abs(value) <= limit:
            what = "a gravity component" if key == "gravity" else key
            raise SceneError(
                f"{_model_error_location(scene, key)}: {what} of {scene.name} = {value:g} "
                f"{unit} is beyond {limit:g} {unit}, more than any material or robot has"
            )


_MODEL_ERROR_KEYS = (
    (re.compile(r"^cable (\d+)\b.*attachment point"), "cable", "attach"),
    (re.compile(r"^cable (\d+)\b.*pull_point"), "cable", "pull_point"),
    (re.compile(r"^cable (\d+)\b.*max_displacement"), "cable", "max_displacement"),
    (re.compile(r"^cable (\d+)\b"), "cable", None),
    (re.compile(r"^effector (\d+)\b"), "effector", "point"),
    (re.compile(r"^cavity (\d+)\b"), "cavity", "surface"),
    (re.compile(r"^(?:fixed node|no fixed nodes|every node is fixed)()"), "fixed", None),
    (re.compile(r"^(?:young_modulus|poisson_ratio|density|total_mass)()"), "material", None),
    (re.compile(r"^gravity()"), "gravity", "acceleration"),
    (re.compile(r"^(?:the mesh|element|node)()"), "mesh", "file"),
)


def _model_error_location(scene: Scene, message: str) -> str:
    """``file:line`` of the table a model error is about, when the scene file says it."""
    if scene.path is None:
        return "scene"
    try:
        source = SourceText(scene.path, scene.path.read_text(encoding="utf-8"))
    except OSError:
        return str(scene.path)
    for pattern, table, key in _MODEL_ERROR_KEYS:
        m = pattern.match(message)
        if m:
            index = int(m.group(1)) if m.group(1) else None
            line = source.line_of(table, key, index) or source.line_of(table, None, index)
            if line:
                return f"{scene.path}:{line}"
    return str(scene.path)


def check_servo_scene(scene: Scene) -> None:
    """Refuse a scene a servo loop cannot run on: one without cables or without effectors.

    Raises
    ------
    SceneError
        Naming the scene file and what it lacks.
    """
    missing = []
    if not scene.cables and not scene.cavities:
        missing.append("no [[cable]] or [[cavity]] (nothing to actuate)")
    if not scene.effectors:
        missing.append("no [[effector]] (no point to steer)")
    if missing:
        where = scene.path if scene.path is not None else f"scene {scene.name!r}"
        raise SceneError(
            f"{where}: has {' and '.join(missing)}; a servo run needs at least one actuator "
            "(cable or cavity) and one effector"
        )
