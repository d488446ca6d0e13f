"""Mass properties of unions of spheres against closed forms and independent integrals."""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial.transform import Rotation

from shapes.template import ParticleTemplate
from shapes.union import union_moments

# quad warns of round-off at the slice kinks; the references still agree to 1e-9
pytestmark = pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")


def axial_union(z_centres, radii):
    """Independent reference for balls centred on one axis: each slice is a disc of radius
    max_i rho_i(z), so volume and moments are 1-D integrals (scipy quad, breakpoints given)."""
    z_centres, radii = np.asarray(z_centres, float), np.asarray(radii, float)

    def rho2(z):
        return max(0.0, float(np.max(radii**2 - (z - z_centres) ** 2)))

    pts = np.sort(np.concatenate([z_centres - radii, z_centres + radii]))
    lo, hi, inner = pts[0], pts[-1], list(pts[1:-1])
    kw = dict(limit=400, points=inner or None, epsabs=0.0, epsrel=1e-12)
    vol = quad(lambda z: np.pi * rho2(z), lo, hi, **kw)[0]
    zc = quad(lambda z: np.pi * rho2(z) * z, lo, hi, **kw)[0] / vol
    s_axis = quad(lambda z: np.pi * rho2(z) * (z - zc) ** 2, lo, hi, **kw)[0]
    s_across = quad(lambda z: np.pi * rho2(z) ** 2 / 4.0, lo, hi, **kw)[0]
    return vol, zc, s_axis, s_across


def test_single_sphere_is_exact():
    r, rho = 0.75e-3, 1200.0
    t = ParticleTemplate.from_spheres("s", [[1e-3, -2e-3, 5e-3]], [r], rho)
    mass = rho * 4.0 / 3.0 * np.pi * r**3
    assert t.volume_m3 == pytest.approx(4.0 / 3.0 * np.pi * r**3, rel=1e-12)
    assert t.mass_kg == pytest.approx(mass, rel=1e-12)
    np.testing.assert_allclose(t.principal_moments_kg_m2, 0.4 * mass * r**2, rtol=1e-12)
    np.testing.assert_allclose(t.origin_m, [1e-3, -2e-3, 5e-3], atol=1e-15)
    np.testing.assert_allclose(t.centres_m, 0.0, atol=1e-15)
    assert t.mass_rel_error_estimate == 0.0


@pytest.mark.parametrize("r1, r2, d", [(1.0, 1.0, 1.0), (1.0, 0.6, 1.2), (1.0, 0.5, 0.3), (2.0, 1.0, 2.9)])
def test_two_spheres_lens_volume_and_inertia(r1, r2, d):
    # textbook lens (intersection) volume of two balls at distance d
    lens = np.pi * (r1 + r2 - d) ** 2 * (d**2 + 2 * d * r2 - 3 * r2**2 + 2 * d * r1 + 6 * r1 * r2 - 3 * r1**2) / (12 * d)
    if d + r2 <= r1:
        lens = 4 / 3 * np.pi * r2**3
    union = 4 / 3 * np.pi * (r1**3 + r2**3) - lens
    # put the pair along an arbitrary direction, away from the origin
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    start = np.array([0.3, -0.2, 0.1])
    t = ParticleTemplate.from_spheres("pair", [start, start + d * axis], [r1, r2], density_kg_m3=1.0)
    vol, zc, s_axis, s_across = axial_union([0.0, d], [r1, r2])
    assert t.volume_m3 == pytest.approx(union, rel=1e-10)
    assert t.volume_m3 == pytest.approx(vol, rel=1e-9)
    np.testing.assert_allclose(t.origin_m, start + zc * axis, atol=1e-9)
    # axial moment = 2 * s_across (x^2 + y^2), transverse = s_across + s_axis; ascending order
    expected = np.sort([2 * s_across, s_across + s_axis, s_across + s_axis])
    np.testing.assert_allclose(t.principal_moments_kg_m2, expected, rtol=1e-9)
    if d + r2 > r1:  # not one ball inside the other: the pair's axis is a principal axis
        sym_axis = 0 if 2 * s_across < s_across + s_axis else 2  # the unique moment's axis
        assert abs(t.rotation[:, sym_axis] @ axis) == pytest.approx(1.0, abs=1e-9)


def test_capsule_like_chain_matches_axial_union_and_capsule():
    r, length, n = 1.0, 10.0, 81  # spacing 0.1 r: ridges 1.25e-3 r deep
    z = np.linspace(-(length / 2 - r), length / 2 - r, n)
    centres = np.zeros((n, 3))
    centres[:, 2] = z
    m = union_moments(centres, np.full(n, r))
    vol, _, s_axis, s_across = axial_union(z, np.full(n, r))
    assert m.exact  # parallel nested caps: no quadrature
    assert m.volume_m3 == pytest.approx(vol, rel=1e-9)
    np.testing.assert_allclose(np.diag(m.second_moment_m5), [s_across, s_across, s_axis], rtol=1e-9)
    # analytic capsule: cylinder of length h = length - 2r plus a sphere
    h = length - 2 * r
    v_caps = np.pi * r**2 * h + 4 / 3 * np.pi * r**3
    assert m.volume_m3 == pytest.approx(v_caps, rel=1e-3)
    assert m.volume_m3 < v_caps  # the chain sits inside the capsule
    # capsule second moment along the axis (hemisphere centroids at 3r/8 beyond the cylinder)
    s_axis_caps = np.pi * r**2 * h**3 / 12 + 4 / 3 * np.pi * r**3 * (h**2 / 4 + 3 * h * r / 8 + r**2 / 5)
    assert m.second_moment_m5[2, 2] == pytest.approx(s_axis_caps, rel=1e-2)


def test_many_overlapping_spheres_against_monte_carlo():
    rng = np.random.default_rng(7)
    c = rng.uniform(-1.0, 1.0, (25, 3))
    r = rng.uniform(0.35, 0.8, 25)
    m = union_moments(c, r)
    ref = union_moments(c, r, polar_nodes=160)
    assert not m.exact
    # the estimate (change when the rule is halved) is of the size of the actual error
    assert abs(m.volume_m3 / ref.volume_m3 - 1) < 3 * m.relative_error_estimate + 1e-7
    assert m.relative_error_estimate < 1e-3
    n = 600_000
    lo, hi = (c - r[:, None]).min(0), (c + r[:, None]).max(0)
    p = np.random.default_rng(1).uniform(lo, hi, (n, 3))
    inside = np.zeros(n, bool)
    for ci, ri in zip(c, r):
        inside |= ((p - ci) ** 2).sum(axis=1) < ri * ri
    frac = inside.mean()
    v_mc = frac * np.prod(hi - lo)
    sigma = np.sqrt(frac * (1 - frac) / n) * np.prod(hi - lo)
    assert abs(m.volume_m3 - v_mc) < 5 * sigma
    centroid_mc = p[inside].mean(axis=0)
    np.testing.assert_allclose(m.centroid_m, centroid_mc, atol=5e-3)


def test_contained_and_duplicate_spheres_count_once():
    one = union_moments([[0, 0, 0]], [1.0])
    dup = union_moments([[0, 0, 0], [0, 0, 0], [0.2, 0, 0]], [1.0, 1.0, 0.5])
    assert dup.volume_m3 == pytest.approx(one.volume_m3, rel=1e-12)
    np.testing.assert_allclose(dup.second_moment_m5, one.second_moment_m5, rtol=1e-12)


def test_body_frame_is_principal_and_invariant_under_rigid_motion():
    rng = np.random.default_rng(3)
    c = rng.normal(0.0, 1e-3, (12, 3)) * [2.0, 1.0, 0.5]
    r = rng.uniform(0.6e-3, 1.0e-3, 12)
    a = ParticleTemplate.from_spheres("a", c, r, 800.0)
    rot = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    b = ParticleTemplate.from_spheres("b", c @ rot.T + [0.01, 0.02, -0.03], r, 800.0)
    np.testing.assert_allclose(b.principal_moments_kg_m2, a.principal_moments_kg_m2, rtol=2e-3)
    assert b.mass_kg == pytest.approx(a.mass_kg, rel=2e-3)
    for t in (a, b):
        assert np.linalg.det(t.rotation) == pytest.approx(1.0)
        np.testing.assert_allclose(t.to_input_frame(t.centres_m), c if t is a else c @ rot.T + [0.01, 0.02, -0.03],
                                   atol=1e-12)
        # body-frame inertia recomputed from the body-frame spheres is diagonal with the same moments
        again = ParticleTemplate.from_spheres("again", t.centres_m, t.radii_m, 800.0)
        # (the direction rule is tied to each sphere, so a rotated input moves the result ~1e-5)
        np.testing.assert_allclose(again.origin_m, 0.0, atol=1e-7)
        np.testing.assert_allclose(again.principal_moments_kg_m2, t.principal_moments_kg_m2, rtol=1e-3)


def test_scaling_laws():
    t = ParticleTemplate.from_spheres("pair", [[0, 0, 0], [1e-3, 0, 0]], [1e-3, 0.7e-3], 300.0)
    s = t.scaled(2.0)
    assert s.mass_kg == pytest.approx(8 * t.mass_kg)
    np.testing.assert_allclose(s.principal_moments_kg_m2, 32 * t.principal_moments_kg_m2)


@pytest.mark.parametrize("centres, radii, match", [
    (np.zeros((0, 3)), np.zeros(0), "non-empty"),
    ([[0, 0, 0]], [-1.0], "positive"),
    ([[0, 0, 0]], [1.0, 2.0], "shape"),
    ([[0, 0, np.nan]], [1.0], "finite"),
])
def test_bad_spheres_are_refused(centres, radii, match):
    with pytest.raises(ValueError, match=match):
        union_moments(np.asarray(centres, float), np.asarray(radii, float))


def test_bad_density_is_refused():
    with pytest.raises(ValueError, match="density"):
        ParticleTemplate.from_spheres("x", [[0, 0, 0]], [1.0], 0.0)
