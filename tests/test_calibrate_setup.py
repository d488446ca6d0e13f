"""Calibration set-up and the extended path, without DEM: the defaults come from the paper's tables,
the ascent follows the path past the screening region as far as the target needs, stops at
physical limits, and values outside the measured ranges of Tables 2-5 are flagged."""
import json
import pickle
from dataclasses import fields
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from app.commands.calibrate import (choose_moving, import_results, moving_note, run_calibration, spread_note,
                                    write_outputs)
from dem.rigs.card_protocol import CardProtocol
from dem.materials import DEFAULT_MATERIAL_CARD, load_card_table, load_material_card
from dem.rigs.calibration import (PileSimulator, load_calibration_config, paper_table07, paper_table10_steps,
                                  range_flags)
from dem.rigs.lifting_cylinder import DEFAULT_DT_FRACTION
from doe.paper import pb_factors, text_claims
from doe.reproduce import reproduce_paper
from doe.runstore import RunStore


def test_seed_defaults_are_table7_levels_and_table10_steps_through_the_label_swap():
    cfg = load_calibration_config("seed")
    t7, names = pb_factors()
    f = cfg.factors.set_index("name")
    assert list(f.index) == [x.name for x in t7]
    for x in t7:
        assert (f.loc[x.name, "low"], f.loc[x.name, "high"]) == (x.low, x.high)
    # the config's mapping of Table 10's printed labels is the one doe.reproduce finds from the text
    mapping = reproduce_paper()["factor_labels"]["mapping"]
    assert mapping == {"C": "B", "D": "E", "E": "C"}
    printed = text_claims()["ascent_start_and_steps"]["step_sizes"]  # in Table 10's labels
    assert {mapping[k]: v for k, v in printed.items()} == {k: cfg.steps[k] for k in ("B", "E", "C")}
    assert paper_table10_steps() == printed
    # each printed step is a quarter of its Table 7 range: the rule the others follow
    for letter in ("B", "E", "C"):
        low, high, _ = paper_table07()[letter]
        assert cfg.steps[letter] == pytest.approx((high - low) / 4)
    for letter in ("A", "D", "F"):
        assert cfg.steps[letter] == pytest.approx((f.loc[letter, "high"] - f.loc[letter, "low"]) / 4)
    pairs = dict(zip(f.index, zip(f["pair"], f["parameter"])))
    assert pairs == {"A": ("seed-seed", "static_friction"), "B": ("seed-seed", "rolling_friction"),
                     "C": ("seed-seed", "restitution"), "D": ("seed-steel", "static_friction"),
                     "E": ("seed-steel", "rolling_friction"), "F": ("seed-steel", "restitution")}
    assert cfg.target_deg == 27.34 and cfg.options["n_steps"] == 5 and cfg.options["verification_replicates"] == 5
    assert cfg.options["verification_tolerance"] == 1.0 and cfg.simulator.dt_fraction == 0.1


def test_other_components_take_their_levels_from_the_measured_ranges():
    for component, pair in (("cluster", "cluster-cluster"), ("stalk", "stalk-steel")):
        cfg = load_calibration_config(component)
        f = cfg.factors.set_index(["pair", "parameter"])
        low, high = cfg.measured_ranges["static_friction"][pair]
        assert (f.loc[(pair, "static_friction"), "low"], f.loc[(pair, "static_friction"), "high"]) == (low, high)
        assert any("measured ranges of Tables 2-5" in n for n in cfg.notes)
    mixture = load_calibration_config("mixture")
    assert mixture.target_deg is None  # the paper measured no mixture angle
    assert set(mixture.factors["pair"]) == {"seed-cluster", "seed-stalk", "cluster-stalk"}
    # every factor's card value, for the comparison table, whichever order the card names its pair in
    for pair, parameter in zip(mixture.factors["pair"], mixture.factors["parameter"]):
        assert np.isfinite(mixture.paper_values[pair][parameter])
    assert mixture.paper_values["seed-cluster"]["static_friction"] == 0.52  # longgu31.toml [calibrated.seed-cluster]


def test_config_file_and_overrides_layer_over_the_defaults(tmp_path):
    f = tmp_path / "my.toml"
    f.write_text('[calibration]\nn_particles = 500\n[factors]\nonly = ["B", "E"]\n'
                 'B = { pair = "seed-seed", parameter = "rolling_friction", low = 0.05, high = 0.3 }\n'
                 '[geometry]\ncylinder_inner_diameter_m = 0.03\n')
    cfg = load_calibration_config("seed", f, {"steps": {"values": {"E": 0.02}}, "fixed": {"seed-steel.static_friction": 0.6}})
    assert list(cfg.factors["name"]) == ["B", "E"]
    assert cfg.factors.set_index("name").loc["B", "high"] == 0.3
    assert cfg.steps == {"B": pytest.approx(0.0625), "E": 0.02}
    sim = cfg.simulator
    assert sim.n_particles == 500 and sim.geometry.cylinder_inner_diameter_m == 0.03
    assert sim.materials().pair("seed", "steel").static_friction == 0.6
    assert sim.materials({"B": 0.2}).pair("seed", "seed").rolling_friction == 0.2
    bad = tmp_path / "bad.toml"
    bad.write_text('[calibration]\ncomponent = "stalk"\n')
    with pytest.raises(ValueError, match="stalk"):
        load_calibration_config("seed", bad)


def test_pile_simulator_pickles_and_its_fingerprint_tracks_the_rig():
    sim = load_calibration_config("seed").simulator
    again = pickle.loads(pickle.dumps(sim))
    assert again == sim and again.fingerprint() == sim.fingerprint()
    from dataclasses import replace
    assert replace(sim, n_particles=1000).fingerprint() != sim.fingerprint()
    assert replace(sim, threads=2).fingerprint() == sim.fingerprint()  # threads do not change a pile
    # a geometry field added later counts only away from the value the stored piles had
    from dem.rigs.calibration import _fingerprinted_geometry
    assert "lay_flat" not in _fingerprinted_geometry(sim.geometry)
    assert replace(sim, geometry=replace(sim.geometry, lay_flat=True)).fingerprint() != sim.fingerprint()
    with pytest.raises(ValueError, match="not factors"):
        sim(pd.DataFrame({"Z": [0.1], "seed": [1]}))
    with pytest.raises(ValueError, match="component"):
        replace(sim, component="chaff")


def test_a_calibrations_name_does_not_depend_on_where_the_checkout_lies(tmp_path):
    from dataclasses import replace
    sim = load_calibration_config("seed").simulator
    card = Path(sim.card_path)
    elsewhere = tmp_path / "another-clone" / card.name
    elsewhere.parent.mkdir()
    elsewhere.write_bytes(card.read_bytes())
    assert replace(sim, card_path=str(elsewhere)).fingerprint() == sim.fingerprint()
    edited = tmp_path / card.name
    edited.write_bytes(card.read_bytes() + b"\n# one more line\n")
    assert replace(sim, card_path=str(edited)).fingerprint() != sim.fingerprint()


class LinearLaw:
    """angle = intercept + sum slope_i * factor_i (actual units) + seeded noise: a rig stand-in."""

    def __init__(self, intercept, slopes, noise_sd=0.0):
        self.intercept, self.slopes, self.noise_sd = intercept, slopes, noise_sd

    def __call__(self, runs):
        y = self.intercept + sum(s * runs[n].to_numpy(float) for n, s in self.slopes.items())
        y = y + np.array([np.random.default_rng(int(s)).normal(0, self.noise_sd) for s in runs["seed"]])
        return pd.DataFrame({"angle_of_repose_deg": y}, index=runs.index)

    def mean(self, values):
        return self.intercept + sum(s * values[n] for n, s in self.slopes.items())


def _quiet(_):
    pass


LAW = LinearLaw(6.0, {"B": 80.0, "E": 100.0}, noise_sd=0.2)


class LawPile(PileSimulator):
    """The real simulator's settings and card, the linear law's angles: outputs without DEM."""

    def __call__(self, runs):
        return LAW(runs)


def test_the_path_runs_past_the_screening_region_until_it_brackets_the_target(tmp_path):
    from doe.executors import SerialExecutor

    cfg = load_calibration_config("seed")
    # rolling friction raises the angle; the target lies far beyond Table 7's rolling ranges
    law = LAW
    cfg.simulator = LawPile(**{f.name: getattr(cfg.simulator, f.name) for f in fields(cfg.simulator)})
    with RunStore(tmp_path / "s.sqlite") as store:
        out = run_calibration(cfg, store, SerialExecutor(), calibration="law", log=_quiet)
        sig = out.screening.effects.set_index("term")
        assert set(sig.index[sig["significant"]]) == {"B", "E"}
        assert out.moving == ["B", "E"] and out.direction == "ascent"
        path = out.ascent.path
        assert len(path) > 5  # extended beyond the paper's five steps
        err = path["error"].to_numpy()
        assert (np.sign(err[:-1]) != np.sign(err[1:])).any()  # the target is bracketed
        assert out.values["B"] > 0.09 and out.values["E"] > 0.05  # beyond the screening region
        assert any("extended" in n for n in out.notes) and any("outside the screening region" in n for n in out.notes)
        v = out.verification.summary.iloc[0]
        assert abs(law.mean(out.values) - 27.34) < 0.3 and abs(v["error"]) < 0.5
        flags = out.flags.set_index("name")
        assert flags.loc["B", "status"] == "above" and flags.loc["E", "status"] == "above"
        assert not flags.loc[["A", "C", "D", "F"], "flag"].any()  # held at the centre, inside Tables 2-5
        assert out.roles == {"B": "calibrated", "E": "calibrated", "A": "held", "C": "held", "D": "held", "F": "held"}
        paper = out.significance.set_index("name")  # beside the paper's Table 9 and its ascent's factors
        assert paper.loc["D", "paper_p_table9"] == 0.0004 and paper.loc["A", "paper_p_table9"] == 0.8271
        assert set(paper.index[paper["paper_significant_table9"]]) == {"C", "D", "E"}
        assert set(paper.index[paper["paper_moved_tables10_13"]]) == {"B", "C", "E"}
        cmp = out.comparison.set_index("name")
        assert cmp.loc["B", "base_card_value"] == 0.03 and cmp.loc["E", "base_card_value"] == 0.04
        n_piles = store.count()
        again = run_calibration(cfg, store, SerialExecutor(), calibration="law", log=_quiet)
        assert again.new_runs == 0 and store.count() == n_piles and again.values == out.values
    files = write_outputs(out, tmp_path / "run")
    card = load_material_card(files["card"])  # what `reposelab pile --material CARD` reads
    assert card.pair("seed", "seed").rolling_friction == pytest.approx(out.values["B"])
    assert card.pair("seed", "steel").restitution == pytest.approx(out.values["F"])  # held at Table 7's centre
    assert card.pair("cluster", "steel").static_friction == 0.59  # other pairs as in the base card
    written = load_card_table(files["card"])["calibration"]
    assert written["verification"]["n"] == cfg.options["verification_replicates"]
    # `reposelab pile --material CARD` runs at the timestep the card was calibrated at
    protocol, plain = CardProtocol.of_path(files["card"]), CardProtocol.of_path(DEFAULT_MATERIAL_CARD)
    assert protocol.calibrated and not plain.calibrated
    assert protocol.dt_fraction == cfg.simulator.dt_fraction == 0.1
    assert plain.dt_fraction == DEFAULT_DT_FRACTION
    assert protocol.geometry == plain.geometry == cfg.simulator.geometry  # the lattice fill, the whole lift
    assert protocol.force_velocity == cfg.simulator.force_velocity == "predicted"
    assert len(written["out_of_measured_range"]) == 2
    rounds = written["tables"]["verification_rounds"]  # one round: the first verification passed
    assert len(out.refinement.rounds) == 1 and rounds["columns"][0] == "round" and len(rounds["rows"]) == 1
    assert written["tables"]["screening_runs"]["columns"][:3] == ["std_order", "replicate", "seed"]
    assert written["calibrated_pairs"] == ["seed-seed", "seed-steel"]
    # a mixture calibration takes the seed pairs from this card and nothing else
    mix = load_calibration_config("mixture", overrides={"calibration": {"base_cards": [files["card"]], "target": 28.0}})
    m = mix.simulator.materials()
    assert m.pair("seed", "seed").rolling_friction == pytest.approx(out.values["B"])
    assert m.pair("seed", "steel").static_friction == pytest.approx(out.values["D"])
    assert m.pair("cluster", "cluster").static_friction == 0.71
    html = Path(files["report"]).read_text()
    assert html.count("<svg") >= 4 and "paper_p_table9" in html


MIXED = LinearLaw(28.0, {"B": 80.0, "E": -100.0}, noise_sd=0.2)


class MixedPile(PileSimulator):
    def __call__(self, runs):
        return MIXED(runs)


def test_a_descent_logs_each_factors_step_with_the_sign_it_takes(tmp_path):
    """The centre reads 29 deg, above 27.34: the path descends, B (which raises the angle) down from
    its high end and E (which lowers it) up from its low one; the log says which way each goes."""
    from doe.executors import SerialExecutor

    cfg = load_calibration_config("seed")
    cfg.simulator = MixedPile(**{f.name: getattr(cfg.simulator, f.name) for f in fields(cfg.simulator)})
    lines = []
    with RunStore(tmp_path / "s.sqlite") as store:
        out = run_calibration(cfg, store, SerialExecutor(), calibration="mixed", log=lines.append)
    assert out.direction == "descent" and out.moving == ["B", "E"]
    path = out.ascent.path
    assert path["B"].iloc[0] == 0.09 and path["B"].iloc[1] == pytest.approx(0.07)
    assert path["E"].iloc[0] == 0.01 and path["E"].iloc[1] == pytest.approx(0.02)
    assert "descent (ascent): 5 steps along B -0.02, E +0.01" in lines


def test_the_path_stops_at_a_physical_limit_and_the_optimum_says_the_target_is_out_of_reach(tmp_path):
    from doe.executors import SerialExecutor

    cfg = load_calibration_config("seed", overrides={
        "factors": {"only": ["B", "E"]}, "steps": {"values": {"B": 0.5}},
        "calibration": {"moving": ["B", "E"], "verification_replicates": 2}})
    cfg.simulator = LinearLaw(5.0, {"B": 5.0, "E": 1.0}, noise_sd=0.05)  # 15 deg at most before mu_r = 2
    with RunStore(tmp_path / "s.sqlite") as store:
        out = run_calibration(cfg, store, SerialExecutor(), calibration="limit", log=_quiet)
    assert len(out.ascent.path) == 4 and out.ascent.path["B"].max() <= 2.0  # 0.01 + 4 x 0.5 would pass 2.0
    assert any("physical limits" in n for n in out.notes)
    assert any("comes closest" in n for n in out.notes)
    assert out.optimum.chosen["predicted"].iloc[0] < 27.34 - 5


class SaturatingLaw:
    """Rolling friction (B, E) raises the angle up to 20 deg and no further; past B = 0.09 the sliding
    friction A starts to matter (its effect grows with B), while in the screening region it barely
    does (slope 1 deg per unit): the seed calibration's situation, which a one-leg path cannot
    resolve. C has a small positive, D and F small negative slopes."""

    noise_sd = 0.3

    def mean(self, v):
        rolling = min(20.0, 6.0 + 80.0 * v["B"] + 100.0 * v["E"])
        sliding = (1.0 + 2000.0 * max(0.0, v["B"] - 0.09)) * (v["A"] - 0.6)
        return rolling + sliding + 1.0 * (v["C"] - 0.39) - 1.0 * (v["D"] - 0.55) - 1.0 * (v["F"] - 0.425)

    def __call__(self, runs):
        y = [self.mean(r) + np.random.default_rng(int(r["seed"])).normal(0, self.noise_sd) for _, r in runs.iterrows()]
        return pd.DataFrame({"angle_of_repose_deg": y}, index=runs.index)


class SaturatingPile(PileSimulator):
    def __call__(self, runs):
        return SaturatingLaw()(runs)


def test_a_path_that_saturates_short_of_the_target_is_followed_by_a_second_leg_on_the_held_factors(tmp_path):
    from app.commands.calibrate import brackets
    from doe.executors import SerialExecutor

    cfg = load_calibration_config("seed")
    cfg.simulator = SaturatingPile(**{f.name: getattr(cfg.simulator, f.name) for f in fields(cfg.simulator)})
    with RunStore(tmp_path / "s.sqlite") as store:
        out = run_calibration(cfg, store, SerialExecutor(), calibration="sat", log=_quiet)
        eff = out.screening.effects.set_index("term")
        # the premise: only B and E significant; A, C point up and D, F down, all too small to count
        assert set(eff.index[eff["significant"]]) == {"B", "E"}
        assert (eff.loc[["A", "C"], "coefficient"] > 0).all() and (eff.loc[["D", "F"], "coefficient"] < 0).all()
        assert not brackets(out.ascent.path) and out.ascent.path["mean"].max() < 21.5  # 20 deg and noise
        leg = out.second_leg
        assert leg is not None and set(leg.region["name"]) == {"A", "C"}  # the factors pointing toward 27.34
        assert brackets(leg.path)
        best1 = out.ascent.best.iloc[0]
        assert (leg.path["B"] == best1["B"]).all() and (leg.path["E"] == best1["E"]).all()
        assert leg.path["A"].iloc[0] == 0.6 and leg.path["D"].iloc[0] == 0.55  # starts at the held values
        assert not set(leg.runs["seed"]) & set(out.ascent.runs["seed"])  # its own seeds
        assert set(out.surface_region["name"]) == {"A", "C"}
        assert any("second leg from that step moves" in n for n in out.notes)
        assert abs(out.verification.summary.iloc[0]["error"]) < 1.0  # noise 0.3: mean of 3 has sd 0.17
        assert out.values["A"] > 0.6 + 0.075  # moved up at least one step from where the leg began
        assert out.flags.set_index("name").loc["B", "status"] == "above"  # the first path's B, kept, is flagged
        n_piles = store.count()
        again = run_calibration(cfg, store, SerialExecutor(), calibration="sat", log=_quiet)
        assert again.new_runs == 0 and store.count() == n_piles and again.values == out.values
    files = write_outputs(out, tmp_path / "run")
    assert (Path(files["tables"]) / "ascent2_path.csv").is_file()
    assert "Second leg" in Path(files["report"]).read_text()
    # switched off, the calibration stops at the first path and says so
    cfg_off = load_calibration_config("seed", overrides={"calibration": {"second_leg": False}})
    cfg_off.simulator = cfg.simulator
    with RunStore(tmp_path / "off.sqlite") as store:
        off = run_calibration(cfg_off, store, SerialExecutor(), calibration="sat", log=_quiet)
    assert off.second_leg is None and set(off.surface_region["name"]) == {"B", "E"}
    assert off.verification.summary.iloc[0]["error"] < -5  # 20 deg is as far as B and E go
    with pytest.raises(ValueError, match="second_leg must be true or false"):
        load_calibration_config("seed", overrides={"calibration": {"second_leg": 1}})


def test_range_flags_name_side_and_measured_range():
    cfg = load_calibration_config("seed")
    values = {"A": 0.6, "B": 0.2, "C": 0.30, "D": 0.55, "E": 0.04, "F": 0.425}
    f = range_flags(values, cfg.factors, cfg.measured_ranges).set_index("name")
    assert f.loc["B", "status"] == "above" and f.loc["B", "measured_high"] == 0.07
    assert f.loc["C", "status"] == "below" and f.loc["C", "outside_screening"]
    assert f.loc["E", "status"] == "inside" and not f.loc["E", "flag"]


def test_reread_applies_the_current_reader_to_stored_piles_from_their_snapshots(tmp_path):
    from app.commands.calibrate import reread_piles
    from tests.test_dem_measure import R, cone
    x = cone(30.0, 20 * 2 * R, np.random.default_rng(2))
    np.savez_compressed(tmp_path / "pile_77.npz", positions_m=x, radii_m=np.full(len(x), R))
    np.savez_compressed(tmp_path / "pile_78.npz", positions_m=x, radii_m=np.full(len(x), R))
    with RunStore(tmp_path / "s.sqlite", version="test") as store:
        stale = {"angle_of_repose_deg": -14.9, "sides_read": 7.0, "wall_time_s": 60.0}
        store.commit_run("k77", "cal/screening", {"B": 0.01}, 77, stale, "t0", "t1")
        store.commit_run("other", "other-cal/screening", {"B": 0.01}, 78, stale, "t0", "t1")
        changed = reread_piles(store, "cal", tmp_path)
        assert list(changed["seed"]) == [77]  # another calibration's run with seed 78 is left alone
        amended = store.get("k77")
        assert amended["angle_of_repose_deg"] == pytest.approx(30.0, abs=1.0)
        assert amended["sides_read"] == 8.0 and amended["wall_time_s"] == 60.0  # the simulation's own record kept
        assert store.get("other")["angle_of_repose_deg"] == -14.9
        assert reread_piles(store, "cal", tmp_path).empty  # a second re-read changes nothing
    with pytest.raises(ValueError, match="pile snapshot"):
        from dem.rigs.calibration import reread_snapshot
        (tmp_path / "pile_x.npz").write_bytes(b"not a zip")
        reread_snapshot(tmp_path / "pile_x.npz")


def test_a_calibration_resumes_from_its_output_folder_when_its_store_is_gone(tmp_path):
    from doe.executors import SerialExecutor

    # a tolerance below the law's noise: the first verification misses, so a second round runs
    cfg = load_calibration_config("seed", overrides={"calibration": {"verification_tolerance": 0.01}})
    cfg.simulator = LawPile(**{f.name: getattr(cfg.simulator, f.name) for f in fields(cfg.simulator)})
    with RunStore(tmp_path / "first.sqlite") as store:
        first = run_calibration(cfg, store, SerialExecutor(), calibration="law", log=_quiet)
        n_piles = store.count()
    assert len(first.refinement.rounds) == 2 and any("pooled" in n for n in first.notes)
    files = write_outputs(first, tmp_path / "run")
    # round 2 verified the refit's point: the values, and the extent of their level set, are the refit's
    written = load_card_table(files["card"])["calibration"]
    assert "surface_refit2" in written["optimum_source"] and "optimum_refit2_extent" in written["tables"]
    extent = json.loads(Path(files["summary"]).read_text())["extent"]
    assert {r["factor"] for r in extent} == set(first.surface_region["name"])
    for r in extent:
        assert r["actual_min"] - 1e-9 <= first.values[r["factor"]] <= r["actual_max"] + 1e-9
    with RunStore(tmp_path / "fresh.sqlite") as store:
        assert import_results(store, tmp_path / "run", "law") == n_piles
        again = run_calibration(cfg, store, SerialExecutor(), calibration="law", log=_quiet)
        assert again.new_runs == 0 and again.values == first.values
        assert again.verification.summary.equals(first.verification.summary)
        assert import_results(store, tmp_path / "run", "law") == 0  # a second import adds nothing
        with pytest.raises(ValueError, match="rig settings differ"):
            import_results(store, tmp_path / "run", "seed-other")
    with pytest.raises(ValueError, match="not a calibration output folder"):
        with RunStore(tmp_path / "x.sqlite") as store:
            import_results(store, tmp_path, "law")


def test_a_diverging_pile_is_rerun_once_at_half_the_timestep_and_says_so(monkeypatch):
    import types
    from dem.measure import measure_pile_angle
    from dem.rigs.calibration import PileSimulator
    from dem.simulation import SimulationDiverged
    from dem.synthetic_piles import carved_cone
    x = carved_cone(25.0, 6.0, 0)
    pile = measure_pile_angle(x, np.full(len(x), 0.75e-3))
    calls = []

    def fake_pile(self, values, seed, dt_fraction=None):  # diverges at the configured timestep only
        calls.append(dt_fraction)
        if dt_fraction is None or dt_fraction >= self.dt_fraction:
            raise SimulationDiverged("a particle reached 1e3 m/s", None, 10)
        return types.SimpleNamespace(pile=pile, sim_time_s=1.0, bed_height_m=0.01, positions_m=x, radii_m=None)

    sim = load_calibration_config("seed").simulator
    monkeypatch.setattr(PileSimulator, "pile", fake_pile)
    out = sim(pd.DataFrame({"A": [0.6], "seed": [5]}))
    assert calls == [None, 0.5 * sim.dt_fraction] and out["dt_fraction"].iloc[0] == 0.5 * sim.dt_fraction
    assert out["chord_angle_deg"].iloc[0] == pytest.approx(pile.chord_angle_deg)

    def always(self, values, seed, dt_fraction=None):
        raise SimulationDiverged("a particle reached 1e3 m/s", None, 10)
    monkeypatch.setattr(PileSimulator, "pile", always)
    with pytest.raises(SimulationDiverged, match=r"seed 5, diverged at dt_fraction 0.1 and again at 0.05"):
        sim(pd.DataFrame({"A": [0.6], "seed": [5]}))


def test_a_one_factor_path_gets_a_second_surface_factor_the_next_largest_effect():
    from app.commands.calibrate import widen_region
    cfg = load_calibration_config("cluster")
    region = pd.DataFrame([{"name": "B", "unit": "1", "low": 0.11, "high": 0.15}])
    held = pd.DataFrame({"name": list("ACDEF"), "value": [0.685, 0.285, 0.625, 0.055, 0.32]})
    effects = pd.DataFrame({"term": list("BEDCAF"), "t": [4.08, 1.50, 1.42, 0.95, 0.54, 0.53],
                            "abs_t": [4.08, 1.50, 1.42, 0.95, 0.54, 0.53], "p": [0.01, 0.19, 0.21, 0.39, 0.61, 0.62]})
    wide, still_held, note = widen_region(cfg, region, held, effects)
    assert list(wide["name"]) == ["B", "E"] and "E" not in set(still_held["name"]) and len(still_held) == 4
    step = cfg.steps["E"]
    assert wide.iloc[1]["low"] == pytest.approx(0.055 - step) and wide.iloc[1]["high"] == pytest.approx(0.055 + step)
    assert "next largest screening effect" in note
    two = pd.concat([region, wide.iloc[[1]]], ignore_index=True)
    assert widen_region(cfg, two, still_held, effects)[2] == ""  # two factors: nothing added


def test_a_random_fill_is_its_own_rig_and_its_card_says_so(tmp_path):
    lattice = load_calibration_config("seed").simulator
    rand = load_calibration_config("seed", overrides={"geometry": {"fill_packing": "random"}}).simulator
    assert rand.geometry.fill_packing == "random" and rand.settings()["geometry"]["fill_packing"] == "random"
    # stores written before the field existed stay valid: the lattice is left out of the fingerprint
    assert "fill_packing" not in lattice.settings()["geometry"]
    assert rand.settings() != lattice.settings()
    card = tmp_path / "card.toml"
    card.write_text(Path(DEFAULT_MATERIAL_CARD).read_text() + '\n[calibration.geometry]\nfill_packing = "random"\n')
    assert CardProtocol.of_path(card).geometry.fill_packing == "random"
    with pytest.raises(ValueError, match="fill_packing must be one of"):
        load_calibration_config("seed", overrides={"geometry": {"fill_packing": "poured"}})


def test_the_force_velocity_is_its_own_rig_and_its_card_says_so(tmp_path):
    predicted = load_calibration_config("seed").simulator
    half = load_calibration_config("seed", overrides={"calibration": {"force_velocity": "half-step"}}).simulator
    assert half.contact_model().force_velocity == "half-step" and half.settings()["force_velocity"] == "half-step"
    # stores written before the field existed stay valid: the default is left out of the fingerprint
    assert "force_velocity" not in predicted.settings() and predicted.contact_model().force_velocity == "predicted"
    assert half.fingerprint() != predicted.fingerprint()
    card = tmp_path / "card.toml"
    card.write_text(Path(DEFAULT_MATERIAL_CARD).read_text() + '\n[calibration]\nforce_velocity = "half-step"\n')
    assert CardProtocol.of_path(card).force_velocity == "half-step"
    assert CardProtocol.of_path(DEFAULT_MATERIAL_CARD).force_velocity == "predicted"


def test_clump_piles_made_before_the_clumps_critical_time_are_not_reused_and_seed_piles_are():
    # clump piles step in the clumps' critical time since 2026-12-22 (dem.timestep.clump_step_ratio):
    # a store's older stalk or mixture piles ran at a step that can blow up, so their fingerprint
    # changes; a seed pile has no clumps, its step is unchanged and its stores stay valid
    assert "critical_time" not in load_calibration_config("seed").simulator.settings()
    for component in ("cluster", "stalk", "mixture"):
        assert load_calibration_config(component).simulator.settings()["critical_time"] == "clump-aware"


def test_a_pile_from_a_calibrated_card_runs_the_rolling_model_it_was_calibrated_with(tmp_path):
    # the pile command used 'edem' whatever the card said: a card calibrated under edem-hold
    # would have been run under another torque law, with no message
    from app.cli import build_parser
    from app.commands.pile import contact_model_from_args

    card = tmp_path / "card.toml"
    card.write_text(Path(DEFAULT_MATERIAL_CARD).read_text() + '\n[calibration]\nrolling = "edem-hold"\n')
    parse = build_parser().parse_args
    assert contact_model_from_args(parse(["pile", "--material", str(card)])).rolling == "edem-hold"
    assert contact_model_from_args(parse(["pile", "--material", str(card), "--rolling", "epsd"])).rolling == "epsd"
    assert contact_model_from_args(parse(["pile"])).rolling == "edem"  # the plain card: the engine's default
    with pytest.raises(ValueError, match="force velocity 'implicit' unknown"):
        load_calibration_config("seed", overrides={"calibration": {"force_velocity": "implicit"}})


class FlooredPile(PileSimulator):
    """The linear law, but a pile under 8.5 deg is "too low to read": 0 deg, no side read, as the
    real simulator records it. In the screening that is B and E both low (about 7.8 deg)."""

    def __call__(self, runs):
        out = LAW(runs)
        low = out["angle_of_repose_deg"] < 8.5
        out["sides_read"] = np.where(low, 0.0, 8.0)
        out.loc[low, "angle_of_repose_deg"] = 0.0
        return out


def test_screening_piles_too_low_to_read_are_named_and_the_screening_refitted_without_them(tmp_path):
    from doe.executors import SerialExecutor

    cfg = load_calibration_config("seed", overrides={"calibration": {"verification_replicates": 2}})
    cfg.simulator = FlooredPile(**{f.name: getattr(cfg.simulator, f.name) for f in fields(cfg.simulator)})
    with RunStore(tmp_path / "s.sqlite") as store:
        out = run_calibration(cfg, store, SerialExecutor(), calibration="floor", log=_quiet)
        n_low = int((out.screening.runs["sides_read"] == 0).sum())
        assert n_low == 3  # the premise: B and E both at their low level in 3 of the 12 runs
        note = next(n for n in out.notes if "screening piles were too low to read" in n)
        assert note.startswith("3 of 12 screening piles")
        placeholder = out.screening.effects.set_index("term")["effect"]
        read = out.screening_read_effects.set_index("term")["effect"]
        # the law's own effects over the screening ranges: B 80 x 0.08, E 100 x 0.04 (noise 0.2 deg)
        assert read["B"] == pytest.approx(6.4, abs=0.5) and read["E"] == pytest.approx(4.0, abs=0.5)
        assert placeholder["B"] > read["B"] + 2.0  # the 0 deg placeholders inflate both
        assert read.drop(["B", "E"]).abs().max() < 0.6
        assert "significant at 0.05: B, E" in note or "significant at 0.05: E, B" in note
        assert store.table("floor", "screening_effects_read_piles")["term"].tolist() == read.index.tolist()
        files = write_outputs(out, tmp_path / "out")
        assert (tmp_path / "out" / "tables" / "screening_effects_read_piles.csv").exists(), files


def test_moving_factors_named_past_a_quiet_screening_are_noted():
    effects = pd.DataFrame({"term": ["A", "F", "G"], "t": [1.21, 1.88, 3.1], "p": [0.27, 0.109, 0.02],
                            "abs_t": [1.21, 1.88, 3.1], "significant": [False, False, True]})
    assert choose_moving(effects, 3) == ["G"] and moving_note(effects, ["G"], None) is None  # found, not named
    assert moving_note(effects, ["G"], ["G"]) is None  # named and significant: nothing to say
    note = moving_note(effects, choose_moving(effects, 3, ["F", "A"]), ["F", "A"])
    assert "F (t = 1.88, p = 0.109)" in note and "A (t = 1.21, p = 0.27)" in note and "G" not in note


class StandingBed(PileSimulator):
    """Flat angles (no factor moves them) on piles whose toes stay at the cylinder's wall, as the
    800-stalk rig's did (toe 0.99-1.11 cylinder radii)."""

    def __call__(self, runs):
        rng = np.random.default_rng(int(runs["seed"].sum()) % 2**32)
        radius_mm = 0.5e3 * self.geometry.cylinder_inner_diameter_m
        return pd.DataFrame({"chord_angle_deg": 19.0 + rng.normal(0.0, 1.0, len(runs)),
                             "toe_radius_mm": radius_mm * rng.uniform(0.99, 1.11, len(runs))}, index=runs.index)


def test_piles_that_hardly_left_the_cylinder_are_named_and_a_quiet_screening_says_so(tmp_path):
    from doe.executors import SerialExecutor

    # the 100 mm cylinder the stalk rig had until 2026-12-24: toes in mm over 50
    cfg = load_calibration_config("stalk", overrides={"geometry": {"cylinder_inner_diameter_m": 0.100}})
    assert cfg.simulator.geometry.cylinder_inner_diameter_m == 0.100
    spread = lambda toes: spread_note(cfg, pd.DataFrame({"toe_radius_mm": toes}))
    assert spread([67.7, 68.0]) is None  # the 1,600-stalk piles, 1.36 radii out: cones
    assert spread([59.0, 61.0, 60.5]) is None  # 1.2 radii and beyond: not flagged
    note = spread([49.3, 53.4, 55.6])  # the least, the median and the most of the 800-stalk piles
    assert note.startswith("the piles hardly flowed out of the cylinder: their toes lie at 1.07 of its radius "
                           "(median of 3; 0.99-1.11), under 1.2")
    assert spread_note(cfg, pd.DataFrame({"chord_angle_deg": [20.0]})) is None  # no toe recorded: no claim
    cfg.simulator = StandingBed(**{f.name: getattr(cfg.simulator, f.name) for f in fields(cfg.simulator)})
    with RunStore(tmp_path / "s.sqlite") as store, pytest.raises(ValueError) as stop:
        run_calibration(cfg, store, SerialExecutor(), calibration="bed", log=_quiet)
    message = str(stop.value)
    assert message.startswith("no factor was significant in the screening")
    assert "Note: the piles hardly flowed out of the cylinder" in message and "narrower cylinder" in message
