"""dembench.measure.statistics against cases with known answers and naive references."""

import math

import numpy as np
import pytest

from dembench.measure import MeasureError
from dembench.measure import statistics as st


def ar1(rng, n, phi, sd=1.0):
    e = rng.normal(0.0, sd * math.sqrt(1 - phi ** 2), n)
    x = np.empty(n)
    x[0] = rng.normal(0.0, sd)
    for t in range(1, n):
        x[t] = phi * x[t - 1] + e[t]
    return x


@pytest.mark.parametrize("phi", [0.0, 0.6, 0.8])
def test_statistical_inefficiency_of_ar1_is_its_analytic_value(phi):
    # AR(1): C(t) = phi^t, so g = 1 + 2 sum phi^t = (1 + phi) / (1 - phi)
    x = ar1(np.random.default_rng(1), 40000, phi)
    g = st.statistical_inefficiency(x)
    assert g == pytest.approx((1 + phi) / (1 - phi), rel=0.12)
    # block averaging agrees with sd sqrt(g / N) once the blocks are long
    assert st.block_sem(x, 16) == pytest.approx(x.std() * math.sqrt(g / x.size), rel=0.4)


def test_steady_mean_error_covers_the_true_mean_and_the_naive_error_does_not():
    rng = np.random.default_rng(2)
    covered = naive = 0
    n_series = 200
    for _ in range(n_series):
        x = ar1(rng, 400, 0.7)            # true mean 0, g = 5.7
        sd = x.std(ddof=1)
        sem = sd * math.sqrt(st.statistical_inefficiency(x) / x.size)
        covered += abs(x.mean()) < 1.96 * sem
        naive += abs(x.mean()) < 1.96 * sd / math.sqrt(x.size)
    assert 0.88 <= covered / n_series <= 0.99
    assert naive / n_series < 0.80


def test_equilibration_point_of_a_transient_then_a_plateau_is_found():
    rng = np.random.default_rng(3)
    t = np.arange(500)
    t_eq = 120
    x = np.where(t < t_eq, 1.0 - t / t_eq, 0.0) + ar1(rng, t.size, 0.5, 0.05)
    eps = t * 1e-3
    s = st.steady_state(x, eps)
    # the last 12 frames of the ramp are within 2 sd of the noise: indistinguishable from the plateau
    assert t_eq - 15 <= s.start <= t_eq + 40
    assert s.start_strain == pytest.approx(eps[s.start])
    assert t_eq - 15 <= s.mser_start <= t_eq + 40
    assert s.steady and abs(s.mean) < 4 * s.sem
    m = st.steady_state(x, eps, method="mser")
    assert m.start == s.mser_start and m.method == "MSER-5"


def test_a_drifting_series_is_not_steady_and_trailing_nan_are_dropped():
    x = np.linspace(0.0, 1.0, 200) + ar1(np.random.default_rng(4), 200, 0.3, 0.01)
    s = st.steady_state(x)
    assert not s.steady
    y = np.concatenate([ar1(np.random.default_rng(5), 150, 0.3), np.full(20, np.nan)])
    s = st.steady_state(y, np.arange(170) * 1e-3)
    assert s.start + s.n == 150 and s.steady
    with pytest.raises(MeasureError, match="x"):
        st.steady_state(np.array([1.0, np.nan, 2.0] * 10))
    with pytest.raises(MeasureError, match="method"):
        st.steady_state(y, method="nope")


def test_mser_of_a_step_is_the_step():
    rng = np.random.default_rng(6)
    x = np.concatenate([np.full(50, 3.0), np.zeros(250)]) + rng.normal(0, 0.1, 300)
    assert st.mser(x) in (50, 55)


def test_tost_decides_equivalence_as_the_confidence_interval_does():
    rng = np.random.default_rng(7)
    same = st.tost(rng.normal(0.27, 0.003, 8), rng.normal(0.27, 0.003, 8), 0.01)
    assert same["equivalent"] and same["p"] < 0.05
    apart = st.tost(rng.normal(0.27, 0.003, 8), rng.normal(0.29, 0.003, 8), 0.01)
    assert not apart["equivalent"] and apart["p"] > 0.5
    # too few / too noisy to show equivalence is not a shown difference
    noisy = st.tost(rng.normal(0.27, 0.02, 3), rng.normal(0.27, 0.02, 3), 0.01)
    assert not noisy["equivalent"]
    # naive reference: TOST at alpha <=> the 1 - 2 alpha interval inside the margin
    for k in range(40):
        a, b = rng.normal(0.0, 0.01, 6), rng.normal(rng.uniform(-0.015, 0.015), 0.01, 6)
        for paired in (False, True):
            r = st.tost(a, b, 0.01, paired=paired)
            inside = -0.01 < r["ci"][0] and r["ci"][1] < 0.01
            assert r["equivalent"] == inside, (k, paired, r)


def test_tost_z_has_the_normal_p_value():
    z = 1.6448536269514722
    r = st.tost_z(0.27, 0.01 / z / math.sqrt(2), 0.27, 0.01 / z / math.sqrt(2), 0.01)
    assert r["p"] == pytest.approx(0.05, rel=1e-9)
    assert st.tost_z(0.0, 0.001, 0.02, 0.001, 0.01)["equivalent"] is False
    assert st.tost_z(0.0, 0.001, 0.001, 0.001, 0.01)["equivalent"] is True


def test_blocked_anova_matches_statsmodels_two_way_model():
    import pandas as pd
    import statsmodels.formula.api as smf
    from statsmodels.stats.anova import anova_lm

    rng = np.random.default_rng(8)
    y = rng.normal(0, 1, (3, 5)) + np.array([0.0, 0.5, 1.5])[:, None] + rng.normal(0, 2, 5)[None, :]
    res = st.factor_anova(y, blocked=True)
    df = pd.DataFrame({"y": y.ravel(), "g": np.repeat(np.arange(3), 5), "b": np.tile(np.arange(5), 3)})
    table = anova_lm(smf.ols("y ~ C(g) + C(b)", df).fit())
    assert res["F"] == pytest.approx(table.loc["C(g)", "F"], rel=1e-10)
    assert res["p"] == pytest.approx(table.loc["C(g)", "PR(>F)"], rel=1e-10)
    one = st.factor_anova(y)
    from scipy.stats import f_oneway
    assert one["p"] == pytest.approx(f_oneway(*y).pvalue, rel=1e-12)


def test_curves_split_where_built_to_split():
    rng = np.random.default_rng(9)
    eps = np.linspace(0, 0.2, 101)
    split = 0.06
    k0 = int(np.searchsorted(eps, split))
    common = -0.1 * eps
    sep = np.array([0.0, -0.01, -0.02])[:, None] * (eps >= split)[None, :]
    curves = common[None, None, :] + sep[:, None, :] + rng.normal(0, 5e-4, (3, 4, eps.size))
    res = st.split_strain(curves, eps, min_strain=eps[1])
    assert res["split_strain"] == pytest.approx(eps[k0])
    assert np.all(res["p"][k0:] < 1e-6)
    blocked = st.split_strain(curves + rng.normal(0, 0.01, (1, 4, 1)), eps, blocked=True, min_strain=eps[1])
    assert blocked["split_strain"] == pytest.approx(eps[k0])
    # no split: no persistent difference, whatever single frames do
    none = st.split_strain(common[None, None, :] + rng.normal(0, 5e-4, (3, 4, eps.size)), eps, min_strain=eps[1])
    assert np.isnan(none["split_strain"])
    # a member ended early: the split is judged up to the last frame every group has
    curves[0, :, 80:] = np.nan
    assert st.split_strain(curves, eps, min_strain=eps[1])["split_strain"] == pytest.approx(eps[k0])


def test_angles_and_dilation_rate():
    assert st.friction_angle(3.0) == pytest.approx(30.0)
    assert st.friction_angle(1.0) == pytest.approx(0.0)
    assert st.dilatancy_angle(0.0) == pytest.approx(0.0)
    assert st.dilatancy_angle(-2.0) == pytest.approx(30.0)          # sin psi = 2 / 4
    # plane strain with eps_3 = -3 eps_1: eps_v = -2 eps_1 -> sin psi = 2 / 4
    eps = np.linspace(0, 0.1, 51)
    rate = st.dilation_rate(-2.0 * eps, eps)
    assert np.allclose(rate, -2.0)
    bent = st.dilation_rate(np.where(eps < 0.05, 0.1 * eps, 0.005 - 0.5 * (eps - 0.05)), eps)
    assert np.nanmin(bent) == pytest.approx(-0.5, abs=1e-9)
    with pytest.raises(MeasureError, match="stress_ratio"):
        st.friction_angle(0.5)


def test_anova_without_scatter_is_exact():
    y = np.array([[1.0, 1.0], [2.0, 2.0]])
    assert st.factor_anova(y)["p"] == 0.0 and st.factor_anova(y, blocked=True)["p"] == 0.0
    same = np.ones((2, 3))
    assert np.isnan(st.factor_anova(same)["p"]) and np.isnan(st.factor_anova(same, blocked=True)["p"])
