"""Stellar populations and the FUV field (hydro.stars): tables, natal ramp, G0 sums, bad input."""
import numpy as np
import pytest

from hydro import stars
from hydro.units import KPC

# ------------------------------------------------------------------------ SSP tables

# ism-data.md 11a, Z = 0.02: (row age [yr], log L_FUV [erg/s/Msun], log N_Lyc [1/s/Msun])
Z02_ROWS = [(1.0000e6, 35.8107, 46.3913), (3.0200e6, 35.8739, 46.2861),
            (1.0000e7, 35.0310, 44.0336), (1.0152e8, 33.0167, 39.3270)]


@pytest.mark.parametrize("age_yr, log_fuv, log_nlyc", Z02_ROWS)
def test_z02_table_values_at_rows(age_yr, log_fuv, log_nlyc):
    # at a row age the interpolation returns the tabulated value (4-decimal data: 1e-4 dex)
    pop = stars.ssp(0.02)
    assert abs(np.log10(pop.fuv(age_yr / 1e6)) - log_fuv) < 1e-4
    assert abs(np.log10(pop.ionising(age_yr / 1e6)) - log_nlyc) < 1e-4


def test_interpolation_bracketed_and_log_linear():
    for name in ("z0001", "z004", "z02", "z10", "emp"):
        pop = stars.ssp(name)
        t = pop.age_myr
        mid = np.sqrt(t[:-1] * t[1:])            # geometric midpoints of all row pairs
        for col, get in (("log_fuv", lambda a: np.log10(pop.fuv(a))),
                         ("log_nlyc", lambda a: np.log10(pop.ionising(a))),
                         ("V", lambda a: pop.magnitudes(a)["V"]),
                         ("mass", pop.remaining_mass), ("snr", pop.sn_rate)):
            y = pop.table[col]
            v = get(mid)
            lo, hi = np.minimum(y[:-1], y[1:]), np.maximum(y[:-1], y[1:])
            tol = 1e-12 * np.maximum(np.abs(y[1:]), 1e-30)
            assert (v >= lo - tol).all() and (v <= hi + tol).all(), (name, col)
            # linear in log age: the geometric midpoint takes the mean of the two rows
            np.testing.assert_allclose(v, 0.5 * (y[:-1] + y[1:]), rtol=1e-12, atol=1e-24)


def test_age_ends_and_vectorisation():
    pop = stars.ssp(0.02)
    # below the first row (0.126 Myr) the first row; the table is constant to 0.28 Myr
    assert pop.fuv(0.0) == pop.fuv(0.05) == pytest.approx(10 ** 35.7336, rel=1e-12)
    assert pop.fuv(2e4) == pytest.approx(10 ** pop.table["log_fuv"][-1], rel=1e-12)
    with pytest.raises(ValueError, match="last age"):
        pop.fuv(2.1e4)
    ages = np.array([[0.5, 1.0], [10.0, 100.0]])
    for f in (pop.fuv, pop.ionising, pop.remaining_mass, pop.sn_rate):
        out = f(ages)
        assert out.shape == ages.shape
        assert out[1, 0] == f(10.0)
    assert isinstance(pop.fuv(1.0), float)
    mags = pop.magnitudes(ages)
    assert set(mags) == set(stars.BANDS) | {"bol"}
    assert mags["U"].shape == ages.shape
    # data sanity: 1 Msun formed keeps 67 % of its mass at 20 Gyr; SNe only 3.6-21 Myr
    assert pop.remaining_mass(0.1) == 1.0 and pop.remaining_mass(2e4) == pytest.approx(0.6741)
    assert pop.sn_rate(3.0) == 0.0 and pop.sn_rate(10.0) > 0.0 and pop.sn_rate(100.0) == 0.0


def test_nearest_metallicity_in_log_z():
    pick = lambda Z: stars.ssp(Z).name   # noqa: E731
    assert pick(0.02) == "z02" and pick(0.004) == "z004"
    assert pick(0.003) == "z004" and pick(0.0035) == "z004"
    # log-nearest, not linear-nearest: the 0.0004/0.004 boundary is 0.00126 (linear: 0.0022)
    assert pick(0.0015) == "z004" and pick(0.001) == "z0004"
    assert pick(0.03) == "z02" and pick(0.033) == "z05"      # boundary 0.0316 (linear: 0.035)
    assert pick(1e-6) == "z0001" and pick(0.5) == "z10"      # beyond the ends: end tables
    assert pick("emp") == "emp" and pick("ssp_salp_z008") == "z008"
    assert stars.ssp(0.021) is stars.ssp(0.02)                # cached
    assert stars.ssp("emp").Z is None
    # emp is a variant of z02 (same Mbol, mass, SN columns) with more FUV (ism-data.md 11a)
    assert abs(np.log10(stars.ssp("emp").fuv(1.0)) - 36.1328) < 1e-4


def test_natal_fraction():
    f = stars.natal_fraction(np.array([0.0, 2.0, 4.0, 10.0]))
    np.testing.assert_allclose(f, [0.25, 0.625, 1.0, 1.0], rtol=0, atol=1e-15)
    assert stars.natal_fraction(1.0) == pytest.approx(0.4375)
    assert stars.natal_fraction(3.0, t_dark=6.0, obscured=0.5) == pytest.approx(0.75)


@pytest.mark.parametrize("bad, match", [(-1.0, "negative"), (np.nan, "NaN"),
                                        ([1.0, np.nan], r"ages \[1\] are NaN"),
                                        ("old", "numbers")])
def test_bad_ages(bad, match):
    for f in (stars.ssp(0.004).fuv, stars.ssp(0.004).magnitudes, stars.natal_fraction):
        with pytest.raises(ValueError, match=match) as err:
            f(bad)
        assert "\n" not in str(err.value)


@pytest.mark.parametrize("Z", [0.0, -0.02, np.nan, "z03", True, None])
def test_bad_metallicity(Z):
    with pytest.raises(ValueError):
        stars.ssp(Z)


def test_bad_natal_parameters():
    with pytest.raises(ValueError, match="t_dark"):
        stars.natal_fraction(1.0, t_dark=0.0)
    with pytest.raises(ValueError, match="obscured"):
        stars.natal_fraction(1.0, obscured=1.5)


# ------------------------------------------------------------------------ FUV field

TO_G0 = 1.0 / (4 * np.pi * KPC ** 2 * 1.6e-3)     # erg/s/kpc^2 -> Habing [L423]


def _g0_point(L, r):
    return L / (4 * np.pi * (r * KPC) ** 2) / 1.6e-3


@pytest.mark.parametrize("method", ["direct", "tree"])
def test_single_star_inverse_square(method):
    # beyond the softening length G0 = L / (4 pi r^2) / F_Habing exactly (round-off only)
    L = 3.7e38
    star = np.array([[0.3, -0.2, 0.05]])
    dirs = np.random.default_rng(5).normal(size=(50, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    r = np.geomspace(0.01, 30.0, 50)
    gas = star + r[:, None] * dirs
    g0 = stars.fuv_field(gas, star, [L], softening=0.01, method=method)
    np.testing.assert_allclose(g0, _g0_point(L, r), rtol=1e-10, atol=0)
    # units: the luminosity that gives G0 = 1 at 1 kpc
    one = stars.fuv_field([[1.0, 0, 0]], [[0.0, 0, 0]], [4 * np.pi * KPC ** 2 * 1.6e-3],
                          0.1, method=method)
    assert one[0] == pytest.approx(1.0, rel=1e-12)
    # absorption: times exp(-r / lambda)
    g0a = stars.fuv_field(gas, star, [L], softening=0.01, method=method, absorption_length=0.5)
    np.testing.assert_allclose(g0a, _g0_point(L, r) * np.exp(-r / 0.5), rtol=1e-10, atol=0)


def test_softened_inverse_square():
    H = 0.07
    K = stars.inverse_square_factor
    # exactly 1/r^2 from the softening length on
    r = H * np.array([1.0, 1.0 + 1e-15, 1.5, 10.0, 1e6])
    assert np.array_equal(K(r, H), 1.0 / (r * r))
    # finite at r = 0: the squared spline potential, (2.8 / H)^2; decreasing; continuous at H
    assert K(0.0, H) == pytest.approx((2.8 / H) ** 2, rel=1e-14)
    u = np.linspace(0.0, 1.0, 2001) * H
    assert (np.diff(K(u, H)) < 0).all()
    assert K(H * (1 - 1e-9), H) == pytest.approx(1 / H ** 2, rel=1e-8)
    # a star at a gas particle's position (stars are born there), both methods
    for method in ("direct", "tree"):
        g = stars.fuv_field([[0.0, 0, 0], [0.03, 0, 0]], [[0.0, 0, 0]], [1e39], H,
                            method=method)
        assert np.isfinite(g).all()
        assert g[0] == pytest.approx(1e39 * (2.8 / H) ** 2 * TO_G0, rel=1e-14)
        assert g[1] == pytest.approx(1e39 * float(K(0.03, H)) * TO_G0, rel=1e-14)


def test_softening_guard_sums_a_compact_cluster_directly():
    # a tight cluster (radius 0.01) seen from 0.5 kpc has l/d ~ 0.04 < theta, but its stars
    # are inside their softening (1 kpc): the tree must sum them one by one, as direct
    rng = np.random.default_rng(11)
    s = rng.normal(scale=0.01, size=(300, 3))
    L = rng.uniform(1e36, 1e38, 300)
    gas = np.array([[0.5, 0.0, 0.0], [0.0, 0.3, 0.4], [2.0, 0.0, 0.0]])
    a = stars.fuv_field(gas, s, L, 1.0, theta=0.9)
    b = stars.fuv_field(gas, s, L, 1.0, method="direct")
    np.testing.assert_allclose(a[:2], b[:2], rtol=1e-12)
    assert abs(a[2] / b[2] - 1) < 1e-3          # 2 kpc: beyond the softening, a monopole


def _disk(rng, n, rd=1.0, hz=0.1):
    # exponential disk: surface density exp(-R/rd) (R ~ Gamma(2, rd)), exp(-|z|/hz)
    R = rng.gamma(2.0, rd, n)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    return np.c_[R * np.cos(phi), R * np.sin(phi), rng.laplace(0.0, hz, n)]


@pytest.fixture(scope="module")
def disk_field():
    rng = np.random.default_rng(1)
    s, g = _disk(rng, 2000), _disk(rng, 20000)
    L = 1e4 * stars.ssp(0.004).fuv(rng.uniform(0.0, 100.0, s.shape[0]))
    ref = stars.fuv_field(g, s, L, 0.05, method="direct")
    return s, g, L, ref


def test_tree_against_direct(disk_field):
    s, g, L, ref = disk_field
    err = {}
    for theta in (0.5, 0.7):
        g0, cnt = stars.fuv_field(g, s, L, 0.05, theta=theta, return_interactions=True)
        e = np.abs(g0 / ref - 1)
        err[theta] = (np.median(e), np.percentile(e, 99))
        # the walk does not open everything: ~280 (0.5) / ~165 (0.7) terms against 2000
        assert cnt.sum(axis=1).mean() < 0.2 * s.shape[0]
    # measured (seeds 1, 2, 3, 42): median 6.1-6.5e-3 / p99 1.74-1.80e-2 at theta 0.5,
    # 1.57-1.66e-2 / 3.6-3.9e-2 at 0.7; bounds 1.5x the largest
    assert err[0.5][0] < 1.0e-2 and err[0.5][1] < 2.7e-2
    assert err[0.7][0] < 2.5e-2 and err[0.7][1] < 6.0e-2
    # monopole error is second order in l/d ~ theta: (0.7/0.5)^2 = 1.96, measured 2.5 (median)
    # and 2.2 (p99); a walk that opened everything would have no error at either theta
    assert err[0.7][0] > 1.5 * err[0.5][0] and err[0.7][1] > 1.5 * err[0.5][1]


def test_thread_count_independence(disk_field):
    s, g, L, ref = disk_field
    for method in ("tree", "direct"):
        kw = dict(method=method, absorption_length=2.0)
        one = stars.fuv_field(g[:5000], s, L, 0.05, n_threads=1, **kw)
        for t in (2, 3):
            assert np.array_equal(one, stars.fuv_field(g[:5000], s, L, 0.05, n_threads=t, **kw))
    # and independent of which other gas particles are asked for
    tree = stars.fuv_field(g, s, L, 0.05)
    assert np.array_equal(tree[::7], stars.fuv_field(g[::7], s, L, 0.05))
    assert np.array_equal(ref[::7], stars.fuv_field(g[::7], s, L, 0.05, method="direct"))


def test_no_stars_or_no_gas():
    assert np.array_equal(stars.fuv_field(np.zeros((3, 3)), np.zeros((0, 3)), [], 0.1),
                          np.zeros(3))
    assert stars.fuv_field(np.zeros((0, 3)), np.zeros((2, 3)), [1.0, 2.0], 0.1).shape == (0,)
    assert np.array_equal(stars.fuv_field(np.ones((2, 3)), np.zeros((2, 3)), 0.0, 0.1),
                          np.zeros(2))


GAS = np.zeros((4, 3))
STARS = np.ones((3, 3))


@pytest.mark.parametrize("kwargs, match", [
    (dict(gas_pos=np.zeros((4, 2))), "gas_pos must have shape"),
    (dict(gas_pos=np.array([[0, 0, np.nan]] * 4)), r"gas_pos of gas particles \[0, 1, 2, 3\]"),
    (dict(star_pos=np.array([[1, 1, 1], [np.inf, 0, 0], [1, 1, 1]])), r"star_pos of stars \[1\]"),
    (dict(star_lum=[1.0, 2.0]), r"star_lum must be a scalar or have shape \(3,\)"),
    (dict(star_lum=[1.0, -2.0, 3.0]), r"star_lum of stars \[1\] are not >= 0"),
    (dict(star_lum=[1.0, np.nan, 3.0]), "NaN"),
    (dict(softening=0.0), r"softening must be finite and > 0 \[kpc\]; got 0.0"),
    (dict(softening=[0.1, 0.0, 0.1]), r"softening of stars \[1\] are not > 0"),
    (dict(softening=[0.1, 0.1]), "softening must be a scalar or have shape"),
    (dict(theta=0.0), "theta must be finite and > 0"),
    (dict(method="fmm"), "method must be 'tree' or 'direct'"),
    (dict(absorption_length=-1.0), "absorption_length must be finite and > 0 .* pass None"),
    (dict(leaf_size=0), "leaf_size"),
])
def test_fuv_bad_input(kwargs, match):
    args = dict(gas_pos=GAS, star_pos=STARS, star_lum=[1e38] * 3, softening=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match) as err:
        stars.fuv_field(**args)
    assert "\n" not in str(err.value)


def test_supernova_energy_budget():
    """galaxy-model.md 4.1 [D]: eps n_sn E_sn = 9e47 erg per Msun formed, L_mech = 9.51e33
    erg/s/Msun without eps (4.78 erg/g/s, the seed's "5" [L862]); released at a constant
    rate over 30 Myr (after the lag), the same total whatever the steps."""
    from hydro.stars import feedback as FB
    assert FB.released(1.0, 100.0) == pytest.approx(9e47, rel=1e-12)
    assert FB.mechanical_luminosity(eps_sn=1.0) == pytest.approx(9.51e33, rel=1e-3)
    assert FB.mechanical_luminosity(eps_sn=1.0) / 1.98841e33 == pytest.approx(4.78, rel=1e-3)
    assert FB.released(2.0, 15.0) == pytest.approx(9e47, rel=1e-12)          # half of 2 Msun
    assert FB.released(1.0, [-1.0, 0.0]).tolist() == [0.0, 0.0]
    # the ch. 5 lag: nothing before 3 Myr, everything by 30 Myr, linear between
    assert FB.released(1.0, 3.0, t_lag=3.0) == 0.0
    assert FB.released(1.0, 16.5, t_lag=3.0) == pytest.approx(4.5e47, rel=1e-12)
    ages = np.sort(np.random.default_rng(0).uniform(0, 40, 57))
    steps = FB.released_between(1.0, np.r_[0.0, ages[:-1]], ages, t_lag=3.0).sum()
    assert steps == pytest.approx(FB.released(1.0, ages[-1], t_lag=3.0), rel=1e-13)
    with pytest.raises(ValueError, match="lag"):
        FB.released(1.0, 1.0, t_lag=30.0)


def test_refreshed_star_tree_against_direct(disk_field):
    """A StarTree refreshed after the stars moved and aged (hydro.effects.uv_field keeps it
    between substeps) is as accurate as a new tree at the new positions and luminosities."""
    s, g, L, _ = disk_field
    rng = np.random.default_rng(5)
    tree = stars.StarTree(s, L, 0.05)
    # a drift of 0.2 (rotation of the disk by 0.2 rad and random steps of 0.02 kpc rms) and
    # 1 Myr of ageing
    c, sn = np.cos(0.2), np.sin(0.2)
    s2 = s @ np.array([[c, sn, 0], [-sn, c, 0], [0, 0, 1]]) + rng.normal(0, 0.02, s.shape)
    L2 = L * rng.uniform(0.5, 1.5, L.size)
    ref = stars.fuv_field(g, s2, L2, 0.05, method="direct")
    new = np.abs(stars.fuv_field(g, s2, L2, 0.05) / ref - 1)
    ref_t = tree.refresh(s2, L2)
    assert ref_t.tree.refreshes == 1
    e = np.abs(ref_t.field(g) / ref - 1)
    # measured (disk seeds 1-3): new tree median 6.2-6.6e-3 / p99 1.8-1.9e-2 at 272-279
    # terms, refreshed 5.3-5.7e-3 / 1.4-1.5e-2 at 292-307 (its cells, grown by the drift,
    # open more); the bounds of test_tree_against_direct
    assert np.median(e) < 1.0e-2 and np.percentile(e, 99) < 2.7e-2
    assert np.median(e) < 1.3 * np.median(new)
    # a refresh that kept the old luminosities (off by factors 0.5-1.5): median 3.2-3.5e-2
    stale = np.abs(stars.StarTree(s, L, 0.05).refresh(s2, L).field(g) / ref - 1)
    assert np.median(stale) > 3 * np.median(e)
    with pytest.raises(ValueError, match="refresh needs the tree's 2000 stars; got 3"):
        tree.refresh(s2[:3], L2[:3])
