"""Designs equal the published standard tables; coding, randomisation and the design checks."""
import numpy as np
import pandas as pd
import pytest

from doe.box_behnken import box_behnken
from doe.central_composite import central_composite
from doe.checks import check_design
from doe.factorial import fractional_factorial, full_factorial
from doe.factors import Factor, to_actual, to_coded
from doe.plackett_burman import plackett_burman, plackett_burman_matrix

# First rows printed by Plackett & Burman (1946), Biometrika 33, p. 323.
PB_1946_FIRST_ROWS = {
    8: "+ + + - + - -",
    12: "+ + - + + + - - - + -",
    16: "+ + + + - + - + + - - + - - -",
    20: "+ + - - + + + + - + - + - - - - + + -",
    24: "+ + + + + - + - + + - - + + - - + - + - - - -",
}


def _signs(text):
    return np.array([1.0 if s == "+" else -1.0 for s in text.split()])


@pytest.mark.parametrize("n", sorted(PB_1946_FIRST_ROWS))
def test_plackett_burman_is_the_1946_cyclic_design(n):
    m = plackett_burman_matrix(n)
    g = _signs(PB_1946_FIRST_ROWS[n])
    assert m.shape == (n, n - 1)
    for i in range(n - 1):  # each row is the generator shifted i places to the right
        np.testing.assert_array_equal(m[i], np.roll(g, i))
    np.testing.assert_array_equal(m[-1], -np.ones(n - 1))
    np.testing.assert_array_equal(m.T @ m, n * np.eye(n - 1))  # orthogonal, balanced columns


def test_pb12_with_six_factors_is_the_papers_table8_layout():
    # Design-Expert's 12-run PB (Table 8 of the millet paper, with its rows 9 and 10 as Design-Expert prints them)
    table8 = np.array([
        [+1, +1, -1, +1, +1, +1], [-1, +1, +1, -1, +1, +1], [+1, -1, +1, +1, -1, +1], [-1, +1, -1, +1, +1, -1],
        [-1, -1, +1, -1, +1, +1], [-1, -1, -1, +1, -1, +1], [+1, -1, -1, -1, +1, -1], [+1, +1, -1, -1, -1, +1],
        [+1, +1, +1, -1, -1, -1], [-1, +1, +1, +1, -1, -1], [+1, -1, +1, +1, +1, -1], [-1, -1, -1, -1, -1, -1]])
    d = plackett_burman(6, 12)
    np.testing.assert_array_equal(d.coded[list("ABCDEF")].to_numpy(), table8)
    assert d.dummies == ("dummy1", "dummy2", "dummy3", "dummy4", "dummy5")


def test_plackett_burman_rejects_impossible_requests():
    with pytest.raises(ValueError, match="at most 11"):
        plackett_burman(12, 12)
    with pytest.raises(ValueError, match="run counts"):
        plackett_burman(3, 10)


def _expand(patterns):
    """Box & Behnken's compact rows ('±' runs a two-level factorial) into runs."""
    rows = []
    for p in patterns:
        cols = p.split()
        pm = [i for i, c in enumerate(cols) if c == "±"]
        for k in range(2 ** len(pm)):
            row = np.zeros(len(cols))
            for bit, i in enumerate(pm):
                row[i] = 1.0 if (k >> bit) & 1 else -1.0
            rows.append(tuple(row))
    return sorted(rows)


# Box & Behnken (1960), Technometrics 2, designs for 3, 6 and 7 factors.
BBD_1960 = {
    3: ["± ± 0", "± 0 ±", "0 ± ±"],
    6: ["± ± 0 ± 0 0", "0 ± ± 0 ± 0", "0 0 ± ± 0 ±", "± 0 0 ± ± 0", "0 ± 0 0 ± ±", "± 0 ± 0 0 ±"],
    7: ["0 0 0 ± ± ± 0", "± 0 0 0 0 ± ±", "0 ± 0 0 ± 0 ±", "± ± 0 ± 0 0 0", "0 0 ± ± 0 0 ±",
        "± 0 ± 0 ± 0 0", "0 ± ± 0 0 ± 0"],
}


@pytest.mark.parametrize("k", [3, 6, 7])
def test_box_behnken_equals_the_1960_layouts(k):
    d = box_behnken(k, center_points=3)
    x = d.coded.to_numpy()
    non_centre = sorted(tuple(r) for r in x if np.any(r != 0))
    assert non_centre == _expand(BBD_1960[k])
    assert int((np.abs(x).sum(axis=1) == 0).sum()) == 3
    assert len(x) == {3: 15, 6: 51, 7: 59}[k]
    np.testing.assert_array_equal(x.T @ x, np.diag(np.diag(x.T @ x)))  # main effects orthogonal


@pytest.mark.parametrize("k,runs", [(4, 24), (5, 40)])
def test_box_behnken_four_and_five_factors_are_all_pairs(k, runs):
    d = box_behnken(k, center_points=0)
    x = d.coded.to_numpy()
    assert len(x) == runs
    assert set(map(int, np.abs(x).sum(axis=1))) == {2}
    pairs = {tuple(np.flatnonzero(r)) for r in x}
    assert len(pairs) == k * (k - 1) // 2


def test_box_behnken_default_centre_points_follow_design_expert():
    assert box_behnken(3).center_points == 5
    assert box_behnken(6).center_points == 6


def test_factorials_and_fractions():
    f = full_factorial(3)
    assert f.coded["A"].tolist() == [-1, 1, -1, 1, -1, 1, -1, 1]  # Yates order: A fastest
    half = fractional_factorial(4, {"D": "A*B*C"})
    assert half.notes["resolution"] == 4
    np.testing.assert_array_equal(half.coded["D"], half.coded["A"] * half.coded["B"] * half.coded["C"])
    q = fractional_factorial(5, {"D": "A*B", "E": "-A*C"})
    assert q.notes["resolution"] == 3 and q.n_runs == 8
    assert sorted(q.notes["defining_relation"]) == ["ABD", "ACE", "BCDE"]
    with pytest.raises(ValueError, match="base factors"):
        fractional_factorial(4, {"D": "A*X"})


def test_central_composite_alphas():
    assert central_composite(3, "rotatable").notes["alpha"] == pytest.approx(8 ** 0.25)
    assert central_composite(2, "face-centred", center_points=5).coded.abs().max().max() == 1.0
    # orthogonal alpha for k=2 with 5 centre points (N = 13, F = 4): (4 (sqrt 13 - 2)^2 / 4)^(1/4)
    assert central_composite(2, "orthogonal", 5).notes["alpha"] == pytest.approx(((13 ** 0.5 - 2) ** 2) ** 0.25)


def test_coding_round_trip_and_bad_factors():
    f = Factor("mu_rolling", 0.01, 0.09)
    assert f.to_coded(0.05) == pytest.approx(0.0) and f.to_actual(1) == pytest.approx(0.09)
    t = pd.DataFrame({"mu_rolling": [0.01, 0.03, 0.09], "other": [1, 2, 3]})
    back = to_actual(to_coded(t, [f]), [f])
    pd.testing.assert_frame_equal(back, t.astype({"mu_rolling": float}))
    with pytest.raises(ValueError, match="below the high level"):
        Factor("x", 1.0, 0.5)


def test_randomised_order_is_a_seeded_permutation():
    d = box_behnken(3)
    a, b = d.randomized(7), d.randomized(7)
    assert list(a.coded.index) == list(b.coded.index) != list(d.coded.index)
    pd.testing.assert_frame_equal(a.coded.sort_index(), d.coded)


def test_standard_designs_pass_every_check():
    assert check_design(plackett_burman(6, 12).coded[list("ABCDEF")], "pb") == []
    assert check_design(box_behnken(4).coded, "bbd") == []
    assert check_design(full_factorial(3, center_points=2).coded, "factorial") == []


def test_checks_say_what_is_wrong_and_where():
    x = box_behnken(3, center_points=2).coded.copy()
    x.index = range(1, len(x) + 1)
    x.loc[1, "A"] = 1.0      # run 1 (-1,-1,0) -> (+1,-1,0), a copy of run 3
    x.loc[5, "C"] = 2.0      # a level outside the coded cube
    found = check_design(x, "bbd")
    by = {(f.check, f.row, f.column) for f in found}
    assert ("range", 5, "C") in by
    assert any(f.check == "duplicate" and "rows 1, 3" in f.message for f in found)
    assert any(f.check == "missing" and "(-1, -1, 0)" in f.message for f in found)
    assert any(f.check == "extra" and f.column == "A" and "-1 gives the missing" in f.message for f in found)
    assert any(f.check == "balance" and f.column == "A" for f in found)
