"""`reposelab shape`: build one particle template and print its quality report."""
from __future__ import annotations

import json

import shapes

NAME = "shape"
HELP = "build a particle template (seed, cluster kind, stalk or mesh) and print its quality report"
KINDS = ("seed",) + shapes.CLUSTER_KINDS + ("stalk", "mesh")
MM = 1e-3


def add_arguments(parser) -> None:
    parser.add_argument("--kind", choices=KINDS, required=True, help="what to build")
    parser.add_argument("--size-mm", type=float, default=None,
                        help="cluster geometric-mean size (default: the paper's representative 8 mm)")
    parser.add_argument("--grid", type=int, default=None, help="fill grid cells per axis (default: the paper's 30)")
    parser.add_argument("--smoothing", type=float, default=None,
                        help="fill smoothing >= 1 (default: the paper's 10/8/6; a spheroid given one is auto-filled)")
    parser.add_argument("--min-radius-mm", type=float, default=None, help="smallest fill sphere (default: the paper's 0)")
    parser.add_argument("--max-spheres", type=int, default=None, help="cap the number of fill spheres")
    parser.add_argument("--length-mm", type=float, default=None, help="stalk length (measured 7.11-128.77 mm)")
    parser.add_argument("--diameter-mm", type=float, default=None, help="stalk diameter (measured 1.53-5.78 mm)")
    parser.add_argument("--ridge-depth-mm", type=float, default=None, help="stalk: largest groove between chain spheres")
    parser.add_argument("--mesh", default=None, help="closed STL/OBJ/PLY file to fill (--kind mesh)")
    parser.add_argument("--mesh-units", default="mm", choices=["mm", "m", "cm", "um"], help="unit of the mesh file")
    parser.add_argument("--density-kg-m3", type=float, default=None,
                        help="mesh density (default: the material card's cluster density)")
    parser.add_argument("--rng-seed", type=int, default=None, help="seed: draw one seed from the measured sizes")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def _mm(value):
    return None if value is None else value * MM


def build(args) -> shapes.ParticleTemplate:
    data = shapes.load_shape_data()
    if args.kind == "seed":
        return shapes.seed_template(rng_seed=args.rng_seed, data=data)
    if args.kind == "stalk":
        if args.length_mm is None or args.diameter_mm is None:
            raise ValueError("--kind stalk needs --length-mm and --diameter-mm (measured 7.11-128.77 and 1.53-5.78 mm)")
        return shapes.stalk_template(_mm(args.length_mm), _mm(args.diameter_mm), _mm(args.ridge_depth_mm), data=data)
    if args.kind == "mesh":
        if args.mesh is None:
            raise ValueError("--kind mesh needs --mesh FILE (a closed STL, OBJ or PLY)")
        mesh = shapes.load_mesh(args.mesh, units=args.mesh_units)
        density = data.density_kg_m3["cluster"] if args.density_kg_m3 is None else args.density_kg_m3
        return shapes.mesh_template(mesh, density, grid_cells=args.grid,
                                    smoothing=1.0 if args.smoothing is None else args.smoothing,
                                    min_radius_m=_mm(args.min_radius_mm), max_spheres=args.max_spheres,
                                    name=f"mesh/{args.mesh}", data=data)
    return shapes.cluster_template(args.kind, size_m=_mm(args.size_mm), grid_cells=args.grid, smoothing=args.smoothing,
                                   min_radius_m=_mm(args.min_radius_mm), max_spheres=args.max_spheres, data=data)


def _text(report: shapes.QualityReport) -> str:
    rows = report.summary_rows()
    rows += [(f"build.{k}", v) for k, v in report.to_dict()["build"].items()]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def run(args) -> int:
    report = shapes.quality_report(build(args))
    print(json.dumps(report.to_dict(), indent=2) if args.json else _text(report))
    return 0
