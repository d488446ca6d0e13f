"""GUI state without a browser or server: contacts, particles, the pile runner, recordings,
calibration stages, tables and charts."""
import io
import math
import os
import signal
import subprocess
import sys
import tomllib
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import trimesh

from app.gui import cardfile
from app.gui.calibration import (STAGE_KEYS, PipelineSession, PipelineSettings, paper_factors,
                                 paper_stages_for, paper_surrogate, stage_text)
from app.gui.charts import contour_image, level_segments
from app.gui.contacts import MAX_CARD_BYTES, PRESETS, ContactsModel, load_material_card_from_text
from app.gui.engine import PileRecording, PileRunner, PileSettings, generatrices
from app.gui.particles import MAX_MESH_BYTES, ParticlesModel
from app.gui.tables import markdown_table, pareto_html
from dem.contact import P_BETA, P_MU_R, P_MU_S, damping_ratio_from_restitution
from dem.materials import DEFAULT_MATERIAL_CARD, PAIR_PARAMETERS, load_card_table
from doe.synthetic import PolynomialLaw

SMALL = PileSettings(n_particles=120, fill_time_s=0.03, lift_speed_m_s=0.5, rest_max_s=0.02)


@pytest.fixture(scope="module")
def paper():
    return paper_stages_for(load_card_table())


# ---- contacts -------------------------------------------------------------------------------
def test_every_pair_parameter_with_its_measured_range():
    c = ContactsModel()
    card = load_card_table()
    rows = c.rows()
    assert len(c.pairs()) == 9 and len(rows) == 27
    for r in rows:
        assert r.measured == tuple(card["measured_range"][r.parameter].get(f"{r.a}-{r.b}")
                                   or card["measured_range"][r.parameter][f"{r.b}-{r.a}"])
    seed_seed = {r.parameter: r for r in rows if (r.a, r.b) == ("seed", "seed")}
    assert seed_seed["static_friction"].value == 0.55 and seed_seed["static_friction"].measured == (0.48, 0.72)


def test_a_pile_step_the_engine_would_refuse_is_refused_by_the_settings_first():
    # the engine refuses a step above 40% of the critical time; the Pile tab's settings say so
    # before a run starts, rather than letting it fail in the engine process
    PileSettings(n_particles=50, dt_fraction=0.4).validate()
    with pytest.raises(ValueError, match="critical time: choose 0 < f <= 0.4"):
        PileSettings(n_particles=50, dt_fraction=0.45).validate()


def test_rejected_value_keeps_the_set_and_presets_set_card_values():
    c = ContactsModel()
    with pytest.raises(ValueError, match="outside"):
        c.set_value("seed", "seed", "restitution", 1.5)
    assert c.value("seed", "seed", "restitution") == 0.39
    c.apply_preset(PRESETS[1])  # measured midpoints
    assert c.value("seed", "seed", "static_friction") == pytest.approx(0.60)
    assert c.value("stalk", "steel", "rolling_friction") == pytest.approx(0.025)
    c.apply_preset(PRESETS[0])  # the paper's calibrated set
    assert c.value("seed", "steel", "rolling_friction") == pytest.approx(0.04)
    table = c.pair_table()
    i, s = c.materials.index("seed"), c.materials.index("steel")
    assert table[i, s, P_MU_R] == pytest.approx(0.04)
    assert table[i, i, P_BETA] == pytest.approx(damping_ratio_from_restitution(0.39))


def test_card_saves_and_loads_back(tmp_path):
    c = ContactsModel()
    c.set_value("seed", "seed", "static_friction", 0.61)
    path = c.save_card(tmp_path / "card.toml")
    again = ContactsModel(path)
    for a, b in c.pairs():
        for p in PAIR_PARAMETERS:
            assert again.value(a, b, p) == c.value(a, b, p)
    assert again.measured_range("seed", "cluster", "restitution") == (0.24, 0.33)
    with pytest.raises(ValueError, match=".toml"):
        c.save_card(tmp_path / "card.txt")


def test_card_writer_round_trips_the_whole_card():
    card = load_card_table()
    assert tomllib.loads(cardfile.dumps(card)) == card


def test_uploaded_card_is_checked_before_it_replaces_anything():
    c = ContactsModel()
    c.set_value("seed", "seed", "static_friction", 0.66)
    with pytest.raises(ValueError, match="not a TOML"):
        c.load_card_bytes("bad.toml", b"[calibrated\nseed-seed = ")
    with pytest.raises(ValueError, match="at most"):
        c.load_card_bytes("big.toml", b"#" * (MAX_CARD_BYTES + 1))
    assert c.value("seed", "seed", "static_friction") == 0.66
    text = c.card_text().replace("static_friction = 0.66", "static_friction = 0.5")
    c.load_card_bytes("mine.toml", text.encode())
    assert c.value("seed", "seed", "static_friction") == 0.5
    assert load_material_card_from_text(text).pair("seed", "seed").static_friction == 0.5


# ---- particles ------------------------------------------------------------------------------
def _stl(mesh):
    buf = io.BytesIO()
    mesh.export(buf, file_type="stl")
    return buf.getvalue()


def test_mesh_upload_is_validated_and_a_rejected_one_keeps_the_previous():
    m = ParticlesModel()
    info = m.upload_mesh("box.stl", _stl(trimesh.creation.box(extents=(6, 4, 3))))
    assert "12 faces" in info and m.settings.component == "mesh"
    box = m.mesh
    open_box = trimesh.creation.box(extents=(6, 4, 3))
    open_box.update_faces(np.arange(len(open_box.faces)) != 0)
    with pytest.raises(ValueError, match="watertight"):
        m.upload_mesh("open.stl", _stl(open_box))
    with pytest.raises(ValueError, match="MiB"):
        m.upload_mesh("huge.stl", b"\0" * (MAX_MESH_BYTES + 1))
    with pytest.raises(ValueError, match="STL|stl"):
        m.upload_mesh("notes.docx", b"hello")
    assert m.mesh is box
    m.update(grid_cells=10)
    t = m.build()
    assert t.sphere_count >= 1
    # the union of spheres stays within the box it fills (6 x 4 x 3 mm, volume 72 mm^3)
    assert 0.3 * 72e-9 < t.volume_m3 < 72e-9 * 1.01


def test_cluster_template_and_quality_report():
    m = ParticlesModel()
    m.update(component="cluster", cluster_kind="spheroid")
    t = m.build()
    assert t.sphere_count == 1  # the paper fills the spheroid with one sphere
    rows = dict(zip(m.report_rows()["quantity"], m.report_rows()["value"]))
    assert rows["spheres"] == 1 and "mm" in rows["Hausdorff distance"]
    with pytest.raises(ValueError, match="grid cells"):
        m.update(grid_cells=2)
    assert m.settings.grid_cells is None  # the rejected setting was not taken


def test_mixture_counts_follow_the_fractions():
    m = ParticlesModel()
    table = m.compose_mixture(n_particles=200, component_fractions={"seed": 3, "cluster": 1, "stalk": 0},
                              rng_seed=4)
    counts = dict(zip(table["key"], table["count"]))
    assert counts["seed"] == 150
    assert sum(v for k, v in counts.items() if k.startswith("cluster/")) == 50
    assert "stalk" not in counts
    with pytest.raises(ValueError, match="at least one"):
        m.compose_mixture(component_fractions={"seed": 0, "cluster": 0, "stalk": 0})


# ---- pile runner ----------------------------------------------------------------------------
@pytest.mark.parametrize("host", ["thread", "process"])
def test_runner_frames_pause_commands_and_stop(longgu31, host):
    c = ContactsModel()
    r = PileRunner(frame_hz=1000.0, observe_every=20, host=host)
    try:
        r.start(c.materials, c.contact_model(), SMALL, c.seed_radius_m())
        assert r.wait_for(lambda: r.status().step > 300, timeout=60)
        r.pause()
        assert r.wait_for(lambda: r.state == "paused", timeout=30)
        step = r.status().step
        # new pair parameters reach the engine between chunks, also while paused
        c.set_value("seed", "seed", "static_friction", 0.7)
        r.set_pair_table(c.pair_table())
        assert r.wait_for(lambda: r.pair_tables_applied == 1, timeout=10)
        i = c.materials.index("seed")
        assert r.applied_pair_table[i, i, P_MU_S] == 0.7
        np.testing.assert_array_equal(r.applied_pair_table, c.pair_table())
        assert r.status().step == step  # paused: no steps taken
        frame = r.mailbox.newest()
        assert frame.step == step and frame.phase == r.status().phase
        if host == "thread":  # the live state is in this process: the frame is it, rows in id order
            assert r.test.sim.table[i, i, P_MU_S] == 0.7
            s = r.test.sim.state
            by_id = np.empty_like(s.x)
            by_id[s.ids] = s.x
            np.testing.assert_allclose(frame.positions_m, by_id, rtol=0, atol=1e-6)
            assert frame.cylinder_base_m[2] == pytest.approx(r.test.sim.walls.geom[1, 2])
        else:
            assert r.test is None and r.host.pid != os.getpid()
        assert frame.positions_m.shape == (SMALL.n_particles, 3) and np.isfinite(frame.positions_m).all()
        r.resume()
        assert r.wait_for(lambda: r.status().step > step, timeout=30)
        r.stop()
        assert r.state == "stopped" and r.result is None
        with pytest.raises(ValueError, match="particles"):
            r.start(c.materials, c.contact_model(), PileSettings(n_particles=5), c.seed_radius_m())
        assert r.state == "stopped"  # the failed start changed nothing
    finally:
        r.close()


def test_a_dead_engine_process_ends_the_run_in_an_error_and_the_next_run_gets_a_new_one(longgu31):
    c = ContactsModel()
    r = PileRunner(host="process")
    try:
        r.start(c.materials, c.contact_model(), SMALL, c.seed_radius_m())
        assert r.wait_for(lambda: r.status().step > 100, timeout=60)
        first = r.host.pid
        os.kill(first, signal.SIGKILL)
        assert r.wait(30) and r.state == "error"
        assert "engine process ended unexpectedly" in r.error and "settings are kept" in r.error
        assert r.status().step > 100  # what was shown before stays
        r.start(c.materials, c.contact_model(), SMALL, c.seed_radius_m(), stop_at_step=200)
        assert r.host.pid != first
        assert r.wait(60) and r.state == "stopped" and r.status().step >= 200
    finally:
        r.close()


def test_a_mixture_pour_crosses_to_the_engine_process_and_its_clumps_come_back_as_spheres(longgu31):
    from dem.rigs.lifting_cylinder import Pour

    m = ParticlesModel()
    m.compose_mixture(n_particles=60, component_fractions={"seed": 3, "cluster": 1, "stalk": 0})
    pop = m.population
    pour = Pour.population(pop, pop.build_templates(m.data))
    n_spheres = sum(len(pour.templates[k].radii_m) for k in pour.keys)
    c = ContactsModel()
    settings = PileSettings(n_particles=60, cylinder_diameter_mm=60.0, fill_time_s=0.03, lift_speed_m_s=0.5,
                            rest_max_s=0.02)
    r = PileRunner(host="process")
    try:
        r.start(c.materials, c.contact_model(), settings, c.seed_radius_m(), stop_at_step=200, pour=pour)
        assert r.wait(120) and r.state == "stopped", r.error
        frame = r.mailbox.newest()
        assert n_spheres > 60 and r.status().n_particles == n_spheres == len(frame.positions_m)
        assert set(frame.material) == {c.materials.index("seed"), c.materials.index("cluster")}
    finally:
        r.close()


def test_the_engine_process_does_not_rerun_an_unguarded_script(tmp_path):
    # multiprocessing's spawn would import the caller's main script again; the engine must not
    script = tmp_path / "unguarded.py"
    script.write_text(
        "from app.gui.contacts import ContactsModel\n"
        "from app.gui.engine import PileRunner, PileSettings\n"
        "print('script body ran', flush=True)\n"
        "c = ContactsModel()\n"
        "r = PileRunner(host='process')\n"
        "r.start(c.materials, c.contact_model(), PileSettings(n_particles=120), c.seed_radius_m(), stop_at_step=100)\n"
        "assert r.wait(120), 'no end'\n"
        "print('state', r.state, r.status().step)\n"
        "r.close()\n")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("script body ran") == 1 and "state stopped" in out.stdout


def test_finished_run_records_and_replays(tmp_path):
    c = ContactsModel()
    r = PileRunner(record_every_s=0.02, host="process")
    try:
        r.start(c.materials, c.contact_model(), SMALL, c.seed_radius_m())
        assert r.wait(300) and r.state == "done", r.error
    finally:
        r.close()
    res, rec = r.result, r.recording
    assert math.isfinite(res.pile.height_m) and len(rec) >= 5
    assert rec.phases[0] in ("ready", "fill") and rec.phases[-1] == "done"
    # the cylinder was lifted during the recording
    assert rec.cylinder_base[-1][2] > rec.cylinder_base[0][2] + 0.04
    # generatrix lines are the measured fits: h = a + b r at the toe
    for g, side in zip(generatrices(res), res.pile.sides):
        seg = g.segment()
        if seg is not None:
            assert seg[1, 2] == pytest.approx(side.fit_intercept_m + side.fit_slope * side.toe_radius_m)
    again = PileRecording.load(rec.save(tmp_path / "pile.npz"))
    assert len(again) == len(rec) and again.angle_deg == pytest.approx(res.angle_of_repose_deg, nan_ok=True)
    np.testing.assert_array_equal(again.frame(len(rec) - 1).positions_m, rec.positions[-1])
    with pytest.raises(ValueError, match="not a reposelab pile recording"):
        PileRecording.from_bytes(b"PK\x03\x04 broken", "x.npz")


# ---- calibration ----------------------------------------------------------------------------
def test_paper_stages_reproduce_the_published_numbers(paper):
    views = paper.views()
    assert list(views) == list(STAGE_KEYS)
    eff = views["screening"].effects
    assert eff["term"].tolist() == paper.report["pb_effect_ranking"]["text"]  # D, E, C, B, F, A as printed
    anova = views["screening"].table("ANOVA")
    assert anova.set_index("source").loc["Model", "sum_sq"] == pytest.approx(185.89, abs=0.005)  # Table 9
    spec = views["surface"].surface
    point = paper.report["optimum"]["paper_point"]
    coded = {f.name: float(f.to_coded(point[f.name])) for f in spec.factors}
    xs, ys, z = spec.grid("C", "D", {"E": coded["E"]}, n=3)  # C, D at -1, 0, +1
    j, i = int(np.argmin(abs(xs - coded["C"]))), int(np.argmin(abs(ys - coded["D"])))
    assert abs(xs[j] - coded["C"]) < 1e-9 and abs(ys[i] - coded["D"]) < 1e-9
    assert z[i, j] == pytest.approx(paper.report["optimum"]["paper_point_predicted_deg"])
    assert views["verification"].table("Verification")["deg"].iloc[0] == 27.34
    assert "Design and runs (Table 8" in stage_text(views["screening"])


def test_pipeline_session_runs_stages_with_an_injected_simulate(tmp_path):
    fs = paper_factors()
    law = PolynomialLaw.from_mapping(fs, {"Intercept": 29.0, "D": 3.0, "E": 1.5, "A": 0.01}, noise_sd=0.05,
                                     response="angle_deg")
    seen = []
    store = tmp_path / "runs.sqlite"
    s = PipelineSession(law, settings=PipelineSettings(target_deg=27.34), store_path=store,
                        on_change=lambda: seen.append(1))
    with pytest.raises(ValueError, match="first"):
        s.run_stage("surface")
    v = s.run_next()
    assert v.key == "screening" and v.progress == (12, 12)
    assert set(v.effects.loc[v.effects["significant"], "term"]) == {"D", "E"}  # the planted law
    for _ in STAGE_KEYS[1:]:
        s.run_next()
    assert s.next_stage() is None
    summary = s.views["verification"].table("Verification summary")
    assert abs(summary["mean"].iloc[0] - 27.34) < 0.3
    s.reset_from("optimum")
    assert s.next_stage() == "optimum" and s.views["verification"].status == "pending"
    other = PipelineSession(law)
    names = other.load_from_store(store, "gui-calibration")
    assert "screening_effects" in names and other.views["screening"].effects is not None
    assert len(seen) > 10


def test_pipeline_session_refines_a_missed_verification():
    fs = paper_factors()
    law = PolynomialLaw.from_mapping(fs, {"Intercept": 29.0, "D": 3.0, "E": 1.5, "A": 0.01}, noise_sd=0.05,
                                     response="angle_deg")
    # a tolerance below the law's noise: the first round misses, one refinement round follows
    s = PipelineSession(law, settings=PipelineSettings(target_deg=27.34, verification_tolerance=1e-6))
    for _ in STAGE_KEYS:
        s.run_next()
    v = s.views["verification"]
    rounds = v.table("Verification rounds")
    assert rounds["round"].tolist() == [1, 2] and "pooled" in v.notes[0]
    assert v.table("Verification summary")["mean"].iloc[0] == pytest.approx(rounds["mean"].iloc[1])
    # the verified values came from the refit, so the view shows the refit's level set beside them
    refit_extent = v.table("Extent of the refitted surface's level set")
    for r in refit_extent.itertuples():
        assert r.actual_min - 1e-9 <= rounds[r.factor].iloc[1] <= r.actual_max + 1e-9
    s.settings.refine_rounds = 0
    s.run_stage("verification")
    assert s.views["verification"].table("Verification rounds") is None
    assert s.views["verification"].table("Extent of the refitted surface's level set") is None


def test_pipeline_session_verifies_the_closest_point_when_the_surface_misses_the_target():
    fs = paper_factors()
    law = PolynomialLaw.from_mapping(fs, {"Intercept": 29.0, "D": 3.0, "E": 1.5, "A": 0.01}, noise_sd=0.05,
                                     response="angle_deg")
    s = PipelineSession(law, settings=PipelineSettings(target_deg=27.34, refine_rounds=0))
    for _ in STAGE_KEYS[:3]:
        s.run_next()
    s.settings.target_deg = 90.0  # beyond anything this law's region predicts
    opt = s.run_stage("optimum")
    assert opt.status == "done" and "comes closest" in opt.notes[0]
    assert opt.table("Chosen point")["predicted"].iloc[0] < 90.0
    ver = s.run_stage("verification")
    assert ver.status == "done" and ver.table("Verification summary")["error"].iloc[0] < -10


def test_paper_surrogate_is_the_screening_fit(paper):
    law = paper_surrogate(paper.report)
    coefs = dict(law.coefficients)
    fit = {c["term"]: c["coefficient"] for c in paper.report["table8_vs_table9"]["corrected"]["coefficients"]}
    assert coefs == pytest.approx(fit)
    centre = pd.DataFrame([{f.name: f.centre for f in paper_factors()}])
    assert law.mean(centre)[0] == pytest.approx(fit["Intercept"])


# ---- tables and charts ----------------------------------------------------------------------
def test_markdown_and_pareto():
    t = pd.DataFrame({"term": ["A", "B"], "n": [1, 2], "p": [0.01234, float("nan")]})
    md = markdown_table(t).splitlines()
    assert md[0] == "| term | n | p |" and md[2] == "| A | 1 | 0.01234 |" and md[3].endswith("| … |")
    eff = pd.DataFrame({"term": ["E", "D"], "t": [2.0, -8.0], "abs_t": [2.0, 8.0], "significant": [False, True],
                        "t_limit": [2.57, 2.57], "bonferroni_limit": [4.0, 4.0]})
    html = pareto_html(eff)
    assert html.index(">D<") < html.index(">E<") and "2.570" in html


def test_level_set_segments_lie_on_the_level():
    xs = ys = np.linspace(-1, 1, 21)
    gx, gy = np.meshgrid(xs, ys)
    z = 2.0 * gx + gy
    segs = level_segments(xs, ys, z, 0.5)
    assert len(segs) > 10
    np.testing.assert_allclose(2 * segs[..., 0] + segs[..., 1], 0.5, atol=1e-12)
    img = contour_image(xs, ys, z, 0.5, size=64)
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    red = (img[..., 0] > 200) & (img[..., 1] < 60)
    assert red.any()


def test_dem_piles_simulate_real_piles_on_the_contacts_tab_card(tmp_path, one_thread):
    from app.gui.calibration import dem_piles
    c = ContactsModel()
    c.set_rolling("relative")
    sim = dem_piles(c).simulator
    assert sim.rolling == "relative" and sim.n_particles == 600 and [f.name for f in sim.factors] == list("ABCDEF")
    centre = {f.name: f.centre for f in paper_factors()}
    rows = pd.DataFrame([centre | {"B": 0.01, "E": 0.01, "seed": 1}, centre | {"B": 0.25, "E": 0.18, "seed": 1}])
    out = dem_piles(ContactsModel())(rows)
    # the CI calibration's rig: rolling friction far above Table 3 raises the angle by > 10 deg
    assert out["angle_deg"].iloc[1] > out["angle_deg"].iloc[0] + 10.0  # the stages' response column
    from dem.materials import DEFAULT_MATERIAL_CARD
    c.load_card_bytes("mine.toml", DEFAULT_MATERIAL_CARD.read_bytes())  # uploaded: no file to read it from
    with pytest.raises(ValueError, match="uploaded"):
        dem_piles(c)


def test_a_stage_lists_the_piles_it_has_snapshots_of(tmp_path):
    from app.gui.calibration import StageView, pile_summary, stage_pile_seeds
    from dem.measure import measure_pile_angle
    from dem.rigs.calibration import read_snapshot, write_snapshot
    from dem.synthetic_piles import carved_cone
    x = carved_cone(25.0, 6.0, 0)
    r = np.full(len(x), 0.75e-3)
    write_snapshot(tmp_path, 7, {"A": 0.5}, x, r, measure_pile_angle(x, r))
    view = StageView("screening", "1", tables=[("Runs so far", pd.DataFrame({"A": [0.5, 0.6], "seed": [7, 8]}))])
    assert stage_pile_seeds(view, tmp_path) == [7]  # seed 8 has no snapshot yet
    assert stage_pile_seeds(view, tmp_path / "missing") == [] and stage_pile_seeds(None, tmp_path) == []
    snap = read_snapshot(tmp_path / "pile_7.npz")
    assert snap.seed == 7 and snap.values == {"A": 0.5} and len(snap.radii_m) == len(x)
    assert snap.pile.chord_angle_deg == pytest.approx(25.0, abs=3.0)  # read again as it was written
    assert "pile seed 7" in pile_summary(snap) and "chord" in pile_summary(snap)


CALIBRATED_UNDER = ('\n[calibration]\nrolling = "edem-hold"\nforce_velocity = "half-step"\ndt_fraction = 0.1\n'
                    '[calibration.geometry]\nfill_packing = "random"\nlift_until_clear = true\nfill_until_settled = true\n'
                    'cylinder_height_m = 0.088\n')


def test_a_calibrated_card_brings_the_protocol_it_was_calibrated_under(tmp_path):
    # the GUI ran a calibrated card under its own dropdowns: a card calibrated under edem-hold at
    # 0.1 T_R ran under edem at 0.2 T_R, where its rolling friction means another pile
    card = tmp_path / "calibrated.toml"
    card.write_text(DEFAULT_MATERIAL_CARD.read_text(encoding="utf-8") + CALIBRATED_UNDER, encoding="utf-8")
    c = ContactsModel(card)
    assert c.protocol.calibrated and (c.rolling, c.force_velocity) == ("edem-hold", "half-step")
    s = PileSettings.under(c.protocol, n_particles=500)
    g = s.geometry()
    assert s.dt_fraction == 0.1 and s.n_particles == 500
    assert g.fill_packing == "random" and g.lift_until_clear and g.fill_until_settled and g.cylinder_height_m == 0.088
    assert ContactsModel(card, rolling="epsd").rolling == "epsd"  # a caller's explicit choice wins
    # a card without [calibration] keeps what the user chose
    c.set_rolling("relative")
    c.load_card(DEFAULT_MATERIAL_CARD)
    assert not c.protocol.calibrated and c.rolling == "relative" and c.force_velocity == "half-step"
    # a [calibration] that cannot run is refused, naming the file, and replaces nothing
    bad = DEFAULT_MATERIAL_CARD.read_text(encoding="utf-8") + '\n[calibration]\nrolling = "sticky"\n'
    c.set_value("seed", "seed", "static_friction", 0.66)
    with pytest.raises(ValueError, match="bad.toml: its \\[calibration\\] table cannot be run.*sticky"):
        c.load_card_bytes("bad.toml", bad.encode())
    assert c.value("seed", "seed", "static_friction") == 0.66 and c.rolling == "relative"
    assert c.card_path == DEFAULT_MATERIAL_CARD


def test_a_saved_card_runs_under_the_protocol_it_was_saved_with_and_keeps_its_calibration_record(tmp_path):
    # a calibrated card whose rolling model the user changed came back under the old model: the
    # save kept [calibration] as the protocol, so the reload undid the user's choice
    from app.commands.pile import protocol_from_args
    from dem.rigs.card_protocol import CardProtocol
    card = tmp_path / "calibrated.toml"
    card.write_text(DEFAULT_MATERIAL_CARD.read_text(encoding="utf-8") + CALIBRATED_UNDER, encoding="utf-8")
    c = ContactsModel(card)
    assert "protocol" not in tomllib.loads(c.card_text())  # saved as calibrated: nothing to add
    c.set_rolling("epsd")
    geometry = replace(c.protocol.geometry, lift_speed_m_s=0.01)
    saved = c.save_card(tmp_path / "saved.toml", c.run_protocol(dt_fraction=0.15, geometry=geometry))
    table = tomllib.loads(saved.read_text(encoding="utf-8"))
    assert table["calibration"] == tomllib.loads(CALIBRATED_UNDER)["calibration"]  # the record, untouched
    assert "calibrated under rolling edem-hold" in table["protocol"]["source"]
    again = ContactsModel(saved)
    assert (again.rolling, again.force_velocity) == ("epsd", "half-step")
    p = again.protocol
    assert p.named and not p.calibrated and p.heading().startswith("set to run under rolling epsd")
    assert (p.dt_fraction, p.geometry.lift_speed_m_s, p.geometry.fill_packing) == (0.15, 0.01, "random")
    # the pile command runs it the same way
    args = SimpleNamespace(material=str(saved), rolling=None, force_velocity=None)  # no flag given
    assert protocol_from_args(args).same_run(p)
    # set back to the calibrated protocol, the save drops [protocol] again
    back = again.protocol.with_changes(rolling="edem-hold", dt_fraction=0.1,
                                       geometry=CardProtocol.of_path(card).geometry)
    assert "protocol" not in tomllib.loads(again.card_text(back))
    with pytest.raises(ValueError, match="x.toml: its \\[protocol\\] table cannot be run.*sticky"):
        CardProtocol.of_card({"calibration": {}, "protocol": {"rolling": "sticky"}}, where="x.toml")
    # a plain card saved unchanged names no protocol; with a rolling model chosen, it does
    plain = ContactsModel()
    assert "protocol" not in tomllib.loads(plain.card_text())
    plain.set_rolling("relative")
    assert ContactsModel(plain.save_card(tmp_path / "plain.toml")).rolling == "relative"
