"""`reposelab gui` (also `reposelab` with no command): the browser lab on 127.0.0.1."""
from __future__ import annotations

import time

from dem.materials import DEFAULT_MATERIAL_CARD

NAME = "gui"
HELP = "start the browser lab (viser) and print its URL; serves until Ctrl-C"


def add_arguments(parser) -> None:
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to bind (default 127.0.0.1, this machine only; 0.0.0.0 opens it to the network)")
    parser.add_argument("--port", type=int, default=8080,
                        help="port (default 8080; if taken the next free one is used and printed)")
    parser.add_argument("--material", default=str(DEFAULT_MATERIAL_CARD), help="material card (TOML); default: Longgu 31")
    parser.add_argument("--particles", type=int, default=1000, help="particles in the Pile tab's first run")
    parser.add_argument("--light-rendering", action="store_true",
                        help="no environment map or shadows, 20-triangle spheres (software WebGL, slow machines)")


def run(args) -> int:
    if not (0 <= args.port <= 65535):
        raise ValueError(f"--port {args.port}: choose 0 to 65535")
    from app.gui.engine import PileSettings
    from app.gui.lab import start_lab, stop_lab

    lab = start_lab(args.host, args.port, card_path=args.material, light_rendering=args.light_rendering,
                    pile_settings=PileSettings(n_particles=args.particles))
    shown = "localhost" if args.host in ("127.0.0.1", "localhost") else args.host
    moved = "" if lab.port == args.port or args.port == 0 else f" (port {args.port} was taken)"
    print(f"reposelab lab: http://{shown}:{lab.port}{moved}  — Ctrl-C to stop", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        print("stopping", flush=True)
    finally:
        stop_lab(lab)
    return 0
