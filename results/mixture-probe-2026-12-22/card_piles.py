"""Whole piles of the default mixture calibration's rig at the material card's own values of
its nine factors (the cross-component pairs), on one thread each, side by side: the angle the
card gives the assumed mixture, whether the reader can read it, and what a pile costs.

usage: python card_piles.py SEED [SEED ...]   (one JSON line per pile)
"""
import json
import sys
from concurrent.futures import ProcessPoolExecutor

from dem.materials import load_material_card
from dem.rigs.calibration import load_calibration_config

OVERRIDES = {"calibration": {"target": {"value": 27.0, "source": "unused: these piles only read the card"},
                             "threads": 1}}


def card_values(cfg) -> dict:
    card = load_material_card(cfg.simulator.card_path, cfg.simulator.contact_set)
    return {r.name: float(getattr(card.pair(*r.pair.split("-")), r.parameter)) for r in cfg.factors.itertuples()}


def one(seed: int) -> dict:
    cfg = load_calibration_config("mixture", overrides=OVERRIDES)
    values = card_values(cfg)
    out = cfg.simulator(__import__("pandas").DataFrame([{**values, "seed": seed}])).iloc[0].to_dict()
    return {"seed": seed, "values": values, **out}


if __name__ == "__main__":
    seeds = [int(s) for s in sys.argv[1:]]
    with ProcessPoolExecutor(len(seeds)) as pool:
        for out in pool.map(one, seeds):
            print(json.dumps(out), flush=True)
