"""`reposelab shape` prints the quality report; bad input gives exit 2 and a message."""
import json

from app.cli import main


def test_shape_cuboid_json(capsys):
    assert main(["shape", "--kind", "cuboid", "--size-mm", "8", "--grid", "12", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["name"] == "cluster/cuboid"
    assert report["build"]["grid_cells"] == 12 and report["build"]["smoothing"] == 10.0  # the paper's
    assert report["mesh_volume_mm3"] > report["union_volume_mm3"] > 0
    assert report["hausdorff_mm"] > 0


def test_shape_stalk_text(capsys):
    assert main(["shape", "--kind", "stalk", "--length-mm", "20", "--diameter-mm", "2"]) == 0
    out = capsys.readouterr().out
    assert "Hausdorff distance" in out and "stalk" in out


def test_shape_stalk_needs_dimensions(capsys):
    assert main(["shape", "--kind", "stalk"]) == 2
    assert "--length-mm" in capsys.readouterr().err


def test_shape_bad_mesh_file(tmp_path, capsys):
    path = tmp_path / "open.stl"
    path.write_text("solid open\nendsolid open\n")
    assert main(["shape", "--kind", "mesh", "--mesh", str(path)]) == 2
    assert "error" in capsys.readouterr().err
