"""`reposelab study-pile`: one protocol or modelling change at a time against the baseline pile."""
from __future__ import annotations

import json

from app.commands.pile import add_material_arguments, materials_from_args, seed_radius_m
from dem.rigs.lifting_cylinder import LiftingCylinderGeometry
from dem.rigs.protocol_study import VARIANTS, run_variant
from dem.simulation import set_threads

NAME = "study-pile"
HELP = "what moves the lifting-cylinder angle: rolling model, lift speed, size spread, base, pour, reading"


def add_arguments(parser) -> None:
    parser.add_argument("--n", type=int, default=3000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--only", nargs="+", default=None, choices=[v.name for v in VARIANTS])
    parser.add_argument("--threads", type=int, default=None)
    add_material_arguments(parser)
    parser.add_argument("--json", action="store_true")


def run(args) -> int:
    set_threads(args.threads)
    materials = materials_from_args(args)
    radius = seed_radius_m(args.material)
    for variant in VARIANTS:
        if args.only and variant.name not in args.only:
            continue
        for seed in args.seeds:
            row = run_variant(materials, variant, args.n, seed, radius, LiftingCylinderGeometry())
            if args.json:
                print(json.dumps(row), flush=True)
            else:
                print(f"{row['variant']:16s} seed {seed}: {row['angle_deg']:6.2f} deg (cone {row['cone_angle_deg']:5.1f}, "
                      f"H {row['height_mm']:.1f} mm, toe {row['toe_radius_mm']:.1f} mm) {row['what']}", flush=True)
                for label, angle in row.get("readings", {}).items():
                    print(f"{'':16s}   read as {label}: {angle:.2f} deg", flush=True)
    return 0
