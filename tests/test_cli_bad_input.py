"""Bad input to the CLI: a message that names what to change, exit status 2, no traceback, and
nothing simulated first (a long run must not be lost to a typo found at its end)."""
import json

import pytest

from app.cli import main
from app.gap import GapLab
from dem.materials import DEFAULT_MATERIAL_CARD
from dem.rigs.lifting_cylinder import LiftingCylinderTest

TINY = ["--n", "40", "--cylinder-diameter-mm", "8", "--cylinder-height-mm", "12", "--fill-top-mm", "11",
        "--fill-time-s", "0.005", "--lift-height-mm", "0.5", "--rest-max-s", "0.002", "--threads", "1"]


@pytest.fixture
def nothing_runs(monkeypatch):
    """Any pile, twin or calibration started fails the test."""
    def refuse(*args, **kwargs):
        raise AssertionError("the command simulated before it checked its input")
    monkeypatch.setattr(LiftingCylinderTest, "run", refuse)
    monkeypatch.setattr(GapLab, "twin", refuse)
    monkeypatch.setattr(GapLab, "surrogate", refuse)
    monkeypatch.setattr("app.commands.calibrate.run_calibration", refuse)


@pytest.mark.parametrize("argv, says", [
    (["pile", "--snapshot", "{tmp}/missing/pile.vtk"], "the folder {tmp}/missing does not exist"),
    (["pile", "--snapshot", "{tmp}/pile.txt"], "use a .vtk, .ply or .npz file name"),
    (["twin", "--effect", "cohesion", "--strength", "1e4", "--out", "{tmp}/missing/m.csv", "--truth", "{tmp}/t.json"],
     "--out {tmp}/missing/m.csv: the folder {tmp}/missing does not exist"),
    (["twin", "--effect", "cohesion", "--strength", "1e4", "--out", "{tmp}/m.csv", "--truth", "{tmp}/missing/t.json"],
     "--truth {tmp}/missing/t.json: the folder {tmp}/missing does not exist"),
    (["calibrate", "--component", "stalk", "--moving", "B,Z", "--store", "{tmp}/s.sqlite"],
     "moving names ['Z'], not among the factors"),
    (["calibrate", "--component", "stalk", "--config", "{tmp}/chrd.toml", "--store", "{tmp}/s.sqlite"],
     "response 'chrd_angle_deg' is not a pile angle: choose one of ['angle_of_repose_deg', 'chord_angle_deg'"),
    (["calibrate", "--component", "seed", "--store", "{tmp}/s.sqlite", "--out", "{tmp}/file.txt/out"],
     "cannot use {tmp}/file.txt/out"),
    (["diagnose", "{tmp}/missing.csv"], "cannot use {tmp}/missing.csv: No such file or directory"),
    (["bench", "diagnose", "--kinds", "effect,null", "--effects", "none", "--store", "{tmp}/b.sqlite"],
     "effect cases need 1 or more effects in the library, it has 0: draw null cases alone"),
    (["bench", "diagnose", "--kinds", "nulls", "--store", "{tmp}/b.sqlite"], "unknown case kinds ['nulls']"),
    (["bench", "flat", "--sizes", "3x,400"], "--sizes '3x,400': give whole numbers of spheres, comma-separated"),
    (["bench", "flat", "--sizes", "400,400"], "sizes [400, 400]: give two or more different pile sizes"),
    (["bench", "flat", "--sizes", "100,400", "--rounds", "0"], "rounds (0) and chunk_particle_steps"),
    (["bench", "diagnose", "--kinds", "null", "--design-runs", "9", "--store", "{tmp}/b.sqlite"],
     "design_runs = 9: give 0 (finite-difference steps)"),
    (["bench", "diagnose", "--kinds", "null", "--effects", "moisture", "--store", "{tmp}/b.sqlite"],
     "unknown effects ['moisture']"),
    (["diagnose", "paper", "--step-seeds", "4", "--store", "{tmp}/d.sqlite"], "step_seeds = 4: give 1 to 3"),
    (["diagnose", "paper", "--design-runs", "10", "--store", "{tmp}/d.sqlite"],
     "design_runs = 10: give 0 (finite-difference steps) or a Plackett-Burman run count that holds 6 parameters"),
    (["diagnose", "paper", "--design-runs", "8", "--step-seeds", "2", "--store", "{tmp}/d.sqlite"],
     "step_seeds = 2 has nothing to replicate"),
    (["diagnose", "paper", "--confirm", "--confirm-replicates", "0", "--store", "{tmp}/d.sqlite"],
     "--confirm-replicates 0: give 1 or more DEM runs"),
    (["diagnose", "paper", "--strength", "cohesion", "--store", "{tmp}/d.sqlite"],
     "--strength 'cohesion': write EFFECT=S1,S2,... with numbers"),
    (["diagnose", "paper", "--effects", "air_drag", "--strength", "cohesion=1e4", "--store", "{tmp}/d.sqlite"],
     "strengths given for ['cohesion'], which are not among the candidates ['air_drag']"),
    (["diagnose", "paper", "--strength", "air_drag=-1", "--store", "{tmp}/d.sqlite"],
     "effect air_drag: drag_coefficient = -1.0 - is outside"),
    (["calibrate", "--component", "seed", "--geometry", "lay_flat=yes", "--dry-run"],
     "--geometry lay_flat=yes: write true or false"),
    (["calibrate", "--component", "seed", "--geometry", "fill_top_m=high", "--dry-run"],
     "--geometry fill_top_m=high: not a number"),
    (["calibrate", "--component", "seed", "--geometry", "fill_packing=loose", "--dry-run"], "fill_packing"),
    (["pile", "--material", "{tmp}/sticky.toml"], "{tmp}/sticky.toml: its [calibration] table cannot be run"),
    (["pile", "--material", "{tmp}/short.toml"], "fill top 0.086 m is above the cylinder top"),
])
def test_bad_input_is_refused_with_a_message_before_anything_runs(argv, says, tmp_path, capsys, nothing_runs):
    (tmp_path / "file.txt").write_text("a file where a folder is asked for")
    (tmp_path / "chrd.toml").write_text('[calibration]\nresponse = "chrd_angle_deg"\n')  # a misspelled reading
    card = DEFAULT_MATERIAL_CARD.read_text(encoding="utf-8")  # calibrated under a protocol that cannot run:
    (tmp_path / "sticky.toml").write_text(card + '\n[calibration]\nrolling = "sticky"\n')  # an unknown model
    (tmp_path / "short.toml").write_text(card + '\n[calibration.geometry]\ncylinder_height_m = 0.05\n')
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"reposelab {argv[0]}: error:" in err and says.replace("{tmp}", str(tmp_path)) in err
    assert "Traceback" not in err


def test_a_pile_whose_snapshot_cannot_be_written_still_prints_its_result(tmp_path, capsys, monkeypatch):
    def disk_full(path, *args):
        raise OSError(28, "No space left on device", str(path))
    monkeypatch.setattr("app.commands.pile.write_snapshot", disk_full)
    target = tmp_path / "pile.npz"
    assert main(["pile", *TINY, "--snapshot", str(target), "--json"]) == 2
    out, err = capsys.readouterr()
    result = json.loads(out)
    assert result["n_particles"] == 40 and result["steps"] > 0
    assert f"cannot use {target}: No space left on device" in err


def test_geometry_switches_and_choices_reach_the_rig_as_written(capsys):
    # --geometry parsed every value as a number, so fill_packing=random could not be asked for
    assert main(["calibrate", "--component", "seed", "--geometry", "fill_packing=random", "--geometry",
                 "fill_top_m=0.08", "--rolling", "edem-hold", "--dry-run", "--json"]) == 0
    setup = json.loads(capsys.readouterr().out)["simulator"]
    assert setup["geometry"]["fill_packing"] == "random" and setup["geometry"]["fill_top_m"] == 0.08
    assert setup["rolling"] == "edem-hold"
    assert main(["calibrate", "--component", "stalk", "--geometry", "lay_flat=false", "--dry-run", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["simulator"]["geometry"].get("lay_flat", False) is False
