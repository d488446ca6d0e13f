"""Carry the closure's piles from the 0.44 m rig (fill top 0.43 m) to the 0.51 m rig (fill top
0.50 m) of the same 56 mm cylinder, under the new rig's calibration name and run keys.

Why this is not a recomputation skipped: the random fill places every particle below the height
its own draw needs (dem.rigs.lifting_cylinder.random_pack_cylinder), which the fill top only bounds,
and the cylinder's upper 30-plus mm are never touched. A pile that fits under both tops is the
same pile; `same_pile.py` reruns one stored pile on the new rig and compares every output.

usage: .venv/bin/python results/mixture-narrow-2026-12-24/carry_piles.py OLD.sqlite NEW.sqlite"""
import sys
sys.path.insert(0, ".")
from dem.rigs.calibration import load_calibration_config
from doe.runstore import RunStore, run_key

CLOSURE = "results/mixture-narrow-2026-12-24/mixture-closure.toml"
OLD_RIG = {"geometry": {"cylinder_height_m": 0.44, "fill_top_m": 0.43}}


def names():
    old = load_calibration_config("mixture", CLOSURE, overrides=OLD_RIG).simulator.fingerprint()
    new = load_calibration_config("mixture", CLOSURE)
    return f"mixture-{old}", f"mixture-{new.simulator.fingerprint()}", list(new.factors["name"])


if __name__ == "__main__":
    old_name, new_name, factors = names()
    with RunStore(sys.argv[1]) as src, RunStore(sys.argv[2]) as dst:
        runs = src.runs(old_name + "/")
        outputs = [c for c in runs.columns if c not in ["key", "stage", "seed", "code_version", "started_at",
                                                        "finished_at"] + factors]
        for r in runs.to_dict("records"):
            inputs = {k: float(r[k]) for k in factors}
            stage = new_name + r["stage"][len(old_name):]
            dst.commit_run(run_key(stage, inputs, int(r["seed"])), stage, inputs, int(r["seed"]),
                           {k: r[k] for k in outputs if r[k] == r[k]}, r["started_at"], r["finished_at"],
                           code_version=r["code_version"])
        print(f"{len(runs)} piles of {old_name} carried to {new_name}; {dst.count()} in {sys.argv[2]}")
