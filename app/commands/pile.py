"""`reposelab pile`: run the lifting-cylinder angle-of-repose test headless."""
from __future__ import annotations

import json

from app.io import SNAPSHOT_SUFFIXES, check_output_path, write_snapshot
from dem.contact import FORCE_VELOCITIES, ROLLING_MODELS, ContactModel
from dem.materials import DEFAULT_MATERIAL_CARD, load_card_table, load_material_card
from dem.rigs.lifting_cylinder import DEFAULT_DT_FRACTION, FILL_PACKINGS, LiftingCylinderGeometry, LiftingCylinderTest
from dem.simulation import set_threads

NAME = "pile"
HELP = "run the lifting-cylinder angle-of-repose test and print the measured angle"


def add_material_arguments(parser) -> None:
    parser.add_argument("--material", default=str(DEFAULT_MATERIAL_CARD), help="material card (TOML); default: Longgu 31")
    parser.add_argument("--contact-set", default="calibrated", help="table of pair parameters in the card (default: calibrated)")
    parser.add_argument("--set", dest="assignments", action="append", default=[], metavar="PAIR.PARAM=VALUE",
                        help="override a pair parameter, e.g. seed-steel.rolling_friction=0.09 (repeatable)")
    parser.add_argument("--rolling", choices=list(ROLLING_MODELS), default=None,
                        help="rolling-resistance model; default: the card's [calibration] rolling, else 'edem'")
    parser.add_argument("--force-velocity", choices=list(FORCE_VELOCITIES), default=None,
                        help="the velocity the damping and rolling terms see (dem/contact.py); default: the card's "
                             "[calibration] force_velocity, else 'predicted'")


def materials_from_args(args):
    materials = load_material_card(args.material, args.contact_set)
    for assignment in args.assignments:
        materials = materials.with_assignment(assignment)
    materials.validate()
    return materials


def add_arguments(parser) -> None:
    parser.add_argument("--component", default="seed", help="particle material (seed; clusters and stalks come with clumps)")
    parser.add_argument("--n", type=int, default=4000, help="number of particles")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the fill")
    add_material_arguments(parser)
    d = LiftingCylinderGeometry()
    parser.add_argument("--cylinder-diameter-mm", type=float, default=d.cylinder_inner_diameter_m * 1e3)
    parser.add_argument("--cylinder-height-mm", type=float, default=d.cylinder_height_m * 1e3)
    parser.add_argument("--fill-top-mm", type=float, default=d.fill_top_m * 1e3, help="top of the insertion region")
    parser.add_argument("--fill-bottom-mm", type=float, default=d.fill_bottom_m * 1e3,
                        help="bottom of the insertion region (raise it for a taller pour)")
    parser.add_argument("--fill-packing", choices=FILL_PACKINGS, default=None,
                        help="where the particles start: a jittered lattice or random places (see "
                             "dem.rigs.lifting_cylinder.random_pack_cylinder); default: the one a calibrated "
                             f"card was calibrated with, else {d.fill_packing}")
    parser.add_argument("--base-diameter-mm", type=float, default=0.0,
                        help="0: infinite plate (default); >0: fixed-base disc of this diameter")
    parser.add_argument("--fill-time-s", type=float, default=d.fill_time_s)
    parser.add_argument("--lift-speed-m-s", type=float, default=d.lift_speed_m_s)
    parser.add_argument("--lift-height-mm", type=float, default=d.lift_height_m * 1e3)
    parser.add_argument("--rest-max-s", type=float, default=d.rest_max_s)
    parser.add_argument("--radius-sd-mm", type=float, default=0.0, help="standard deviation of seed radii (normal, truncated at 2 sd)")
    parser.add_argument("--sides", type=int, default=8, help="azimuthal sides the angle is read on (>= 4)")
    parser.add_argument("--dt-fraction", type=float, default=None,
                        help="timestep as a fraction of the Rayleigh time (default: the one a calibrated card was "
                             f"calibrated at, else {DEFAULT_DT_FRACTION})")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--snapshot", default=None, help="write the final pile (.vtk, .ply or .npz)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def geometry_from_args(args) -> LiftingCylinderGeometry:
    packing = card_fill_packing(args.material) if args.fill_packing is None else args.fill_packing
    return LiftingCylinderGeometry(
        cylinder_inner_diameter_m=args.cylinder_diameter_mm * 1e-3, cylinder_height_m=args.cylinder_height_mm * 1e-3,
        fill_top_m=args.fill_top_mm * 1e-3, fill_bottom_m=args.fill_bottom_mm * 1e-3, fill_time_s=args.fill_time_s,
        lift_speed_m_s=args.lift_speed_m_s, lift_height_m=args.lift_height_mm * 1e-3, rest_max_s=args.rest_max_s,
        base_diameter_m=args.base_diameter_mm * 1e-3, fill_packing=packing)


def seed_radius_m(card_path) -> float:
    return float(load_card_table(card_path)["shape"]["seed"]["model_radius_m"]["value"])


def _calibrated_with(card_path, key: str, default):
    """A setting from the card's [calibration] table (written by `reposelab calibrate`), else `default`."""
    return load_card_table(card_path).get("calibration", {}).get(key, default)


def card_dt_fraction(card_path) -> float:
    """The timestep a card written by `reposelab calibrate` was calibrated at; DEFAULT_DT_FRACTION
    for other cards. Its values hold at that step only: EDEM's rolling torque creeps with dt."""
    return float(_calibrated_with(card_path, "dt_fraction", DEFAULT_DT_FRACTION))


def card_force_velocity(card_path) -> str:
    """The force velocity a card written by `reposelab calibrate` was calibrated with; the
    engine's default for other cards (its values hold with that integrator, as with the step)."""
    return str(_calibrated_with(card_path, "force_velocity", ContactModel().force_velocity))


def card_rolling(card_path) -> str:
    """The rolling model a card written by `reposelab calibrate` was calibrated with; the engine's
    default for other cards. A calibrated rolling friction means nothing under another model."""
    return str(_calibrated_with(card_path, "rolling", ContactModel().rolling))


def contact_model_from_args(args) -> ContactModel:
    force_velocity = card_force_velocity(args.material) if args.force_velocity is None else args.force_velocity
    rolling = card_rolling(args.material) if args.rolling is None else args.rolling
    return ContactModel(rolling=rolling, force_velocity=force_velocity)


def card_fill_packing(card_path) -> str:
    """The fill a card written by `reposelab calibrate` was calibrated with (its [calibration]
    geometry); the rig's default for other cards. The fill moves the angle (README, "The fill")."""
    geometry = _calibrated_with(card_path, "geometry", {})
    return str(geometry.get("fill_packing", LiftingCylinderGeometry().fill_packing))


def run(args) -> int:
    set_threads(args.threads)
    if args.snapshot:
        check_output_path(args.snapshot, "snapshot", SNAPSHOT_SUFFIXES)
    materials = materials_from_args(args)
    test = LiftingCylinderTest(materials, contact_model_from_args(args), n_particles=args.n, seed=args.seed,
                               component=args.component, radius_m=seed_radius_m(args.material),
                               radius_sd_m=args.radius_sd_mm * 1e-3, geometry=geometry_from_args(args),
                               dt_fraction=card_dt_fraction(args.material) if args.dt_fraction is None
                               else args.dt_fraction, n_sides=args.sides)
    result = test.run()
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        sides = ", ".join("-" if a is None else f"{a:.1f}" for a in result.to_json()["angles_by_side_deg"])
        print(f"angle of repose {result.angle_of_repose_deg:.2f} deg (sides: {sides}); "
              f"{result.n_particles} particles, {result.steps} steps, {result.sim_time_s:.2f} s simulated "
              f"in {result.wall_time_s:.1f} s")
    if args.snapshot:  # after the result is printed: a full disk loses the file, not the pile
        write_snapshot(args.snapshot, result.positions_m, result.radii_m)
    return 0
