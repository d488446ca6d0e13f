"""A/B of numba's parallel chunk size (static split vs dynamic chunks) on 2 threads, interleaved.
Run from the repository root: .venv/bin/python results/speed-zen3-2026-12-21/chunks_ab.py"""
import contextlib
import io
import json
import sys

import numba

from app.cli import main


def bench(args):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        main(args)
    return json.loads(buf.getvalue())


sizes = [int(s) for s in (sys.argv[1] if len(sys.argv) > 1 else "0,128,512").split(",")]
reps = int(sys.argv[2]) if len(sys.argv) > 2 else 2
bench(["bench", "aor", "--n", "300", "--threads", "2", "--rolling", "relative", "--json"])  # compile
for rep in range(reps):
    for c in sizes:
        numba.set_parallel_chunksize(c)
        pile = bench(["bench", "pile", "--n", "20000", "--steps", "2000", "--threads", "2", "--json"])
        aor = bench(["bench", "aor", "--n", "4000", "--threads", "2", "--rolling", "relative", "--json"])
        print(json.dumps({"rep": rep, "chunksize": c, "pile_20k_Mps": round(pile["particle_steps_per_s"] / 1e6, 3),
                          "aor_4000_Mps": round(aor["particle_steps_per_s"] / 1e6, 3),
                          "aor_angle_deg": round(aor["angle_of_repose_deg"], 3)}), flush=True)
numba.set_parallel_chunksize(0)
