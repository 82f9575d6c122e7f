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

Numerics follow scikit-learn's mixture module: a log-space E-step
(weighted log-probabilities minus their logsumexp), each covariance through
its Cholesky factor (the Mahalanobis distance by forward substitution, the
log-determinant from the factor's diagonal), never an explicit inverse
covariance; ``reg_covar`` on the diagonals and ``10 eps`` on the totals.
Points are 2-D (image pixels), so the 2 x 2 factors are written out in
closed form, vectorised over components. An iteration is a handful of array
operations: the substitution for all components is one (2K, 3) x (3, n)
product on homogeneous points, and the M-step's moments one (K, n) x (n, 6)
product with the points' monomials (1, x, y, x^2, xy, y^2), on points
centred about their mean so that the raw moments lose no digits.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from fgm_drake import kernels

_LOG_2PI = math.log(2.0 * math.pi)
_EPS = 10.0 * np.finfo(float).eps
_NOT_POSITIVE_DEFINITE = (
    "fitting the mixture failed: a component's covariance is not positive definite (it "
    "collapsed onto too few points); decrease n_components, increase reg_covar, or give "
    "more points"
)


class ConvergenceWarning(UserWarning):
    """EM stopped at ``max_iter`` before the likelihood settled."""


def _check_points(X: object) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != 2:
        raise ValueError(f"points must be an (n, 2) array of pixel coordinates, got {X.shape}")
    if not np.isfinite(X).all():
        raise ValueError("points contain NaN or inf; drop invalid pixels first")
    return X


def _cholesky_factors(covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower Cholesky factors ``L = [[l11, 0], [l21, l22]]`` of (K, 2, 2)
    covariances, as three (K,) arrays; ValueError when one is not positive
    definite."""
    a, b, c = covariances[:, 0, 0], covariances[:, 1, 0], covariances[:, 1, 1]
    l11 = np.sqrt(np.maximum(a, 0.0))
    l21 = b / np.where(l11 > 0, l11, 1.0)
    schur = c - l21 * l21
    l22 = np.sqrt(np.maximum(schur, 0.0))
    # NaN fails these tests too.
    if not ((a > 0).all() and (schur > 0).all()):
        raise ValueError(_NOT_POSITIVE_DEFINITE)
    return l11, l21, l22


def _log_gaussian_prob(X: np.ndarray, means: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """``log N(x_t | mu_i, Sigma_i)`` for points (n, 2) and K components -> (K, n).

    ``L y = x - mu`` is solved by forward substitution; the Mahalanobis
    distance is ``|y|^2`` and ``log det Sigma = 2 log(l11 l22)``.
    """
    l11, l21, l22 = _cholesky_factors(covariances)
    y1 = (X[None, :, 0] - means[:, 0, None]) / l11[:, None]
    y2 = (X[None, :, 1] - means[:, 1, None] - l21[:, None] * y1) / l22[:, None]
    return (-_LOG_2PI - np.log(l11 * l22))[:, None] - 0.5 * (y1 * y1 + y2 * y2)


def _component_terms(
    weights: list[float], means: list[list[float]], covariances: list[list[list[float]]]
) -> tuple[np.ndarray, np.ndarray]:
    """What the E-step needs of K components, in plain floats (K is small,
    so Python arithmetic beats many tiny array operations):

    - maps (2K, 3): rows ``2i``, ``2i + 1`` take homogeneous points
      ``[x, y, 1]`` to ``y = L_i^-1 (x - mu_i)``, the forward substitution
      ``y1 = (x - mu_x) / l11``, ``y2 = (y - mu_y - l21 y1) / l22`` written
      out as coefficients of the Cholesky factor ``L_i``;
    - constants (K,): ``log w_i - log 2 pi - log(l11 l22)``, where
      ``l11 l22 = sqrt(det Sigma_i)``.

    Raises ValueError when a covariance is not positive definite.
    """
    # One flat list, one array: the maps' 6 K numbers, then the K constants.
    terms: list[float] = []
    constants = []
    for weight, (mx, my), ((a, b), (_, c)) in zip(weights, means, covariances, strict=True):
        l11 = math.sqrt(a) if a > 0 else math.nan
        l21 = b / l11
        schur = c - l21 * l21
        if not schur > 0:  # NaN fails too
            raise ValueError(_NOT_POSITIVE_DEFINITE)
        l22 = math.sqrt(schur)
        inv11, inv22 = 1.0 / l11, 1.0 / l22
        cross = -l21 * inv11 * inv22
        terms += (inv11, 0.0, -mx * inv11, cross, inv22, -my * inv22 - mx * cross)
        constants.append(math.log(weight / (l11 * l22)) - _LOG_2PI if weight > 0 else -math.inf)
    k = len(constants)
    terms += constants
    flat = np.array(terms)
    return flat[:6 * k].reshape(2 * k, 3), flat[6 * k:]


def _e_step(points_h: np.ndarray, maps: np.ndarray, constants: np.ndarray, method: str,
            fuzziness: float) -> tuple[float, np.ndarray]:
    """Mean log-likelihood of homogeneous points ``points_h`` (3, n) and the
    M-step's point weights (K, n), from :func:`_component_terms`.

    The weighted log-probabilities are ``constants - |y|^2 / 2``, all
    components' ``y`` from one (2K, 3) x (3, n) product. EM's weights are
    the posteriors ``exp(wlp - logsumexp(wlp))``; fuzzy EM's are ``u^m``
    with ``log u = s - logsumexp(s)``, ``s = wlp / (m - 1)``. Both shift by
    the per-point maximum first (the maximum of ``s`` is that of ``wlp``
    over ``m - 1``, i.e. 0 after the shift), so no exp overflows.
    """
    whitened = maps @ points_h  # (2K, n)
    whitened *= whitened
    squared = whitened.reshape(constants.shape[0], 2, -1)
    weighted_log_prob = squared[:, 0] + squared[:, 1]
    weighted_log_prob *= -0.5
    weighted_log_prob += constants[:, None]
    if constants.shape[0] == 2:
        top = np.maximum(weighted_log_prob[0], weighted_log_prob[1])
        weighted_log_prob -= top  # each column's maximum is now 0
        return _e_step_two(weighted_log_prob, top, method, fuzziness)
    top = _column_reduce(np.maximum, weighted_log_prob)
    weighted_log_prob -= top
    exp_shifted = np.exp(weighted_log_prob)
    total = _column_reduce(np.add, exp_shifted)
    log_likelihood = np.log(total)
    log_likelihood += top
    if method == "em":
        exp_shifted /= total
        point_weights = exp_shifted
    else:
        weighted_log_prob *= 1.0 / (fuzziness - 1.0)
        log_total = _column_reduce(np.add, np.exp(weighted_log_prob))
        np.log(log_total, out=log_total)
        weighted_log_prob -= log_total
        weighted_log_prob *= fuzziness
        point_weights = np.exp(weighted_log_prob, out=weighted_log_prob)
    return float(log_likelihood.sum()) / log_likelihood.shape[0], point_weights


def _e_step_two(shifted: np.ndarray, top: np.ndarray, method: str, fuzziness: float
                ) -> tuple[float, np.ndarray]:
    """:func:`_e_step`'s rest for K = 2, from the weighted log-probabilities
    (2, n) shifted by their column maxima ``top`` (n,), with half the
    exponentials: in each column one entry is the maximum, exactly 0 after
    the shift (exp 1), the other is the column's minimum, so each column
    sum is ``exp(minimum) + 1`` (the same numbers, in either order)."""
    other = np.minimum(shifted[0], shifted[1])
    exp_other = np.exp(other)
    total = exp_other + 1.0
    log_likelihood = np.log(total)
    log_likelihood += top
    if method == "em":
        point_weights = np.where(shifted == 0.0, 1.0, exp_other)
        point_weights /= total
    else:
        scale = 1.0 / (fuzziness - 1.0)
        shifted *= scale
        other *= scale
        log_total = np.exp(other, out=other)
        log_total += 1.0
        np.log(log_total, out=log_total)
        shifted -= log_total
        shifted *= fuzziness
        point_weights = np.exp(shifted, out=shifted)
    return float(log_likelihood.sum()) / log_likelihood.shape[0], point_weights


def _column_reduce(op: np.ufunc, values: np.ndarray) -> np.ndarray:
    """``op.reduce(values, axis=0)`` of a (K, n) array -> (n,), row after row
    as numpy reduces over a non-contiguous axis (the same numbers), without
    the reduction's overhead for the few rows of a mixture."""
    out = op(values[0], values[1]) if values.shape[0] > 1 else values[0].copy()
    for row in values[2:]:
        op(out, row, out=out)
    return out


def _m_step(sums: np.ndarray, reg_covar: float
            ) -> tuple[list[float], list[list[float]], list[list[list[float]]]]:
    """Totals (K), means (K x 2) and covariances (K x 2 x 2), as floats, from
    the point weights' sums (K, 6) of the monomials (:func:`_monomials`):
    ``mu = S_x / S_1``, ``Sigma = S_xx / S_1 - mu mu^T + reg_covar I`` (Eq.
    11-12 and 17-18). ``10 eps`` on the totals keeps an empty component
    from dividing by zero."""
    totals, means, covariances = [], [], []
    for s1, sx, sy, sxx, sxy, syy in sums.tolist():
        total = s1 + _EPS
        mx, my = sx / total, sy / total
        cxy = sxy / total - mx * my
        totals.append(total)
        means.append([mx, my])
        covariances.append([[sxx / total - mx * mx + reg_covar, cxy],
                            [cxy, syy / total - my * my + reg_covar]])
    return totals, means, covariances


def _normalised(totals: list[float]) -> list[float]:
    """Mixture weights: totals over their sum, summed in order as numpy does."""
    grand = 0.0
    for total in totals:
        grand += total
    return [total / grand for total in totals]


def _logsumexp_rows(values: np.ndarray) -> np.ndarray:
    """``log sum_i exp(values[i, t])`` over axis 0 of a (K, n) array -> (n,)."""
    top = values.max(axis=0)
    return top + np.log(np.exp(values - top).sum(axis=0))


def _monomials(X: np.ndarray) -> np.ndarray:
    """(n, 6) columns ``1, x, y, x^2, xy, y^2`` of points (n, 2)."""
    features = np.empty((X.shape[0], 6))
    features[:, 0] = 1.0
    features[:, 1:3] = X
    features[:, 3] = X[:, 0] * X[:, 0]
    features[:, 4] = X[:, 0] * X[:, 1]
    features[:, 5] = X[:, 1] * X[:, 1]
    return features


def single_gaussian(X: np.ndarray, reg_covar: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 19-20: mean (2,) and maximum-likelihood covariance (2, 2) of points (n, 2)."""
    return _single_gaussian(_check_points(X), reg_covar)


def _single_gaussian(X: np.ndarray, reg_covar: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`single_gaussian` of points already checked (finite float (n, 2))."""
    compiled = kernels.compiled()
    if compiled is not None:
        return compiled.single_gaussian(np.ascontiguousarray(X), float(reg_covar))
    mean = X.mean(axis=0)
    diff = X - mean
    covariance = diff.T @ diff / X.shape[0] + reg_covar * np.eye(2)
    return mean, covariance


def _kmeans_plus_plus_labels(X: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Hard labels (n,): each point's nearest of k seeded k-means++ centres.

    The same draws and labels as ``scipy.cluster.vq.kmeans2(X, k, iter=1,
    minit="++", seed=rng)`` (which labels by the centres before its one
    update), without its per-call overhead: the first centre is
    ``rng.integers(n)``, each next one is drawn with probability
    proportional to the squared distance to the nearest centre so far, by
    ``searchsorted`` of ``rng.uniform()`` in the cumulative probabilities.
    Ties go to the lower centre index.
    """
    centres = np.empty((k, 2))
    centres[0] = X[rng.integers(X.shape[0])]
    nearest = None
    for i in range(1, k):
        diff = X - centres[i - 1]
        distance = diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1]
        nearest = distance if nearest is None else np.minimum(nearest, distance)
        cumulative = (nearest / nearest.sum()).cumsum()
        centres[i] = X[int(np.searchsorted(cumulative, rng.uniform()))]
    du = X[None, :, 0] - centres[:, 0, None]
    dv = X[None, :, 1] - centres[:, 1, None]
    return np.argmin(du * du + dv * dv, axis=0)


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

    def _initial_parameters(self, X: np.ndarray, centre: np.ndarray,
                            monomials: np.ndarray | None = None
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Weights (K,), means (K, 2) about ``centre`` and covariances (K, 2, 2)
        to start from: the ones given, or seeded k-means++ labels' moments
        (``monomials``: :func:`_monomials` of ``X - centre``, when at hand)."""
        k = self.n_components
        if self.means_init is not None:
            weights = np.asarray(self.weights_init, dtype=float).reshape(k)
            means = np.asarray(self.means_init, dtype=float).reshape(k, 2)
            covariances = np.asarray(self.covariances_init, dtype=float).reshape(k, 2, 2)
            return weights / weights.sum(), means - centre, covariances
        rng = np.random.default_rng(self.random_state)
        labels = _kmeans_plus_plus_labels(X, k, rng)
        # One-hot labels (K, n), 1.0 where the point's label is the row's.
        responsibilities = (labels == np.arange(k)[:, None]).astype(float)
        if monomials is None:
            monomials = _monomials(X - centre)
        totals, means, covariances = (
            np.array(x) for x in _m_step(responsibilities @ monomials, self.reg_covar))
        return totals / X.shape[0], means, covariances

    def fit(self, X: np.ndarray) -> FuzzyGaussianMixture:
        """Fits the mixture to points ``X`` (n, 2) [px]; returns ``self``."""
        return self._fit(_check_points(X), warn=True)

    def _fit(self, X: np.ndarray, warn: bool) -> FuzzyGaussianMixture:
        """:meth:`fit` on points already checked (finite float (n, 2)), with a
        ``ConvergenceWarning`` at ``max_iter`` only when ``warn`` (the planner
        reports convergence per K instead)."""
        self._check_parameters(X.shape[0])
        if self.n_components == 1 and self.means_init is None:
            mean, covariance = _single_gaussian(X, self.reg_covar)
            self.weights_ = np.ones(1)
            self.means_ = mean[None]
            self.covariances_ = covariance[None]
            self.n_iter_ = 0
            self.converged_ = True
            self.lower_bound_ = self.score(X)
            return self

        # Work about the data's centre: the moments lose no digits to
        # pixel coordinates in the hundreds.
        centre = np.add.reduce(X, axis=0) / X.shape[0]
        Xc = X - centre
        compiled = kernels.compiled()
        if compiled is not None:
            self._fit_compiled(compiled, X, Xc, centre)
            self._warn_unless_converged(warn)
            return self
        points_h = np.ones((3, X.shape[0]))
        points_h[:2] = Xc.T
        monomials = _monomials(Xc)
        initial = self._initial_parameters(X, centre, monomials)
        weights, means, covariances = (x.tolist() for x in initial)
        lower_bound = -np.inf
        self.converged_ = False
        n_iter = 0
        while n_iter < self.max_iter:
            n_iter += 1
            previous = lower_bound
            maps, constants = _component_terms(weights, means, covariances)
            lower_bound, point_weights = _e_step(points_h, maps, constants, self.method,
                                                 self.fuzziness)
            totals, means, covariances = _m_step(point_weights @ monomials, self.reg_covar)
            # Eq. 10 divides by n; Eq. 16 by the total of u^m. Both sum to 1.
            weights = _normalised(totals)
            if abs(lower_bound - previous) < self.tol:
                self.converged_ = True
                break
        self._warn_unless_converged(warn)
        self.weights_ = np.array(weights)
        self.means_ = np.array(means) + centre
        self.covariances_ = np.array(covariances)
        self.n_iter_ = n_iter
        self.lower_bound_ = lower_bound
        return self

    def _fit_compiled(self, compiled, X: np.ndarray, Xc: np.ndarray, centre: np.ndarray
                      ) -> None:
        """:meth:`_fit` on the numba path: the k-means++ start
        (``_compiled.kmeans_plus_plus_start``, from the same draws) and the
        iterations (``_compiled.fit_mixture``) in one compiled call
        (``fit_mixture_from_kmeans``), or the iterations alone from a given
        start, on the points ``X`` (n, 2) and the same centred about
        ``centre``."""
        fuzzy, fuzziness, tol = self.method == "fuzzy", float(self.fuzziness), float(self.tol)
        max_iter, reg_covar = int(self.max_iter), float(self.reg_covar)
        if self.means_init is not None:
            weights, means, covariances = (np.ascontiguousarray(x, dtype=float)
                                           for x in self._initial_parameters(X, centre))
            fitted = compiled.fit_mixture(Xc, weights, means, covariances, fuzzy, fuzziness,
                                          tol, max_iter, reg_covar, _EPS)
        else:
            # _kmeans_plus_plus_labels' draws, in its order: the first
            # centre's index, then one uniform per further centre.
            rng = np.random.default_rng(self.random_state)
            first = int(rng.integers(X.shape[0]))
            uniforms = np.array([rng.uniform() for _ in range(self.n_components - 1)])
            fitted = compiled.fit_mixture_from_kmeans(
                np.ascontiguousarray(X), np.ascontiguousarray(Xc), first, uniforms, fuzzy,
                fuzziness, tol, max_iter, reg_covar, _EPS)
        weights, means, covariances, n_iter, converged, lower_bound, not_positive_definite = (
            fitted)
        if not_positive_definite:
            raise ValueError(_NOT_POSITIVE_DEFINITE)
        self.converged_ = bool(converged)
        self.weights_ = weights
        self.means_ = means + centre
        self.covariances_ = covariances
        self.n_iter_ = int(n_iter)
        self.lower_bound_ = float(lower_bound)

    def _warn_unless_converged(self, warn: bool) -> None:
        """A ``ConvergenceWarning``, at the caller of :meth:`fit`, when ``warn``
        and the fit stopped at ``max_iter``."""
        if warn and not self.converged_:
            warnings.warn(
                f"{self.method} EM with K={self.n_components} did not converge in "
                f"{self.max_iter} iterations; increase max_iter or tol",
                ConvergenceWarning,
                stacklevel=4,
            )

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
