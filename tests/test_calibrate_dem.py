"""A reduced seed calibration end to end on the real DEM rig: 600-seed piles in a 12 mm cylinder on a
short schedule, two factors (seed-seed and seed-steel rolling friction), every stage. About 30 piles
on two worker processes of one thread each (the machine's two cores; a pile's angle does not
depend on the executor): the slowest test here, and the only one that runs the whole procedure on
the engine.

Physics asserted: rolling friction raises the pile angle (a positive, significant screening effect,
a rising ascent path), the verified angle meets the target within the pile-to-pile noise the
surface's centre points measure, and the calibrated values (far above Table 3's 0.01-0.07 and
0.01-0.05) are flagged. The run store resumes: a second run computes no pile."""
import contextlib
import io
import json
import math

import pandas as pd
import pytest

from app.cli import main
from dem.materials import load_material_card

CONFIG = """
[calibration]
n_particles = 600
dt_fraction = 0.2          # half the steps of the seed default (0.1): this is about the procedure
n_steps = 2
extend_by = 1
max_steps = 8
verification_replicates = 2
pb_runs = 12
moving = ["B", "E"]

[factors]
only = ["B", "E"]
B = { pair = "seed-seed", parameter = "rolling_friction", low = 0.12, high = 0.26 }
E = { pair = "seed-steel", parameter = "rolling_friction", low = 0.08, high = 0.18 }

[steps.values]
B = 0.05
E = 0.05

[geometry]
cylinder_inner_diameter_m = 0.012
cylinder_height_m = 0.046
fill_top_m = 0.045
fill_time_s = 0.2
lift_speed_m_s = 0.1
lift_height_m = 0.005
rest_max_s = 0.2
"""


def _calibrate(args):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        assert main(args) == 0
    return json.loads(buf.getvalue())


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    d = tmp_path_factory.mktemp("calibrate")
    cfg = d / "reduced.toml"
    cfg.write_text(CONFIG)
    args = ["calibrate", "--component", "seed", "--config", str(cfg), "--store", str(d / "calib.sqlite"),
            "--executor", "local", "--workers", "2", "--threads", "1", "--out", str(d / "run"), "--json"]
    return _calibrate(args), args, d


def test_rolling_friction_raises_the_pile_angle(reduced):
    s, _, d = reduced
    sig = {r["name"]: r for r in s["significance"]}
    assert sig["B"]["effect_deg"] > 0 and sig["B"]["p"] < 0.05
    assert sig["E"]["effect_deg"] > 0
    path = pd.read_csv(d / "run" / "tables" / "ascent_path.csv")
    best = int(path.loc[path["error"].abs().idxmin(), "step"])
    assert path.loc[path["step"] == best, "mean"].iloc[0] > path["mean"].iloc[0] + 5  # the climb raises the angle


def test_verification_meets_the_target_within_the_pile_noise(reduced):
    s, _, d = reduced
    anova = pd.read_csv(d / "run" / "tables" / "surface_anova.csv").set_index("source")
    noise_sd = math.sqrt(anova.loc["Pure Error", "mean_sq"])  # five centre piles, different seeds
    assert 0.2 < noise_sd < 8.0
    assert abs(s["verification"]["error"]) <= 2 * noise_sd
    assert abs(s["predicted_deg"] - 27.34) < 1e-6 or any("comes closest" in n for n in s["notes"])


def test_values_outside_tables_2_5_are_flagged_and_the_card_reads_back(reduced):
    s, _, d = reduced
    flagged = {(r["pair"], r["parameter"]): r["status"] for r in s["out_of_measured_range"]}
    assert flagged == {("seed-seed", "rolling_friction"): "above", ("seed-steel", "rolling_friction"): "above"}
    card = load_material_card(s["files"]["card"])
    assert card.pair("seed", "seed").rolling_friction == pytest.approx(s["values"]["B"])
    assert card.pair("seed", "steel").rolling_friction == pytest.approx(s["values"]["E"])
    assert card.pair("seed", "steel").static_friction == 0.56  # not a factor: the base card's value
    html = (d / "run" / "report.html").read_text()
    assert html.count("<svg") >= 4 and "outside the measured ranges" in html
    assert len(pd.read_csv(d / "run" / "tables" / "screening_runs.csv")) == 12


def test_the_run_store_resumes_without_recomputing(reduced):
    s, args, _ = reduced
    again = _calibrate(args)
    assert again["new_piles_this_run"] == 0 and again["piles"] == s["piles"]
    assert again["values"] == s["values"] and again["verification"] == s["verification"]
