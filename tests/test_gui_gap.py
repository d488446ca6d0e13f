"""The Gap tab (sim-to-real gap diagnosis): its headless state over an injected surrogate (no DEM),
then the tab on a real viser server and in headless Chromium."""
import time

import numpy as np
import pandas as pd
import pytest

from app.gui.browser import CHROMIUM, FLAGS, chromium_available
from app.gui.gap import (GapSession, SurrogateLab, component_parameters_from_card, detectability_table, map_table,
                         parameters_table, ranking_table, residual_chart_html, synthetic_lab, verdict_text)
from dem.effects import EFFECTS
from dem.materials import load_card_table
from doe.diagnosis import Candidate, build_surrogate, surrogate_points
from tests.conftest import wait

# A fake battery, linear in the six seed contact parameters, each effect adding its own pattern.
# Per response: replicate sd, centre, slopes per unit of (seed-seed mu_s, mu_r, e, seed-steel mu_s, mu_r, e).
BATTERY = {
    "angle_of_repose.angle_of_repose_deg": (0.8, 27.3, (8, 60, 2, 3, 40, 1)),
    "incline.slide_angle_deg": (1.0, 29.0, (0, 0, 0, 40, 5, 0)),
    "drop.rebound_ratio": (0.02, 0.42, (0, 0, 0.2, 0, 0, 0.9)),
    "shear_box.friction_angle_deg": (1.0, 31.0, (30, 40, 0, 0, 0, 0)),
    "hopper.discharge_rate_g_s": (1.5, 40.0, (-30, -100, 5, -10, -20, 0)),
    "drum.dynamic_angle_deg": (1.0, 33.0, (10, 80, -5, 0, 0, 0)),
}
SIGNATURES = {  # change per unit strength: cohesion per 1e5 J/m3, air drag per unit C_d
    "cohesion": (1e5, {"angle_of_repose.angle_of_repose_deg": 8.0, "shear_box.friction_angle_deg": 12.0,
                       "hopper.discharge_rate_g_s": -24.0, "drum.dynamic_angle_deg": 16.0}),
    "air_drag": (1.0, {"drop.rebound_ratio": -0.2, "hopper.discharge_rate_g_s": -20.0}),
}
CALIBRATION = ("angle_of_repose", "incline", "drop")
HELD_OUT = ("shear_box", "hopper", "drum")


def fake_battery(params):
    keys = list(BATTERY)

    def respond(point):
        out = {}
        for k in keys:
            sd, centre, slopes = BATTERY[k]
            y = centre + sum(s * (point["theta"][p.name] - p.nominal) for s, p in zip(slopes, params))
            if point["effect"]:
                unit, sig = SIGNATURES[point["effect"]]
                y += sig.get(k, 0.0) * point["strength"] / unit
            out[k] = y + np.random.default_rng(point["seed"]).normal(0.0, 0.02 * sd)
        return out
    return keys, respond


@pytest.fixture(scope="module")
def lab():
    params = component_parameters_from_card("seed")
    cands = [Candidate("cohesion", 0.0, (1e5, 3e5)), Candidate("air_drag", 0.0, (0.5, 1.0))]
    keys, respond = fake_battery(params)
    sur = build_surrogate(keys, params, cands, [respond(p) for p in surrogate_points(params, cands, (0, 1, 2))], (0, 1, 2))
    return SurrogateLab(sur, CALIBRATION, {k: v[0] for k, v in BATTERY.items()}, "seed", label="fake linear battery")


def test_a_twin_with_cohesion_is_diagnosed_and_every_view_is_filled(lab):
    s = GapSession(lab)
    assert s.library == ["cohesion", "air_drag"] and s.candidates == s.library
    s.make_twin("cohesion", 2e5, seed=3)
    assert s.source.startswith("digital twin: cohesion") and s.calibration == list(CALIBRATION)
    assert s.truth["effects"] == {"cohesion": 2e5}
    d = s.diagnose()
    assert d.gap_detected and d.verdict == "explained by cohesion" and d.best == "cohesion"
    # the map: every measured response and measured range, calibration vs held-out
    m = d.residual_map
    assert len(m) == len(BATTERY) + 6
    assert set(m.loc[m["role"] == "calibration", "test"]) == set(CALIBRATION)
    assert set(m.loc[m["role"] == "held-out", "test"]) == set(HELD_OUT) | {"measured_range"}
    # cohesion's +24 g/s-per-1e5 hopper drop at 2e5 is ~30 sd: the baseline misses it far past 2 sd
    hopper = m.set_index("key").loc["hopper.discharge_rate_g_s"]
    assert hopper["z"] < -2 and hopper["measured"] == pytest.approx(40.0 - 48.0, abs=5 * 1.5)
    # the ranking: the true strength inside the estimated interval, cohesion first
    r = d.ranking.set_index("effect")
    assert list(d.ranking["effect"])[0] == "cohesion"
    assert r.loc["cohesion", "strength_low"] <= 2e5 <= r.loc["cohesion", "strength_high"]
    assert r.loc["cohesion", "strength"] == pytest.approx(2e5, rel=0.15)
    assert d.shrink["shrink"] > 0.5
    # what the tab shows
    text = verdict_text(d, s.result_inputs["truth"])
    assert "Explained by **cohesion**" in text and "J/m3" in text and "truth" in text
    rt = ranking_table(d)
    assert list(rt["effect"]) == list(d.ranking["effect"]) and rt[""].tolist() == ["★", ""]
    assert "strength (95 % interval)" in rt and "explained share" in rt and "J/m3" in rt.iloc[0, 3]
    mt = map_table(d)
    assert (mt.loc[mt["z"].abs() >= 2, ""] == "⚠").all() and (mt["z"].abs() >= 2).any()
    pt = parameters_table(d)
    assert list(pt["parameter"])[:3] == ["seed-seed.static_friction", "seed-seed.rolling_friction", "seed-seed.restitution"]
    assert "measured" in pt and "with cohesion" in pt and "±" in pt["baseline"].iloc[0]
    chart = residual_chart_html(d.residual_map)
    assert chart.count("dashed #d62728") == 2  # the ±2 lines
    assert chart.count("title=") == len(m) and "shear_box" in chart and "(calibration)" in chart
    assert b'"verdict": "explained by cohesion"' in s.result_json()


def test_a_twin_without_effect_shows_no_gap(lab):
    s = GapSession(lab)
    s.make_twin("none", 0.0, seed=1)
    d = s.diagnose()
    assert d.verdict == "no detectable gap" and not d.gap_detected and d.best is None
    assert "No detectable gap" in verdict_text(d, s.truth) and "no effect" in verdict_text(d, s.truth)
    assert d.shrink["held_out_rms_z_before"] < 2
    # what that quiet gate rules out: the power of this table against each candidate
    seen = s.detectability.set_index("effect")
    assert list(seen.index) == ["none", "cohesion", "air_drag"] and seen.loc["none", "power"] < 0.05
    # cohesion at 3e5 J/m3 moves the hopper and the drum by 48 sd of one measurement each: always
    # seen, and carried by a held-out test it moves
    assert seen.loc["cohesion", "power"] == 1.0
    assert seen.loc["cohesion", "strongest_response"].split(".")[0] in ("shear_box", "hopper", "drum")
    assert 0 < seen.loc["cohesion", "strength_for_power_0.5"] < seen.loc["cohesion", "strength_for_power_0.8"] < 3e5
    shown = detectability_table(s.detectability)
    assert shown["effect"].iloc[0] == "none (false positives)" and "80 % power from" in shown
    assert "J/m3" in shown.set_index("effect").loc["cohesion", "80 % power from"]
    assert b'"detectability"' in s.result_json()


def test_an_uploaded_table_is_diagnosed_and_a_bad_one_changes_nothing(lab):
    s = GapSession(lab)
    twin = lab.twin({"air_drag": 0.8}, seed=5)
    good = pd.DataFrame(twin.measured).to_csv(index=False).encode()
    s.load_csv("lab.csv", good)
    assert s.source == "uploaded file lab.csv" and len(s.measured) == len(BATTERY)
    d = s.diagnose()
    assert d.best == "air_drag"
    table, version = s.measured, s.measured_version
    bad = {
        b"\x89PNG\r\n\x1a\n\x00\x00": "not a text file",
        b"": "empty",
        b"test,component,response,value\nincline,seed,slide_angle_deg,29\n": "lacks columns \\['sd'\\]",
        good.replace(b",1.0\n", b",0\n", 1): "sd > 0",
        good + b"pendulum,seed,period_s,1.2,0.01\n": "does not have",
        b'a,"b\n1,2': "not a readable CSV",
    }
    for content, message in bad.items():
        with pytest.raises(ValueError, match=message):
            s.load_csv("bad.csv", content)
        assert s.measured is table and s.measured_version == version and s.result is d
    with pytest.raises(ValueError, match="hold at least one|held|calibration tests"):
        s.set_calibration(["nowhere"])
        s.diagnose()
    assert s.result is d


def test_paper_data_preset_is_the_measured_angle_and_ranges(lab):
    card = load_card_table()
    s = GapSession(lab)
    t = s.use_paper_data()
    angle = t[t["test"] == "angle_of_repose"]
    assert angle["value"].tolist() == [card["angle_of_repose_deg"]["measured"]["seed"]] == [27.34]
    ranges = t[t["test"] == "measured_range"].set_index("response")
    lo, hi = card["measured_range"]["static_friction"]["seed-seed"]
    assert ranges.loc["seed-seed.static_friction", "value"] == pytest.approx((lo + hi) / 2)
    assert ranges.loc["seed-seed.static_friction", "sd"] == pytest.approx((hi - lo) / 4)
    assert s.calibration == ["angle_of_repose"]
    d = s.diagnose()
    assert set(d.residual_map.loc[d.residual_map["role"] == "held-out", "test"]) == {"measured_range"}
    assert len(d.parameters) == 6


def test_worker_thread_one_job_at_a_time_and_errors_keep_the_result(lab):
    s = GapSession(lab)
    s.make_twin("cohesion", 1.5e5, seed=2)
    errors = []
    t = s.start("diagnosing", lambda: (time.sleep(0.3), s.diagnose()), lambda w, e: errors.append((w, e)))
    with pytest.raises(ValueError, match="running"):
        s.start("making the twin", lambda: None)
    t.join(30)
    assert not errors and s.result.best == "cohesion" and s.running is None
    first = s.result
    s.set_calibration([])
    s.start("diagnosing", s.diagnose, lambda w, e: errors.append((w, e))).join(30)
    assert "tick at least one calibration test" in str(errors[0][1]) and s.result is first
    with pytest.raises(ValueError, match="outside"):
        s.make_twin("air_drag", 50.0, seed=0)
    with pytest.raises(ValueError, match="not in the candidate library"):
        s.set_candidates(["elongation"])


def test_without_a_surrogate_the_session_says_what_is_missing():
    s = GapSession(store=None)  # the DEM battery, built only when first needed
    assert s.library and set(s.library) <= set(EFFECTS) and not s.injected
    with pytest.raises(ValueError, match="no measured table yet"):
        s.diagnose()
    with pytest.raises(ValueError, match="outside"):
        s.make_twin("cohesion", -1.0, seed=0)  # refused before any DEM run


def test_synthetic_lab_stands_in_for_the_battery():
    lab = synthetic_lab()
    s = GapSession(lab)
    s.make_twin("cohesion", 2.0e5, seed=0)
    assert s.diagnose().best == "cohesion"


# ---- the tab on a real server, and in a browser -----------------------------------------------


@pytest.fixture(scope="module")
def gui(lab):
    from app.gui.lab import start_lab, stop_lab

    gui = start_lab(port=0, light_rendering=True, gap=GapSession(lab))
    yield gui
    stop_lab(gui)


def test_the_tab_drives_the_session_without_a_browser(gui):
    from viser import GuiEvent, UploadedFile

    tab = gui.gap
    tab.twin_effect.value = "air_drag"
    assert tab.twin_strength.value == EFFECTS["air_drag"].typical
    tab.twin_button.value = True
    tab.session.thread.join(30)
    tab.render()
    assert "digital twin: air_drag" in tab.measured_text.content and set(tab.cal_boxes) == set(CALIBRATION + HELD_OUT)
    assert [t for t, cb in tab.cal_boxes.items() if cb.value] == list(CALIBRATION)
    tab.candidate_boxes["cohesion"].value = False
    tab.run_button.value = True
    tab.session.thread.join(30)
    tab.render()
    assert tab.session.result.ranking["effect"].tolist() == ["air_drag"]
    assert "Explained by **air_drag**" in tab.verdict.content and tab.rank_folder.visible
    assert "drum" in tab.map_chart.content and "Shrink" in tab.after_text.content
    shown = tab.verdict.content
    # a broken upload: notified, the table and the result stay
    before = len(gui.messages)
    tab.upload._impl.value = UploadedFile("broken.csv", b"test;value\n1;2\n")
    for cb in tab.upload._impl.update_cb:
        cb(GuiEvent(client=None, client_id=None, target=tab.upload))
    kind, title, body = gui.messages[before]
    assert kind == "error" and "lacks columns" in body and tab.verdict.content == shown
    assert "digital twin: air_drag" in tab.measured_text.content
    tab.candidate_boxes["cohesion"].value = True


def gap_tab(browser, url: str, height: int):
    """A page of the lab at `url` with the Gap tab open."""
    page = browser.new_page(viewport={"width": 900, "height": height})
    page.set_default_timeout(60_000)
    page.goto(url)
    page.get_by_role("tab", name="Gap").click()
    return page


@pytest.mark.browser
@pytest.mark.skipif(not chromium_available(), reason=f"{CHROMIUM} not installed (apt-get install chromium)")
def test_diagnose_in_the_browser_shows_the_verdict_and_ranking(gui):
    from playwright.sync_api import sync_playwright

    s = gui.gap.session
    s.make_twin("cohesion", 2e5, seed=3)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            page = gap_tab(browser, gui.url, height=700)
            page.get_by_text("digital twin: cohesion").wait_for()
            page.get_by_role("button", name="Diagnose").click()
            page.locator("h3").filter(has_text="Explained by cohesion").wait_for(timeout=60_000)
            table = page.locator("table").filter(has_text="95 % interval").first
            rows = table.locator("tr")
            assert wait(lambda: rows.count() == 3, 20)  # header + cohesion + air_drag
            assert "★" in rows.nth(1).inner_text() and "cohesion" in rows.nth(1).inner_text()
            assert page.get_by_text("Residual map").count() >= 1
            page.get_by_text("What this table could see").click()
            page.locator("table").filter(has_text="80 % power from").first.wait_for(timeout=20_000)
            assert s.result is not None and s.result.best == "cohesion"
        finally:
            browser.close()


def test_the_battery_folder_chooses_how_the_sensitivities_are_measured():
    # a Plackett-Burman design in place of the steps reaches the GapLab the session builds; a
    # design that cannot hold the component's parameters is refused and changes nothing
    changed = []
    s = GapSession(store=None, on_change=lambda: changed.append(1))
    assert "one step a parameter" in s.describe()
    s.set_battery("small", None, design_runs=12)
    assert s.lab().design_runs == 12 and "12-run design" in s.describe() and changed == [1]
    with pytest.raises(ValueError, match="design_runs = 10"):
        s.set_battery("real", None, design_runs=10)
    assert (s.size, s.design_runs, changed) == ("small", 12, [1])
    # the cluster's pile scatters as much as a step moves it: its default is the 12-run design,
    # unless replicated steps are asked for
    from app.gap import GapLab

    assert GapSession(component="cluster", store=None).design_runs == 12
    assert GapLab(component="cluster").design_runs == 12 and GapLab(component="seed").design_runs == 0
    assert GapLab(component="cluster", step_seeds=3).design_runs == 0


@pytest.mark.browser
@pytest.mark.skipif(not chromium_available(), reason=f"{CHROMIUM} not installed (apt-get install chromium)")
def test_the_sensitivities_dropdown_in_the_browser_reaches_the_session():
    from playwright.sync_api import sync_playwright

    from app.gui.lab import start_lab, stop_lab

    gui = start_lab(port=0, light_rendering=True, gap=GapSession(store=None))  # no DEM run: none is asked for
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
            try:
                page = gap_tab(browser, gui.url, height=900)
                page.get_by_text("Battery", exact=True).click()
                page.get_by_role("combobox", name="Sensitivities").click()
                page.get_by_role("option", name="design, 12 runs").click()
                assert wait(lambda: gui.gap.session.design_runs == 12, 20)
                page.get_by_text("12-run design").first.wait_for(timeout=20_000)  # the header says so
            finally:
                browser.close()
    finally:
        stop_lab(gui)
