"""Print the values and seed of the next pile the resumed calibration would run, then stop."""
import json, sys
import dem.rigs.calibration as C
def pile(self, values, seed, dt_fraction=None):
    print(json.dumps({"values": dict(values), "seed": int(seed), "dt_fraction": dt_fraction}), flush=True)
    raise SystemExit(0)
C.PileSimulator.pile = pile
from app.cli import main
main(sys.argv[1:])
