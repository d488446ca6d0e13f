"""The paper's Eqs. (1)-(7) and Table 1: the reductions reproduce the published numbers."""
import json
import math

import numpy as np
import pytest

from app.cli import main
from doe import intrinsic
from doe.paper import paper_dir
from dem.materials import load_card_table

TABLE1 = paper_dir() / "table01_poisson.csv"


def test_table1_means_sd_and_se_are_reproduced_and_the_printed_sd_is_the_sample_sd():
    r = intrinsic.reduce_file(TABLE1, "poisson")
    s = r.summary.set_index("group")
    means = s["mean"].round(2).tolist()
    assert means == [0.38, 0.37, 0.26]  # "yielding Poisson's ratios of 0.38, 0.37, and 0.26"
    # ten readings of -0.01, 0 (x4), +0.01 about the mean: sample SD sqrt(6e-4/9), population sqrt(6e-4/10)
    assert s["sd"].tolist() == pytest.approx([math.sqrt(6e-4 / 9)] * 3, rel=1e-9)
    assert s["sd"].round(4).tolist() == [0.0082] * 3
    assert s["sd_population"].round(4).tolist() == [0.0077] * 3  # not what Table 1 prints
    assert s["se"].round(4).tolist() == [0.0026] * 3
    assert (s["n"] == 10).all()
    p = r.printed
    assert len(p) == 9 and p["agrees"].all()  # 3 statistics x 3 components, every printed cell
    assert not p.loc[p["statistic"] == "sd", "population_agrees"].any()
    assert any("sample SD" in n for n in r.notes)


def test_table1_means_differ_from_table6_where_the_card_notes_it():
    card = load_card_table()
    r = intrinsic.reduce_file(TABLE1, "poisson").summary
    table6 = [card["materials"][c]["poisson_ratio"]["value"] for c in ("seed", "cluster", "stalk")]
    assert table6 == [0.39, 0.36, 0.25]
    assert [round(m - t, 2) for m, t in zip(r["mean"], table6)] == [-0.01, 0.01, 0.01]


def test_poisson_eq1_from_raw_dimensions():
    # a 1.51 mm wide, 1.48 mm high seed compressed by 0.08 mm (5.4 %) widening by 2.05 %: nu = 0.38
    b1, b2 = 1.48, 1.40
    a1 = 1.51
    a2 = a1 * (1 + 0.38 * (b1 - b2) / b1)
    assert intrinsic.poisson_ratio(a1, a2, b1, b2) == pytest.approx(0.38, rel=1e-12)
    with pytest.raises(ValueError, match="axial strain"):
        intrinsic.poisson_ratio(1.5, 1.6, 1.4, 1.4)


def test_shear_modulus_eq3_gives_the_papers_printed_moduli():
    card = load_card_table()
    cluster, stalk = card["materials"]["cluster"], card["materials"]["stalk"]
    e_cluster = cluster["measured_elastic_modulus_pa"]["value"] / 1e6   # 0.43 MPa
    e_stalk = stalk["measured_elastic_modulus_pa"]["value"] / 1e6       # 3.61 MPa
    # Results text: cluster G 0.16 MPa from E 0.43 MPa with Table 1's nu = 0.37
    assert round(float(intrinsic.shear_modulus(e_cluster, 0.37)), 2) == 0.16
    # Table 6: stalk G 1.44 MPa = 3.61 / (2 x 1.25) with Table 6's nu = 0.25 (the text's 1.45 is not)
    assert round(float(intrinsic.shear_modulus(e_stalk, stalk["poisson_ratio"]["value"])), 2) == 1.44
    assert stalk["shear_modulus_pa"]["value"] / 1e6 == 1.44


def test_elastic_modulus_eq2_units_and_strain_from_lengths(tmp_path):
    # 2 N on 5 mm^2 at 4 % strain: 0.4 MPa / 0.04 = 10 MPa
    assert intrinsic.elastic_modulus_mpa(2.0, 5.0, 0.04) == pytest.approx(10.0)
    f = tmp_path / "modulus.csv"
    f.write_text("Test,F1 (N),A3 (mm2),B1 (mm),B2 (mm)\n1,2.0,5.0,10.0,9.6\n2,3.0,5.0,10.0,9.4\n")
    r = intrinsic.reduce_file(f, "modulus", poisson=0.25)
    per = r.per_reading
    assert per["elastic_modulus_mpa"].tolist() == pytest.approx([10.0, 10.0])
    assert per["shear_modulus_mpa"].tolist() == pytest.approx([4.0, 4.0])


def test_friction_eq4_eq5_read_as_tangents_of_the_critical_angles():
    # Table 2/3 seed-seed: static 0.48-0.72, rolling 0.01-0.07
    assert intrinsic.static_friction(math.degrees(math.atan(0.55))) == pytest.approx(0.55)
    assert intrinsic.static_friction(45.0) == pytest.approx(1.0)
    alpha = math.degrees(math.atan(0.03))
    assert intrinsic.rolling_friction(alpha) == pytest.approx(0.03)  # dimensionless, independent of radius
    # Eq. (5) as printed with r = 0.75 mm (the seed's model radius): a lever arm in mm; / r gives mu_r back
    arm = intrinsic.rolling_lever_arm_mm(0.75, alpha)
    assert arm == pytest.approx(0.0225) and arm / 0.75 == pytest.approx(0.03)
    with pytest.raises(ValueError, match="angle"):
        intrinsic.static_friction(95.0)


def test_restitution_eq6_signed_velocities_and_eq7_drop_heights():
    # seed-seed e = 0.39 (the paper's calibrated value): 1 m/s onto a resting equal seed
    v1a, v2a = (1 - 0.39) / 2, (1 + 0.39) / 2
    assert intrinsic.restitution_from_velocities(v1a, v2a, 1.0, 0.0) == pytest.approx(0.39)
    with pytest.raises(ValueError, match="signed"):
        intrinsic.restitution_from_velocities(0.6, 0.2, 1.0, 0.0)  # would pass through each other
    # seed-steel e = 0.45: dropped 100 mm, rebounds 20.25 mm
    assert intrinsic.restitution_from_drop(20.25, 100.0) == pytest.approx(0.45)


def test_drop_table_grouped_by_pair_gives_mean_sd_se(tmp_path):
    f = tmp_path / "drop.csv"
    rows = ["pair,H,h"] + [f"seed-steel,100,{h}" for h in (18.0, 20.25, 22.5)] + [f"stalk-steel,100,{h}" for h in (16, 16)]
    f.write_text("\n".join(rows) + "\n")
    s = intrinsic.reduce_file(f, "drop", group="pair").summary.set_index("group")
    e = np.sqrt(np.array([18.0, 20.25, 22.5]) / 100)
    assert s.loc["seed-steel", "mean"] == pytest.approx(e.mean())
    assert s.loc["seed-steel", "sd"] == pytest.approx(e.std(ddof=1))
    assert s.loc["seed-steel", "se"] == pytest.approx(e.std(ddof=1) / math.sqrt(3))
    assert s.loc["stalk-steel", "mean"] == pytest.approx(0.4) and s.loc["stalk-steel", "sd"] == 0.0


def test_cli_json_reproduces_table1(capsys):
    assert main(["intrinsic", str(TABLE1), "--test", "poisson", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [round(r["mean"], 2) for r in out["summary"]] == [0.38, 0.37, 0.26]
    assert all(r["agrees"] for r in out["printed"])


def test_cli_names_missing_columns(tmp_path, capsys):
    f = tmp_path / "bad.csv"
    f.write_text("Test,A1,A2\n1,1.5,x\n")
    assert main(["intrinsic", str(f), "--test", "poisson"]) == 2
    assert "A1" in capsys.readouterr().err
