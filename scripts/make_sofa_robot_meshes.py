#!/usr/bin/env python3
"""Generate softservo's own tetrahedral meshes of SOFA's Trunk and Finger with gmsh.

The shapes come from the parameters below (measured on the SOFA SoftRobots meshes, see
meshes/README.md), never from SOFA's nodes. Coordinates are those of SOFA's scenes, in mm:

- Trunk: a cone along +z (radius 13 mm at the fixed base z = 0, 5 mm at the tip z = 195)
  with ten V-shaped grooves that leave a core of 2-2.5 mm radius between its segments.
- Finger: a 15 mm thick plate (0 <= z <= 15) cut from a profile in the xy plane: a bar
  along -x from the fixed end x = 0 to a rounded tip at x = -103.37, with two V notches
  in its upper (y = 15) side.

Examples
--------
    .venv/bin/python scripts/make_sofa_robot_meshes.py trunk     # meshes/trunk.vtu
    .venv/bin/python scripts/make_sofa_robot_meshes.py finger    # meshes/finger.vtu
    .venv/bin/python scripts/make_sofa_robot_meshes.py trunk --size 3 --out x.vtu
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path

import meshio
import numpy as np

from make_diamond_mesh import Variant  # size, accepted tet counts, output file

REPO = Path(__file__).resolve().parent.parent

#: Trunk: length, base and tip radius (mm).
TRUNK_LENGTH, TRUNK_BASE_RADIUS, TRUNK_TIP_RADIUS = 195.0, 13.0, 5.0
#: Trunk grooves: (z where the groove leaves the cone below, z of its bottom, z where it
#: meets the cone above, radius of the core at its bottom), mm. Measured on SOFA's mesh.
TRUNK_GROOVES = (
    (20.48, 24.0, 27.41, 2.5),
    (37.32, 41.5, 45.53, 2.5),
    (54.22, 59.0, 63.56, 2.5),
    (72.15, 76.5, 80.65, 2.5),
    (89.78, 94.0, 98.03, 2.0),
    (105.92, 111.5, 116.71, 2.0),
    (124.04, 129.0, 133.63, 2.0),
    (142.16, 146.5, 150.55, 2.0),
    (160.29, 164.0, 167.47, 2.0),
    (178.41, 181.5, 184.38, 2.0),
)
#: Finger: thickness along z and the profile's corners in the xy plane, mm, counter-
#: clockwise from the fixed end; the tip is a quarter circle of radius FINGER_TIP_RADIUS
#: from (x_tip + r, 15) to (x_tip, 15 - r).
FINGER_THICKNESS = 15.0
FINGER_TIP_X, FINGER_TIP_RADIUS = -103.37, 10.0
FINGER_UPPER = (
    (0.0, 5.0),
    (-10.0, 5.0),
    (-17.67, 15.0),
    (-32.67, 15.0),
    (-40.35, 5.0),
    (-48.02, 15.0),
    (-63.02, 15.0),
    (-70.69, 5.0),
    (-78.37, 15.0),
)


# Trunk: about SOFA's element count (709 nodes, 1,972 tets); Finger: finer than SOFA's
# very coarse 389 tets (a 15 mm bar with 5 mm necks), still cheap. gmsh 4.15.2.
VARIANTS = {
    "trunk": Variant(size=8.0, tets=(1900, 2300), out="meshes/trunk.vtu"),
    "finger": Variant(size=6.0, tets=(1200, 1450), out="meshes/finger.vtu"),
}


def trunk_radius(z: float) -> float:
    """Outer radius of the Trunk's cone at height z (mm)."""
    return TRUNK_BASE_RADIUS + (TRUNK_TIP_RADIUS - TRUNK_BASE_RADIUS) * z / TRUNK_LENGTH


def trunk_profile() -> list[tuple[float, float]]:
    """(r, z) corners of the Trunk's half cross-section, from the base's centre round."""
    pts = [(0.0, 0.0), (TRUNK_BASE_RADIUS, 0.0)]
    for lo, bottom, hi, core in TRUNK_GROOVES:
        pts += [(trunk_radius(lo), lo), (core, bottom), (trunk_radius(hi), hi)]
    return [*pts, (TRUNK_TIP_RADIUS, TRUNK_LENGTH), (0.0, TRUNK_LENGTH)]


def build_trunk(gmsh) -> None:
    occ = gmsh.model.occ
    pts = [occ.addPoint(r, 0.0, z) for r, z in trunk_profile()]
    lines = [occ.addLine(a, b) for a, b in zip(pts, pts[1:] + pts[:1], strict=True)]
    surface = occ.addPlaneSurface([occ.addCurveLoop(lines)])
    occ.revolve([(2, surface)], 0, 0, 0, 0, 0, 1, 2 * math.pi)
    occ.removeAllDuplicates()


def build_finger(gmsh) -> None:
    occ = gmsh.model.occ
    r, x_tip = FINGER_TIP_RADIUS, FINGER_TIP_X
    top = [occ.addPoint(x, y, 0.0) for x, y in FINGER_UPPER]
    arc_start = occ.addPoint(x_tip + r, 15.0, 0.0)
    centre = occ.addPoint(x_tip + r, 15.0 - r, 0.0)
    arc_end = occ.addPoint(x_tip, 15.0 - r, 0.0)
    tip_low = occ.addPoint(x_tip, 0.0, 0.0)
    root = occ.addPoint(0.0, 0.0, 0.0)
    chain = [*top, arc_start]
    curves = [occ.addLine(a, b) for a, b in itertools.pairwise(chain)]
    curves.append(occ.addCircleArc(arc_start, centre, arc_end))
    curves += [occ.addLine(arc_end, tip_low), occ.addLine(tip_low, root)]
    curves.append(occ.addLine(root, top[0]))
    surface = occ.addPlaneSurface([occ.addCurveLoop(curves)])
    occ.extrude([(2, surface)], 0, 0, FINGER_THICKNESS)


def generate(robot: str, size: float) -> meshio.Mesh:
    """Mesh ``robot`` with element size ``size`` (mm); positively oriented tets."""
    import gmsh

    gmsh.initialize(["-noenv"], readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.option.setNumber("Mesh.RandomSeed", 1)
        gmsh.model.add(robot)
        (build_trunk if robot == "trunk" else build_finger)(gmsh)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.25 * size)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.option.setNumber("Mesh.Optimize", 1)
        gmsh.option.setNumber("Mesh.OptimizeNetgen", 1)
        gmsh.model.mesh.generate(3)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        _, elem_nodes = gmsh.model.mesh.getElementsByType(4)
    finally:
        gmsh.finalize()
    index = {int(t): i for i, t in enumerate(tags)}
    points = np.asarray(coords, dtype=np.float64).reshape(-1, 3)
    tets = np.array([index[int(t)] for t in elem_nodes], dtype=np.int64).reshape(-1, 4)
    used = np.unique(tets)
    remap = np.full(points.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    points, tets = points[used], remap[tets]
    a = points[tets]
    det = np.einsum("ij,ij->i", np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]), a[:, 3] - a[:, 0])
    tets[det < 0] = tets[det < 0][:, [0, 2, 1, 3]]
    return meshio.Mesh(points, [("tetra", tets)])


def report(mesh: meshio.Mesh) -> dict:
    """Counts, volume, bounding box and shape quality (radius ratio) of a tet mesh."""
    p, t = mesh.points, mesh.cells_dict["tetra"]
    a = p[t]
    e1, e2, e3 = a[:, 1] - a[:, 0], a[:, 2] - a[:, 0], a[:, 3] - a[:, 0]
    vol = np.einsum("ij,ij->i", np.cross(e1, e2), e3) / 6.0
    faces = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
    area = sum(
        0.5 * np.linalg.norm(np.cross(a[:, j] - a[:, i], a[:, k] - a[:, i]), axis=1)
        for i, j, k in faces
    )
    r_in = 3.0 * vol / area
    # Circumradius from |a|^2 |b|^2 |c|^2 formula of the edge vectors at vertex 0.
    num = np.linalg.norm(
        np.einsum("i,ij->ij", (e1 * e1).sum(1), np.cross(e2, e3))
        + np.einsum("i,ij->ij", (e2 * e2).sum(1), np.cross(e3, e1))
        + np.einsum("i,ij->ij", (e3 * e3).sum(1), np.cross(e1, e2)),
        axis=1,
    )
    r_circ = num / (12.0 * vol)
    ratio = 3.0 * r_in / r_circ
    return {
        "nodes": int(p.shape[0]),
        "tets": int(t.shape[0]),
        "volume_mm3": float(vol.sum()),
        "bbox_min_mm": p.min(0).round(3).tolist(),
        "bbox_max_mm": p.max(0).round(3).tolist(),
        "radius_ratio_min": float(ratio.min()),
        "radius_ratio_mean": float(ratio.mean()),
        "min_tet_volume_mm3": float(vol.min()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("robot", choices=sorted(VARIANTS))
    parser.add_argument("--size", type=float, default=None, help="element size, mm")
    parser.add_argument("--out", type=Path, default=None, help="output .vtu")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    args = parser.parse_args(argv)
    variant = VARIANTS[args.robot]
    size = args.size if args.size is not None else variant.size
    mesh = generate(args.robot, size)
    info = report(mesh)
    out = args.out if args.out is not None else REPO / variant.out
    committed = args.size is None and args.out is None
    lo, hi = variant.tets
    if committed and not lo <= info["tets"] <= hi:
        print(f"{args.robot}: {info['tets']} tets, outside {lo}-{hi}", file=sys.stderr)
        return 1
    meshio.write(out, mesh, file_format="vtu")
    info["file"] = str(out)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        for key, value in info.items():
            print(f"{key:20s} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
