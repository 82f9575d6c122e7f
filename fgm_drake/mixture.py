"""Gaussian mixtures of 2-D points by EM and by fuzzy EM (paper Sect. 4.2).

Normal EM (Eq. 9-12) weights every point by its posterior ``p(i | x_t)``.
Fuzzy EM (Eq. 13-18) weights it by ``u_it^m``, where the fuzzy membership
``u_it = (w_i p_it)^(1/(m-1)) / sum_j (w_j p_jt)^(1/(m-1))`` (Eq. 13-15) is a
softmax of ``log(w_i p_it) / (m - 1)``: it is computed in log space, never as
``1 / p``, which overflows. Eq. 16 normalises the mixture weights by the
total of ``u^m`` so that they sum to 1. With K = 1 the fit is the closed form
of Eq. 19-20.

Both methods share one loop and one stopping rule (the change of the mean
log-likelihood of the data under the mixture below ``tol``), so iteration
counts compare fairly. The loop is the one of scikit-learn's
``GaussianMixture`` (E-step, M-step, then the test on the likelihood of the
parameters the E-step used), so that normal EM matches it to rounding.

Points are 2-D (image pixels), which lets every 2 x 2 inverse and
determinant be written out in closed form, vectorised over components.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.cluster.vq import kmeans2

_LOG_2PI = math.log(2.0 * math.pi)
_EPS = 10.0 * np.finfo(float).eps


class ConvergenceWarning(UserWarning):
    """EM stopped at ``max_iter`` before the likelihood settled."""


def _check_points(X: object) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != 2:
        raise ValueError(f"points must be an (n, 2) array of pixel coordinates, got {X.shape}")
    if not np.isfinite(X).all():
        raise ValueError("points contain NaN or inf; drop invalid pixels first")
    return X


def _log_gaussian_prob(X: np.ndarray, means: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """``log N(x_t | mu_i, Sigma_i)`` for points (n, 2) and K components -> (K, n)."""
    a = covariances[:, 0, 0][:, None]
    b = covariances[:, 0, 1][:, None]
    c = covariances[:, 1, 1][:, None]
    det = a * c - b * b
    dx = X[None, :, 0] - means[:, 0][:, None]
    dy = X[None, :, 1] - means[:, 1][:, None]
    mahalanobis = (c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det
    return -_LOG_2PI - 0.5 * np.log(det) - 0.5 * mahalanobis


def _logsumexp_rows(values: np.ndarray) -> np.ndarray:
    """``log sum_i exp(values[i, t])`` over axis 0 of a (K, n) array -> (n,)."""
    top = values.max(axis=0)
    return top + np.log(np.exp(values - top).sum(axis=0))


def _weighted_moments(
    X: np.ndarray, point_weights: np.ndarray, reg_covar: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M-step moments: totals (K,), means (K, 2), covariances (K, 2, 2).

    ``point_weights`` (K, n) is the posterior (EM, Eq. 11-12) or ``u^m``
    (fuzzy EM, Eq. 17-18). ``10 eps`` on the totals keeps an empty component
    from dividing by zero.
    """
    totals = point_weights.sum(axis=1) + _EPS
    means = (point_weights @ X) / totals[:, None]
    covariances = np.empty((means.shape[0], 2, 2))
    dx = X[None, :, 0] - means[:, 0][:, None]
    dy = X[None, :, 1] - means[:, 1][:, None]
    wdx = point_weights * dx
    covariances[:, 0, 0] = (wdx * dx).sum(axis=1) / totals + reg_covar
    covariances[:, 0, 1] = covariances[:, 1, 0] = (wdx * dy).sum(axis=1) / totals
    covariances[:, 1, 1] = (point_weights * dy * dy).sum(axis=1) / totals + reg_covar
    return totals, means, covariances


def single_gaussian(X: np.ndarray, reg_covar: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 19-20: mean (2,) and maximum-likelihood covariance (2, 2) of points (n, 2)."""
    X = _check_points(X)
    mean = X.mean(axis=0)
    diff = X - mean
    covariance = diff.T @ diff / X.shape[0] + reg_covar * np.eye(2)
    return mean, covariance


def _kmeans_plus_plus_labels(X: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Hard labels (n,) from seeded k-means++ centres and one Lloyd step."""
    with warnings.catch_warnings():
        # An empty cluster is handled by the 10 eps on the totals.
        warnings.simplefilter("ignore")
        _, labels = kmeans2(X, k, iter=1, minit="++", seed=rng, check_finite=False)
    return labels


def split_widest(
    weights: np.ndarray, means: np.ndarray, covariances: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K - 1 components -> K: the one with the longest major axis splits in two.

    The halves sit one standard deviation either side of its mean along the
    major axis, with that axis' variance quartered, each with half its weight.
    """
    eigenvalues, eigenvectors = np.linalg.eigh(covariances)
    widest = int(np.argmax(eigenvalues[:, 1]))
    sigma_major = math.sqrt(eigenvalues[widest, 1])
    major = eigenvectors[widest, :, 1]
    offset = sigma_major * major
    shrunk = covariances[widest] - 0.75 * eigenvalues[widest, 1] * np.outer(major, major)
    new_means = np.vstack([means, means[widest] + offset])
    new_means[widest] = means[widest] - offset
    new_covariances = np.concatenate([covariances, shrunk[None]], axis=0)
    new_covariances[widest] = shrunk
    new_weights = np.append(weights, weights[widest] / 2.0)
    new_weights[widest] /= 2.0
    return new_weights, new_means, new_covariances


class FuzzyGaussianMixture:
    """A 2-D Gaussian mixture fitted by fuzzy EM or normal EM.

    In the style of scikit-learn's ``GaussianMixture``: ``__init__`` stores
    the hyper-parameters, ``fit`` returns ``self``, fitted state ends in
    ``_``.

    Parameters
    ----------
    n_components : K >= 1. K = 1 is fitted in closed form (Eq. 19-20).
    method : "fuzzy" (Eq. 13-18) or "em" (Eq. 9-12).
    fuzziness : m > 1, the degree of fuzziness of fuzzy EM.
    tol : stop when the mean log-likelihood changes by less than this.
    max_iter : most iterations; a ``ConvergenceWarning`` when reached.
    reg_covar : added to the covariance diagonals [px^2].
    random_state : seed (int) or ``numpy.random.Generator`` of the k-means++
        initialisation.
    weights_init, means_init, covariances_init : optional initial
        parameters, (K,), (K, 2), (K, 2, 2); all three or none. Without them
        the fit starts from k-means++ labels.

    Attributes
    ----------
    weights_ : (K,) mixture weights, summing to 1.
    means_ : (K, 2) means [px].
    covariances_ : (K, 2, 2) covariances [px^2].
    n_iter_ : iterations run (0 for K = 1).
    converged_ : whether the stopping rule was met.
    lower_bound_ : mean log-likelihood of the data at the last E-step.
    """

    def __init__(
        self,
        n_components: int = 1,
        *,
        method: str = "fuzzy",
        fuzziness: float = 1.2,
        tol: float = 1e-3,
        max_iter: int = 100,
        reg_covar: float = 1e-3,
        random_state: int | np.random.Generator | None = None,
        weights_init: np.ndarray | None = None,
        means_init: np.ndarray | None = None,
        covariances_init: np.ndarray | None = None,
    ) -> None:
        self.n_components = n_components
        self.method = method
        self.fuzziness = fuzziness
        self.tol = tol
        self.max_iter = max_iter
        self.reg_covar = reg_covar
        self.random_state = random_state
        self.weights_init = weights_init
        self.means_init = means_init
        self.covariances_init = covariances_init

    def _check_parameters(self, n_points: int) -> None:
        k = self.n_components
        if not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"n_components must be an integer >= 1, got {k!r}")
        if n_points < k:
            raise ValueError(
                f"{n_points} points cannot fit {k} components; decrease n_components "
                "or give more points"
            )
        if self.method not in ("fuzzy", "em"):
            raise ValueError(f"method must be 'fuzzy' or 'em', got {self.method!r}")
        if self.method == "fuzzy" and not self.fuzziness > 1.0:
            raise ValueError(f"fuzziness m must be > 1, got {self.fuzziness!r}")
        if self.max_iter < 1:
            raise ValueError(f"max_iter must be >= 1, got {self.max_iter!r}")
        if self.reg_covar < 0:
            raise ValueError(f"reg_covar must be >= 0, got {self.reg_covar!r}")
        initial = (self.weights_init, self.means_init, self.covariances_init)
        given = [x is not None for x in initial]
        if any(given) and not all(given):
            raise ValueError("give all of weights_init, means_init, covariances_init or none")

    def _initial_parameters(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = self.n_components
        if self.means_init is not None:
            weights = np.asarray(self.weights_init, dtype=float).reshape(k)
            means = np.asarray(self.means_init, dtype=float).reshape(k, 2)
            covariances = np.asarray(self.covariances_init, dtype=float).reshape(k, 2, 2)
            return weights / weights.sum(), means, covariances
        rng = np.random.default_rng(self.random_state)
        labels = _kmeans_plus_plus_labels(X, k, rng)
        responsibilities = np.zeros((k, X.shape[0]))
        responsibilities[labels, np.arange(X.shape[0])] = 1.0
        totals, means, covariances = _weighted_moments(X, responsibilities, self.reg_covar)
        return totals / X.shape[0], means, covariances

    def _e_step(
        self, X: np.ndarray, weights: np.ndarray, means: np.ndarray, covariances: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Mean log-likelihood and the M-step's point weights (K, n)."""
        weighted_log_prob = _log_gaussian_prob(X, means, covariances) + np.log(weights)[:, None]
        log_likelihood = _logsumexp_rows(weighted_log_prob)
        if self.method == "em":
            point_weights = np.exp(weighted_log_prob - log_likelihood)
        else:
            scaled = weighted_log_prob / (self.fuzziness - 1.0)
            log_membership = scaled - _logsumexp_rows(scaled)
            point_weights = np.exp(self.fuzziness * log_membership)
        return float(log_likelihood.mean()), point_weights

    def fit(self, X: np.ndarray) -> FuzzyGaussianMixture:
        """Fits the mixture to points ``X`` (n, 2) [px]; returns ``self``."""
        X = _check_points(X)
        self._check_parameters(X.shape[0])
        if self.n_components == 1 and self.means_init is None:
            mean, covariance = single_gaussian(X, self.reg_covar)
            self.weights_ = np.ones(1)
            self.means_ = mean[None]
            self.covariances_ = covariance[None]
            self.n_iter_ = 0
            self.converged_ = True
            self.lower_bound_ = self.score(X)
            return self

        # Work about the data's centre: the moments lose no digits to
        # pixel coordinates in the hundreds.
        centre = X.mean(axis=0)
        Xc = X - centre
        weights, means, covariances = self._initial_parameters(X)
        means = means - centre
        lower_bound = -np.inf
        self.converged_ = False
        n_iter = 0
        while n_iter < self.max_iter:
            n_iter += 1
            previous = lower_bound
            lower_bound, point_weights = self._e_step(Xc, weights, means, covariances)
            totals, means, covariances = _weighted_moments(Xc, point_weights, self.reg_covar)
            # Eq. 10 divides by n; Eq. 16 by the total of u^m. Both sum to 1.
            weights = totals / totals.sum()
            if abs(lower_bound - previous) < self.tol:
                self.converged_ = True
                break
        if not self.converged_:
            warnings.warn(
                f"{self.method} EM with K={self.n_components} did not converge in "
                f"{self.max_iter} iterations; increase max_iter or tol",
                ConvergenceWarning,
                stacklevel=2,
            )
        self.weights_ = weights
        self.means_ = means + centre
        self.covariances_ = covariances
        self.n_iter_ = n_iter
        self.lower_bound_ = lower_bound
        return self

    def _require_fitted(self) -> None:
        if not hasattr(self, "means_"):
            raise RuntimeError("this FuzzyGaussianMixture is not fitted yet; call fit(X) first")

    def _weighted_log_prob(self, X: np.ndarray) -> np.ndarray:
        self._require_fitted()
        X = _check_points(X)
        return (
            _log_gaussian_prob(X, self.means_, self.covariances_)
            + np.log(self.weights_)[:, None]
        )

    def score_samples(self, X: np.ndarray) -> np.ndarray:
        """Log density ``log p(x_t | Theta)`` (Eq. 5) of each point, (n,)."""
        return _logsumexp_rows(self._weighted_log_prob(X))

    def score(self, X: np.ndarray) -> float:
        """Mean log-likelihood of points ``X`` (n, 2) under the mixture."""
        return float(self.score_samples(X).mean())

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """Posterior ``p(i | x_t)`` of each point, (n, K)."""
        weighted = self._weighted_log_prob(X)
        return np.exp(weighted - _logsumexp_rows(weighted)).T

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Most likely component of each point, (n,) integers."""
        return np.argmax(self._weighted_log_prob(X), axis=0)
