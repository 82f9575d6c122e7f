"""The compiled loops of the mixture (``fgm_drake/mixture.py``;
``fgm_drake.kernels``, the contract in ``fgm_drake/_compiled.py``): the
closed form of K = 1, the k-means++ start and the EM and fuzzy EM
iterations, with their ``exp`` and ``log``. They call no loop of another
file (numba's cache would not notice a change there).
"""

from __future__ import annotations

import numba
import numpy as np

_LOG_2PI = np.log(2.0 * np.pi)


# The E-step's exponentials and logarithms as loops over arrays, which
# LLVM turns into SIMD code (fdlibm's algorithms: e_exp.c's reduction and
# rational approximation, e_log.c's polynomial): as scalar libm calls,
# which no loop vectorises, they were most of an iteration's time.
# error_model="numpy" (IEEE division without numba's ZeroDivisionError
# check) is what lets the loops with a division vectorise.
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
_EXP_P = (1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05,
          -1.65339022054652515390e-06, 4.13813679705723846039e-08)
_LOG_LG = (6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01,
           2.222219843214978396e-01, 1.818357216161805012e-01, 1.531383769920937332e-01,
           1.479819860511658591e-01)
_SQRT2 = 1.4142135623730951
_TWO_TO_MINUS_1000 = 2.0 ** -1000
_MANTISSA_BITS = (1 << 52) - 1
_ONE_BITS = 1023 << 52


@numba.njit(cache=True, nogil=True, error_model="numpy")
def exp_into(values: np.ndarray, out: np.ndarray, bits: np.ndarray) -> None:
    """``out[:] = np.exp(values)`` for values (n,) up to 709, within 1 ulp
    of the exact exponential (numpy's own SIMD ``exp`` is as close, so the
    two may differ in the last bit): -inf gives 0, NaN NaN, and what
    underflows the subnormals or 0. ``out`` may be ``values``, but the loop
    vectorises only when it is another array; ``bits`` (>= n,) int64 is
    scratch."""
    n = values.shape[0]
    p1, p2, p3, p4, p5 = _EXP_P
    for t in range(n):
        v = values[t]
        v = -1100.0 if v < -1100.0 else v  # exp is 0 below; -inf too
        k = np.floor(v * _INV_LN2 + 0.5)
        hi = v - k * _LN2_HI
        lo = k * _LN2_LO
        r = hi - lo
        rr = r * r
        c = r - rr * (p1 + rr * (p2 + rr * (p3 + rr * (p4 + rr * p5))))
        # 2^k from its bits, a normal number: below 2^-1000 as 2^(k + 1000)
        # times 2^-1000, so that a subnormal result is rounded once, in the
        # last product.
        deep = k < -1000.0
        y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
        out[t] = y * (_TWO_TO_MINUS_1000 if deep else 1.0)
        bits[t] = (np.int64(k + 1000.0 if deep else k) + 1023) << 52
    scales = bits[:n].view(np.float64)
    for t in range(n):
        out[t] = out[t] * scales[t]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def log_into(values: np.ndarray, out: np.ndarray, bits: np.ndarray) -> None:
    """``out[:] = np.log(values)`` for positive normal values (n,) (the
    E-step's sums, >= 1), within 1 ulp of the exact logarithm (as numpy's
    SIMD ``log``); inf gives inf, NaN NaN. ``out`` may be ``values``, but
    the loop vectorises only when it is another array; ``bits`` (>= n,)
    int64 is scratch."""
    n = values.shape[0]
    lg1, lg2, lg3, lg4, lg5, lg6, lg7 = _LOG_LG
    words = values.view(np.int64)
    for t in range(n):
        bits[t] = (words[t] & _MANTISSA_BITS) | _ONE_BITS
    mantissas = bits[:n].view(np.float64)
    for t in range(n):
        v = values[t]
        f = mantissas[t]
        k = np.float64((words[t] >> 52) - 1023)
        if f > _SQRT2:
            f *= 0.5
            k += 1.0
        f -= 1.0
        s = f / (2.0 + f)
        z = s * s
        w = z * z
        r = z * (lg1 + w * (lg3 + w * (lg5 + w * lg7))) + w * (lg2 + w * (lg4 + w * lg6))
        half_square = 0.5 * f * f
        result = k * _LN2_HI - ((half_square - (s * (half_square + r) + k * _LN2_LO)) - f)
        out[t] = result if v < np.inf else v


@numba.njit(cache=True, nogil=True)
def _weighted_log_probs(points: np.ndarray, maps: np.ndarray, constants: np.ndarray, i: int,
                        out: np.ndarray) -> None:
    """``mixture._e_step``'s weighted log-probabilities (n,) of the points
    (n, 2) under component ``i``: ``constants[i] - |L_i^-1 (p - mu_i)|^2 / 2``."""
    m0, m1, m2 = maps[i, 0], maps[i, 1], maps[i, 2]
    m3, m4, m5 = maps[i, 3], maps[i, 4], maps[i, 5]
    constant = constants[i]
    for t in range(points.shape[0]):
        x, y = points[t, 0], points[t, 1]
        y1 = m0 * x + m1 * y + m2
        y2 = m3 * x + m4 * y + m5
        out[t] = (y1 * y1 + y2 * y2) * -0.5 + constant


@numba.njit(cache=True, nogil=True)
def _moment_sums(points: np.ndarray, weights: np.ndarray, sums: np.ndarray) -> None:
    """The M-step's weighted moment sums (K, 6) of the points (n, 2) with
    weights (K, n): weights times 1, x, y, x^2, xy, y^2, in point order."""
    k = weights.shape[0]
    sums[:] = 0.0
    for t in range(points.shape[0]):
        x, y = points[t, 0], points[t, 1]
        xx, xy, yy = x * x, x * y, y * y
        for i in range(k):
            w = weights[i, t]
            sums[i, 0] += w
            sums[i, 1] += w * x
            sums[i, 2] += w * y
            sums[i, 3] += w * xx
            sums[i, 4] += w * xy
            sums[i, 5] += w * yy


@numba.njit(cache=True, nogil=True)
def _moment_sums_two(points: np.ndarray, first: np.ndarray, second: np.ndarray,
                     sums: np.ndarray) -> None:
    """:func:`_moment_sums` of K = 2 (weights ``first`` and ``second``
    (n,)), its sums in scalars, which stay in registers."""
    sa0 = sa1 = sa2 = sa3 = sa4 = sa5 = 0.0
    sb0 = sb1 = sb2 = sb3 = sb4 = sb5 = 0.0
    for t in range(points.shape[0]):
        x, y = points[t, 0], points[t, 1]
        wa, wb = first[t], second[t]
        xx, xy, yy = x * x, x * y, y * y
        sa0 += wa
        sa1 += wa * x
        sa2 += wa * y
        sa3 += wa * xx
        sa4 += wa * xy
        sa5 += wa * yy
        sb0 += wb
        sb1 += wb * x
        sb2 += wb * y
        sb3 += wb * xx
        sb4 += wb * xy
        sb5 += wb * yy
    sums[0, 0], sums[0, 1], sums[0, 2], sums[0, 3], sums[0, 4], sums[0, 5] = (
        sa0, sa1, sa2, sa3, sa4, sa5)
    sums[1, 0], sums[1, 1], sums[1, 2], sums[1, 3], sums[1, 4], sums[1, 5] = (
        sb0, sb1, sb2, sb3, sb4, sb5)


@numba.njit(cache=True, nogil=True)
def _column_sums(rows: np.ndarray, out: np.ndarray) -> None:
    """``out`` (n,) = the sums of the columns of ``rows`` (K, n), row after
    row (``mixture._column_reduce(np.add, ...)``'s order)."""
    n = rows.shape[1]
    for t in range(n):
        out[t] = rows[0, t]
    for i in range(1, rows.shape[0]):
        for t in range(n):
            out[t] += rows[i, t]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _e_step_two(points: np.ndarray, maps: np.ndarray, constants: np.ndarray, fuzzy: bool,
                scale: float, fuzziness: float, log_likelihood: np.ndarray, sums: np.ndarray,
                work: np.ndarray, bits: np.ndarray) -> None:
    """One E-step of K = 2 over all points (n, 2), pass by pass,
    ``mixture._e_step_two``'s operations: one entry of each point is the
    maximum, 0 after the shift, so only the other needs its exponential.
    Writes each point's log-likelihood to ``log_likelihood`` (n,) and the
    M-step's moment sums to ``sums`` (2, 6). ``work`` (>= 6, n) and
    ``bits`` (>= n,) are scratch."""
    n = points.shape[0]
    # first and second become the weights. The vector functions write to
    # other rows than they read: in place, their loops would not vectorise.
    first, second, other, exps, logs, tmp = (work[0], work[1], work[2], work[3], work[4],
                                             work[5])
    _weighted_log_probs(points, maps, constants, 0, first)
    _weighted_log_probs(points, maps, constants, 1, second)
    for t in range(n):
        a, b = first[t], second[t]
        # np.maximum and np.minimum: NaN wins.
        top = b if (b > a or b != b) else a
        a -= top
        b -= top
        first[t], second[t] = a, b
        other[t] = (b if b < a else a) if a == a and b == b else a + b
        log_likelihood[t] = top
    exp_into(other, exps, bits)
    for t in range(n):
        logs[t] = exps[t] + 1.0
    log_into(logs, tmp, bits)
    for t in range(n):
        log_likelihood[t] = tmp[t] + log_likelihood[t]
    if fuzzy:
        for t in range(n):
            logs[t] = other[t] * scale
        exp_into(logs, tmp, bits)
        for t in range(n):
            logs[t] = tmp[t] + 1.0
        log_into(logs, tmp, bits)
        for t in range(n):
            logs[t] = (first[t] * scale - tmp[t]) * fuzziness
            other[t] = (second[t] * scale - tmp[t]) * fuzziness
        exp_into(logs, first, bits)
        exp_into(other, second, bits)
    else:
        for t in range(n):
            total = exps[t] + 1.0
            first[t] = (1.0 if first[t] == 0.0 else exps[t]) / total
            second[t] = (1.0 if second[t] == 0.0 else exps[t]) / total
    _moment_sums_two(points, first, second, sums)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _e_step_any(points: np.ndarray, maps: np.ndarray, constants: np.ndarray, fuzzy: bool,
                scale: float, fuzziness: float, log_likelihood: np.ndarray, sums: np.ndarray,
                work: np.ndarray, bits: np.ndarray) -> None:
    """One E-step of any K over all points (n, 2), pass by pass,
    ``mixture._e_step``'s operations (row after row, as its column
    reductions). Writes each point's log-likelihood to ``log_likelihood``
    (n,) and the M-step's moment sums to ``sums`` (K, 6). ``work``
    (>= 2 K + 2, n) and ``bits`` (>= K n,) are scratch."""
    n, k = points.shape[0], constants.shape[0]
    shifted, exps = work[:k], work[k:2 * k]
    top, total = work[2 * k], work[2 * k + 1]
    for i in range(k):
        _weighted_log_probs(points, maps, constants, i, shifted[i])
    for t in range(n):
        top[t] = shifted[0, t]
    for i in range(1, k):
        for t in range(n):
            # np.maximum: NaN wins.
            a, b = top[t], shifted[i, t]
            top[t] = b if (b > a or b != b) and a == a else a
    for i in range(k):
        for t in range(n):
            shifted[i, t] -= top[t]
    flat_shifted, flat_exps = shifted.reshape(k * n), exps.reshape(k * n)
    exp_into(flat_shifted, flat_exps, bits)
    _column_sums(exps, total)
    log_into(total, log_likelihood, bits)
    for t in range(n):
        log_likelihood[t] += top[t]
    if fuzzy:
        for i in range(k):
            for t in range(n):
                shifted[i, t] *= scale
        exp_into(flat_shifted, flat_exps, bits)
        _column_sums(exps, total)
        log_into(total, top, bits)  # top is spent
        for i in range(k):
            for t in range(n):
                shifted[i, t] = (shifted[i, t] - top[t]) * fuzziness
        exp_into(flat_shifted, flat_exps, bits)
    else:
        for i in range(k):
            for t in range(n):
                exps[i, t] /= total[t]
    _moment_sums(points, exps, sums)


@numba.njit(cache=True, nogil=True)
def fit_mixture(points: np.ndarray, weights: np.ndarray, means: np.ndarray,
                covariances: np.ndarray, fuzzy: bool, fuzziness: float, tol: float,
                max_iter: int, reg_covar: float, eps: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, bool, float, bool]:
    """The iterations of ``mixture.FuzzyGaussianMixture._fit`` (the twin of
    its numpy loop of ``_component_terms``, ``_e_step`` and ``_m_step``) on
    points (n, 2) centred about their mean [px], from weights (K,), means
    (K, 2) and covariances (K, 2, 2) about the same centre; EM, or fuzzy EM
    with m = ``fuzziness``, until the mean log-likelihood changes by less
    than ``tol`` or ``max_iter`` iterations.

    Returns the weights, means, covariances, the iterations run, whether it
    converged, the mean log-likelihood of the last E-step and whether a
    covariance stopped being positive definite (then the rest is the state
    at that point). The E-step's operations are numpy's, pass by pass
    (:func:`exp_into` and :func:`log_into` for its SIMD ``exp`` and
    ``log``); the M-step's sums run in point order, where numpy's matrix
    product (BLAS) sums in its own, so the fit agrees with numpy's to
    rounding.
    """
    n = points.shape[0]
    k = weights.shape[0]
    weights, means, covariances = weights.copy(), means.copy(), covariances.copy()
    maps = np.empty((k, 6))
    constants = np.empty(k)
    log_likelihood = np.empty(n)
    sums = np.empty((k, 6))
    work = np.empty((2 * k + 2 if k > 2 else 6, n))
    bits = np.empty(k * n, np.int64)
    scale = 1.0 / (fuzziness - 1.0)
    lower_bound = -np.inf
    n_iter = 0
    converged = False
    while n_iter < max_iter:
        n_iter += 1
        previous = lower_bound
        # _component_terms: each component's forward substitution and constant.
        for i in range(k):
            a, b, c = covariances[i, 0, 0], covariances[i, 1, 0], covariances[i, 1, 1]
            l11 = np.sqrt(a) if a > 0 else np.nan
            l21 = b / l11
            schur = c - l21 * l21
            if not schur > 0:
                return weights, means, covariances, n_iter, converged, lower_bound, True
            l22 = np.sqrt(schur)
            inv11, inv22 = 1.0 / l11, 1.0 / l22
            cross = -l21 * inv11 * inv22
            mx, my = means[i, 0], means[i, 1]
            maps[i, 0], maps[i, 1], maps[i, 2] = inv11, 0.0, -mx * inv11
            maps[i, 3], maps[i, 4], maps[i, 5] = cross, inv22, -my * inv22 - mx * cross
            constants[i] = (np.log(weights[i] / (l11 * l22)) - _LOG_2PI if weights[i] > 0
                            else -np.inf)
        if k == 2:
            _e_step_two(points, maps, constants, fuzzy, scale, fuzziness, log_likelihood,
                        sums, work, bits)
        else:
            _e_step_any(points, maps, constants, fuzzy, scale, fuzziness, log_likelihood,
                        sums, work, bits)
        total_log_likelihood = 0.0
        for t in range(n):
            total_log_likelihood += log_likelihood[t]
        lower_bound = total_log_likelihood / n
        # _m_step and _normalised.
        grand = 0.0
        for i in range(k):
            total = sums[i, 0] + eps
            mx, my = sums[i, 1] / total, sums[i, 2] / total
            cxy = sums[i, 4] / total - mx * my
            weights[i] = total
            grand += total
            means[i, 0], means[i, 1] = mx, my
            covariances[i, 0, 0] = sums[i, 3] / total - mx * mx + reg_covar
            covariances[i, 0, 1] = covariances[i, 1, 0] = cxy
            covariances[i, 1, 1] = sums[i, 5] / total - my * my + reg_covar
        for i in range(k):
            weights[i] = weights[i] / grand
        if abs(lower_bound - previous) < tol:
            converged = True
            break
    return weights, means, covariances, n_iter, converged, lower_bound, False


@numba.njit(cache=True, nogil=True)
def fit_mixture_from_kmeans(points: np.ndarray, centred: np.ndarray, first: int,
                            uniforms: np.ndarray, fuzzy: bool, fuzziness: float, tol: float,
                            max_iter: int, reg_covar: float, eps: float
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, bool, float,
                                       bool]:
    """:func:`fit_mixture` from :func:`kmeans_plus_plus_start`'s parameters
    (the points (n, 2) [px] and the same ``centred`` about their mean, the
    draws ``first`` and ``uniforms`` (K - 1,)), in one call: the planner's
    fit of every K from 2 up."""
    weights, means, covariances = kmeans_plus_plus_start(points, centred, first, uniforms,
                                                         reg_covar, eps)
    return fit_mixture(centred, weights, means, covariances, fuzzy, fuzziness, tol, max_iter,
                       reg_covar, eps)


@numba.njit(cache=True, nogil=True)
def kmeans_plus_plus_start(points: np.ndarray, centred: np.ndarray, first: int,
                           uniforms: np.ndarray, reg_covar: float, eps: float
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``FuzzyGaussianMixture._initial_parameters`` from seeded k-means++
    labels (``mixture._kmeans_plus_plus_labels``): the first centre is
    point ``first``, each next one where ``uniforms[i]`` (K - 1,) falls in
    the cumulative squared distances to the nearest centre so far; each
    point takes its nearest centre (the lower index among equals). Returns
    the labels' weights (K,), means about the centre of ``centred`` (the
    points (n, 2) less their mean) and covariances (K, 2, 2), as numpy's
    ``_m_step`` makes them. The labels are numpy's (its cumulative sums
    agree to rounding, numpy's total being summed pairwise, so a uniform
    would have to fall within rounding of a boundary to pick another
    centre); the moments agree to rounding (numpy sums them in a BLAS
    product)."""
    n = points.shape[0]
    k = uniforms.shape[0] + 1
    centres = np.empty((k, 2))
    centres[0, 0], centres[0, 1] = points[first, 0], points[first, 1]
    nearest = np.empty(n)
    cumulative = np.empty(n)
    for i in range(1, k):
        for t in range(n):
            du = points[t, 0] - centres[i - 1, 0]
            dv = points[t, 1] - centres[i - 1, 1]
            distance = du * du + dv * dv
            nearest[t] = distance if i == 1 else min(nearest[t], distance)
        total = 0.0
        for t in range(n):
            total += nearest[t]
        running = 0.0
        for t in range(n):
            running += nearest[t] / total
            cumulative[t] = running
        chosen = np.searchsorted(cumulative, uniforms[i - 1])
        if chosen >= n:
            raise IndexError("k-means++ drew beyond the last point")  # as numpy's X[n]
        centres[i, 0], centres[i, 1] = points[chosen, 0], points[chosen, 1]
    sums = np.zeros((k, 6))
    for t in range(n):
        label = 0
        best = np.inf
        for i in range(k):
            du = points[t, 0] - centres[i, 0]
            dv = points[t, 1] - centres[i, 1]
            distance = du * du + dv * dv
            if distance < best or i == 0:  # np.argmin: the first of equals
                best, label = distance, i
        x, y = centred[t, 0], centred[t, 1]
        sums[label, 0] += 1.0
        sums[label, 1] += x
        sums[label, 2] += y
        sums[label, 3] += x * x
        sums[label, 4] += x * y
        sums[label, 5] += y * y
    weights = np.empty(k)
    means = np.empty((k, 2))
    covariances = np.empty((k, 2, 2))
    for i in range(k):
        total = sums[i, 0] + eps
        mx, my = sums[i, 1] / total, sums[i, 2] / total
        cxy = sums[i, 4] / total - mx * my
        weights[i] = total / n
        means[i, 0], means[i, 1] = mx, my
        covariances[i, 0, 0] = sums[i, 3] / total - mx * mx + reg_covar
        covariances[i, 0, 1] = covariances[i, 1, 0] = cxy
        covariances[i, 1, 1] = sums[i, 5] / total - my * my + reg_covar
    return weights, means, covariances


@numba.njit(cache=True, nogil=True)
def single_gaussian(points: np.ndarray, reg_covar: float) -> tuple[np.ndarray, np.ndarray]:
    """``mixture.single_gaussian`` in one loop: the mean (2,) and the
    maximum-likelihood covariance (2, 2) (plus ``reg_covar`` on its
    diagonal) of points (n, 2). The mean is summed point by point, as
    numpy sums down an axis; the covariance agrees to rounding (numpy's
    matrix product goes to BLAS)."""
    n = points.shape[0]
    mean = np.zeros(2)
    for i in range(n):
        mean[0] += points[i, 0]
        mean[1] += points[i, 1]
    mean /= n
    s00 = s01 = s11 = 0.0
    for i in range(n):
        d0 = points[i, 0] - mean[0]
        d1 = points[i, 1] - mean[1]
        s00 += d0 * d0
        s01 += d0 * d1
        s11 += d1 * d1
    covariance = np.empty((2, 2))
    covariance[0, 0] = s00 / n + reg_covar
    covariance[0, 1] = covariance[1, 0] = s01 / n + 0.0
    covariance[1, 1] = s11 / n + reg_covar
    return mean, covariance
