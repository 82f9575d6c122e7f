import warnings

import numpy as np
import pytest
from sklearn.mixture import GaussianMixture

from fgm_drake import ConvergenceWarning, FuzzyGaussianMixture
from fgm_drake.mixture import single_gaussian, split_widest


def _blobs(seed=0, separation=1.0):
    rng = np.random.default_rng(seed)
    return np.vstack(
        [
            rng.normal([100, 200], [10, 3], (300, 2)),
            rng.normal([100 + 50 * separation, 180], [4, 12], (300, 2)),
            rng.normal([100 + 30 * separation, 200 + 40 * separation], [6, 6], (200, 2)),
        ]
    )


W0 = np.array([0.3, 0.3, 0.4])
M0 = np.array([[90.0, 190.0], [160.0, 170.0], [120.0, 250.0]])
C0 = np.array([np.eye(2) * 50.0] * 3)


@pytest.mark.parametrize("separation", [1.0, 0.4])
def test_em_matches_scikit_learn_from_the_same_start(separation):
    X = _blobs(separation=separation)
    reference = GaussianMixture(
        3, tol=1e-8, reg_covar=1e-3, max_iter=2000, weights_init=W0, means_init=M0,
        precisions_init=np.linalg.inv(C0),
    ).fit(X)
    ours = FuzzyGaussianMixture(
        3, method="em", tol=1e-8, reg_covar=1e-3, max_iter=2000, weights_init=W0,
        means_init=M0, covariances_init=C0,
    ).fit(X)
    assert ours.converged_ and reference.converged_
    assert ours.n_iter_ == reference.n_iter_
    np.testing.assert_allclose(ours.means_, reference.means_, rtol=0, atol=1e-8)
    np.testing.assert_allclose(ours.covariances_, reference.covariances_, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(ours.weights_, reference.weights_, rtol=0, atol=1e-10)
    assert ours.lower_bound_ == pytest.approx(reference.lower_bound_, abs=1e-10)
    assert ours.score(X) == pytest.approx(reference.score(X), abs=1e-10)
    np.testing.assert_allclose(ours.predict_proba(X), reference.predict_proba(X), atol=1e-8)
    np.testing.assert_array_equal(ours.predict(X), reference.predict(X))


def _fuzzy_to_em_gaps(separation, ms):
    X = _blobs(separation=separation)
    start = {"weights_init": W0, "means_init": M0, "covariances_init": C0}
    em = FuzzyGaussianMixture(3, method="em", tol=1e-10, max_iter=5000, **start).fit(X)
    return [
        np.abs(
            FuzzyGaussianMixture(3, method="fuzzy", fuzziness=m, tol=1e-10, max_iter=5000,
                                 **start).fit(X).means_
            - em.means_
        ).max()
        for m in ms
    ]


def test_fuzzy_em_approaches_em_as_m_goes_to_one_on_separated_components():
    # As m -> 1 the fuzzy memberships harden (u = softmax(log(w p) / (m - 1)));
    # where the components are apart EM's posteriors are nearly hard too, so
    # the two fits meet.
    gaps = _fuzzy_to_em_gaps(1.0, (3.0, 2.0, 1.5, 1.1, 1.01))
    assert all(later <= earlier * 1.001 for earlier, later in zip(gaps, gaps[1:], strict=False))
    assert gaps[-1] < 1e-3 < 1e-2 < gaps[0]


def test_fuzzy_em_at_m_near_one_is_hard_clustering_not_em_on_overlapping_components():
    # The limit is classification EM: on overlapping components it stays
    # apart from EM, which is why m is chosen by measurement.
    (gap,) = _fuzzy_to_em_gaps(0.6, (1.01,))
    assert gap > 0.05


@pytest.mark.parametrize("method", ["em", "fuzzy"])
@pytest.mark.parametrize("k", [1, 2, 3, 5])
def test_weights_sum_to_one_and_covariances_are_positive_definite(method, k):
    X = _blobs(seed=k, separation=0.5)
    model = FuzzyGaussianMixture(k, method=method, random_state=1).fit(X)
    assert model.weights_.sum() == pytest.approx(1.0, abs=1e-12)
    assert (model.weights_ > 0).all()
    assert (np.linalg.eigvalsh(model.covariances_) > 0).all()
    assert model.means_.shape == (k, 2) and model.covariances_.shape == (k, 2, 2)


def test_one_component_is_the_closed_form_of_eq_19_20():
    X = _blobs()
    model = FuzzyGaussianMixture(1, reg_covar=0.0).fit(X)
    assert model.n_iter_ == 0 and model.converged_
    np.testing.assert_allclose(model.means_[0], X.mean(axis=0))
    np.testing.assert_allclose(model.covariances_[0], np.cov(X.T, bias=True))
    mean, covariance = single_gaussian(X)
    np.testing.assert_allclose(covariance, np.cov(X.T, bias=True))


def test_fits_are_deterministic_for_a_seed():
    X = _blobs(separation=0.5)
    a = FuzzyGaussianMixture(3, random_state=7).fit(X)
    b = FuzzyGaussianMixture(3, random_state=7).fit(X)
    np.testing.assert_array_equal(a.means_, b.means_)


def test_fuzzy_memberships_do_not_overflow_far_from_the_data():
    # Points 1e4 px apart: 1 / p overflows, log-space memberships do not.
    rng = np.random.default_rng(2)
    X = np.vstack([rng.normal(0, 1, (100, 2)), rng.normal(1e4, 1, (100, 2))])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = FuzzyGaussianMixture(2, method="fuzzy", random_state=0).fit(X)
    assert np.isfinite(model.means_).all()
    assert sorted(np.round(model.means_[:, 0], -2)) == [0.0, 10000.0]


def test_split_widest_doubles_the_widest_component_along_its_major_axis():
    weights, means, covariances = split_widest(
        np.array([1.0]), np.array([[0.0, 0.0]]), np.array([[[100.0, 0.0], [0.0, 4.0]]])
    )
    assert weights.tolist() == [0.5, 0.5]
    np.testing.assert_allclose(sorted(means[:, 0]), [-10.0, 10.0])
    np.testing.assert_allclose(covariances[0], [[25.0, 0.0], [0.0, 4.0]])


def test_non_convergence_warns():
    X = _blobs(separation=0.3)
    with pytest.warns(ConvergenceWarning, match="did not converge"):
        model = FuzzyGaussianMixture(3, max_iter=1, tol=0.0, random_state=0).fit(X)
    assert not model.converged_ and model.n_iter_ == 1


@pytest.mark.parametrize(
    "kwargs, X, match",
    [
        ({"n_components": 0}, np.zeros((5, 2)), "n_components must be an integer >= 1"),
        ({"n_components": 3}, np.zeros((2, 2)), "2 points cannot fit 3 components"),
        ({"method": "kmeans"}, np.zeros((5, 2)), "method must be"),
        ({"fuzziness": 1.0, "n_components": 2}, np.ones((5, 2)), "fuzziness m must be > 1"),
        ({}, np.zeros((5, 3)), r"\(n, 2\)"),
        ({}, np.array([[0.0, np.nan]] * 3), "NaN"),
    ],
)
def test_bad_arguments_are_named(kwargs, X, match):
    with pytest.raises(ValueError, match=match):
        FuzzyGaussianMixture(**kwargs).fit(X)


def test_unfitted_model_says_so():
    with pytest.raises(RuntimeError, match="not fitted"):
        FuzzyGaussianMixture(2).predict(np.zeros((3, 2)))


@pytest.mark.parametrize("k", [2, 3, 5])
@pytest.mark.parametrize("integer", [True, False])
def test_kmeans_plus_plus_labels_equal_scipy_kmeans2(k, integer):
    # The planner's seeding replaces scipy's kmeans2(iter=1, minit="++"):
    # the same generator state must give the same labels.
    from scipy.cluster.vq import kmeans2

    from fgm_drake.mixture import _kmeans_plus_plus_labels

    data_rng = np.random.default_rng(k)
    X = data_rng.normal(0.0, 30.0, (500, 2)) + 300.0
    if integer:  # pixel coordinates, with exact distance ties
        X = np.rint(X)
    ours = _kmeans_plus_plus_labels(X, k, np.random.default_rng([7, k]))
    _, theirs = kmeans2(X, k, iter=1, minit="++", seed=np.random.default_rng([7, k]))
    np.testing.assert_array_equal(ours, theirs)


def test_log_density_equals_scipy_stats():
    from scipy.stats import multivariate_normal

    X = np.random.default_rng(3).normal(0.0, 20.0, (400, 2)) + [320.0, 240.0]
    model = FuzzyGaussianMixture(3, method="em", random_state=0).fit(X)
    expected = np.log(sum(
        w * multivariate_normal(m, c).pdf(X)
        for w, m, c in zip(model.weights_, model.means_, model.covariances_, strict=True)))
    np.testing.assert_allclose(model.score_samples(X), expected, rtol=1e-10)


def test_a_covariance_that_is_not_positive_definite_is_named():
    X = np.random.default_rng(0).normal(size=(50, 2))
    bad = np.array([[[1.0, 2.0], [2.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]])
    model = FuzzyGaussianMixture(2, weights_init=[0.5, 0.5], means_init=[[0, 0], [1, 1]],
                                 covariances_init=bad)
    with pytest.raises(ValueError, match="not positive definite.*increase reg_covar"):
        model.fit(X)
