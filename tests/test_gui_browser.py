"""The lab in a real browser: headless Chromium (Debian's /usr/bin/chromium through Playwright,
software WebGL) against a server on a free port. Few and small: one server, one page."""
import io

import numpy as np
import pytest

from app.gui.browser import CHROMIUM, FLAGS, chromium_available
from app.gui.engine import PileSettings
from app.gui.lab import start_lab, stop_lab
from dem.contact import P_MU_S
from tests.conftest import wait

pytestmark = [pytest.mark.browser,
              pytest.mark.skipif(not chromium_available(), reason=f"{CHROMIUM} not installed (apt-get install chromium)")]

PILE = PileSettings(n_particles=300, fill_time_s=0.1, lift_speed_m_s=0.2, rest_max_s=0.05)




@pytest.fixture(scope="module")
def lab():
    lab = start_lab(port=0, light_rendering=True, pile_settings=PILE)
    assert lab.wait_ready(120)
    yield lab
    stop_lab(lab)


@pytest.fixture(scope="module")
def page(lab):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        page = browser.new_page(viewport={"width": 900, "height": 560})
        page.set_default_timeout(60_000)
        page.goto(lab.url)
        page.get_by_role("tab", name="Pile").wait_for()
        page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
        yield page
        browser.close()


def seed_pixels(png: bytes) -> float:
    """Share of the scene's centre that shows seed-coloured (golden brown) pixels."""
    import imageio.v3 as iio

    img = np.asarray(iio.imread(io.BytesIO(png)))[..., :3].astype(int)
    h, w = img.shape[:2]
    c = img[int(0.15 * h):int(0.95 * h), int(0.15 * w):int(0.55 * w)]
    r, g, b = c[..., 0], c[..., 1], c[..., 2]
    return float(np.mean((r - b > 60) & (r > 90) & (g > 60) & (r >= g)))


def test_run_button_starts_a_run_and_the_pile_renders(lab, page):
    page.get_by_role("tab", name="Pile").click()
    page.wait_for_timeout(1500)
    empty = seed_pixels(page.screenshot())
    page.get_by_role("button", name="Run", exact=True).click()
    assert wait(lambda: lab.runner.state != "idle", 30)  # the click started a run
    assert wait(lambda: lab.pile_scene.shown_seq >= 2, 60)  # frames reached the scene
    # software WebGL on 2 busy cores may draw the first frames late, and the seeds pour in from
    # the top: poll the screenshot rather than read one frame at a fixed delay. The empty scene
    # reads 0, the settled 300-seed pile 0.54% of the crop (measured 2026-12-18): wait for 0.2%
    shares = []
    assert wait(lambda: shares.append(seed_pixels(page.screenshot())) or shares[-1] > 0.002, 30, 0.5), shares
    assert empty < 0.001, empty
    assert "steps/s" in page.get_by_text("steps/s").first.inner_text()


def test_a_slider_changes_a_parameter_the_engine_uses(lab, page):
    # the Run click is the test above; here a fresh run is started and paused from the server side,
    # so a slow software-rendered page cannot make this test about clicking instead of the slider
    # (and the run above, which may be about to finish, cannot end before the pause arrives)
    lab.pile_reset.value = True
    assert wait(lambda: not lab.runner.busy, 60)
    lab.pile_run.value = True
    assert wait(lambda: lab.runner.busy, 60)
    lab.pile_pause.value = True
    assert wait(lambda: lab.runner.state == "paused", 60)
    page.get_by_role("tab", name="Contacts").click()
    slider = page.get_by_role("slider").first  # seed–seed static friction, 0.55, step 0.01
    slider.focus()
    for _ in range(3):
        slider.press("ArrowRight")
    assert wait(lambda: lab.contacts.value("seed", "seed", "static_friction") == pytest.approx(0.58), 20)
    assert wait(lambda: lab.runner.pair_tables_applied >= 1, 20)
    i = lab.contacts.materials.index("seed")
    assert lab.runner.applied_pair_table[i, i, P_MU_S] == pytest.approx(0.58)
    assert float(slider.get_attribute("aria-valuenow")) == pytest.approx(0.58)
    lab.pile_reset.value = True


def test_a_calibration_stage_table_appears(lab, page):
    page.get_by_role("tab", name="Calibration").click()
    page.get_by_text("Factors and levels (Table 7)").wait_for()  # the paper's stage 1 by default
    page.get_by_role("button", name="Run next stage").click()
    page.get_by_text("Design and runs", exact=True).wait_for(timeout=60_000)
    table = page.locator("table").filter(has_text="angle_deg").first
    table.wait_for()
    assert table.locator("tr").count() == 13  # header + the 12 Plackett–Burman runs
    assert lab.pipeline.views["screening"].status == "done"


def test_a_calibration_pile_is_drawn_from_its_snapshot(lab, page, tmp_path):
    # a stage's run is shown from its snapshot: here a carved 25-degree cone stands in for the
    # DEM pile a run would have saved under that run's seed
    from dem.measure import measure_pile_angle
    from dem.rigs.calibration import write_snapshot
    from dem.synthetic_piles import carved_cone
    if lab.pipeline is None or lab.pipeline.views["screening"].status != "done":
        page.get_by_role("tab", name="Calibration").click()
        page.get_by_role("button", name="Run next stage").click()
        assert wait(lambda: lab.pipeline is not None and lab.pipeline.views["screening"].status == "done", 60)
    lab.cal_stage.value = lab.cal_stage.options[0]
    seed = int(lab.pipeline.views["screening"].tables[0][1]["seed"].iloc[0])
    x = carved_cone(25.0, 6.0, 0, diameter_m=3e-3)
    r = np.full(len(x), 1.5e-3)
    write_snapshot(tmp_path, seed, {"B": 0.05}, x, r, measure_pile_angle(x, r))
    lab.cal_pile_folder.value = str(tmp_path)
    assert wait(lambda: lab.cal_pile.value == str(seed), 20)  # the stage's run is offered
    page.get_by_role("tab", name="Pile").click()
    page.wait_for_timeout(1000)
    before = seed_pixels(page.screenshot())
    page.get_by_role("tab", name="Calibration").click()
    page.get_by_text("Piles of this stage").click()
    page.get_by_role("button", name="Show pile in 3D").click()
    assert wait(lambda: f"pile seed {seed}" in lab.cal_pile_text.content, 30)
    shots = []  # software rendering on a busy machine may take a few frames to reach the new camera

    def drawn():
        shots.append(seed_pixels(page.screenshot()))
        return shots[-1] > before + 0.02
    assert wait(drawn, 20), (before, shots)
    lab.rec_live.value = True
    lab.cal_pile_folder.value = ""


def test_a_calibrated_card_loaded_in_the_browser_sets_its_protocol(lab, page, tmp_path):
    # the card goes through the browser's own file chooser and viser's upload
    from dem.materials import DEFAULT_MATERIAL_CARD
    from tests.test_gui_server import restore_plain_card
    from tests.test_gui_state import CALIBRATED_UNDER
    card = tmp_path / "calibrated.toml"
    card.write_text(DEFAULT_MATERIAL_CARD.read_text(encoding="utf-8") + CALIBRATED_UNDER, encoding="utf-8")
    page.get_by_role("tab", name="Contacts").click()
    page.get_by_text("Material card file").click()
    try:
        with page.expect_file_chooser() as chooser:
            page.get_by_role("button", name="Load card (.toml)").click()
        chooser.value.set_files(str(card))
        # the upload's handler runs on viser's thread: its notification is the last thing it does
        assert wait(lambda: any(m[1] == "Material card loaded" and "calibrated.toml" in m[2] for m in lab.messages), 30)
        assert (lab.c_rolling.value, lab.pile_dt.value, lab.pile_clear.value) == ("edem-hold", 0.1, True)
        page.get_by_text("calibrated under rolling edem-hold").first.wait_for(timeout=20_000)  # the tab says so
    finally:
        restore_plain_card(lab)


def test_the_card_saved_in_the_browser_names_the_protocol_the_lab_runs(lab, page, tmp_path):
    # the download is the browser's own: viser's file transfer, then the page's save
    import tomllib
    from dem.materials import DEFAULT_MATERIAL_CARD
    from tests.test_gui_server import restore_plain_card
    from tests.test_gui_state import CALIBRATED_UNDER
    card = tmp_path / "calibrated.toml"
    card.write_text(DEFAULT_MATERIAL_CARD.read_text(encoding="utf-8") + CALIBRATED_UNDER, encoding="utf-8")
    try:
        lab.contacts.load_card(card)
        lab._sync_contacts_gui()
        lab._show_card_protocol()
        lab.c_rolling.value = "epsd"
        page.get_by_role("tab", name="Contacts").click()
        save = page.get_by_role("button", name="Save card")
        if not save.is_visible():
            page.get_by_text("Material card file").click()
        with page.expect_download() as download:
            save.click()
        saved = tomllib.loads(open(download.value.path(), encoding="utf-8").read())
        assert saved["calibration"]["rolling"] == "edem-hold"
        assert (saved["protocol"]["rolling"], saved["protocol"]["dt_fraction"]) == ("epsd", 0.1)
    finally:
        restore_plain_card(lab)
