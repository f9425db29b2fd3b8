"""Track-segment association: which new tracks continue which lost ones.

The MHT's step 6 (:mod:`navkit.tracking.mht`): a confirmed track that leaves the output is
kept as a lost segment for a while, and a track shown for the first time may take over its
identity when a track-to-track likelihood-ratio test says it continues it.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from navkit.tracking import kalman


def _gaussian_loglik(d: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared Mahalanobis distances and Gaussian log-densities of ``d`` (..., n) under
    covariances ``S`` (..., n, n)."""
    n = d.shape[-1]
    L = np.linalg.cholesky(S)
    y = np.linalg.solve(L, d[..., None])[..., 0]
    d2 = (y * y).sum(axis=-1)
    logdet = 2.0 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(axis=-1)
    return d2, -0.5 * (d2 + logdet + n * kalman.LOG_2PI)


def segment_association(new_x: np.ndarray, new_P: np.ndarray, lost_x: np.ndarray,
                        lost_P: np.ndarray, lost_dt: np.ndarray, accel_var: float,
                        gate: float, log_density: float,
                        speed_var: float) -> tuple[np.ndarray, np.ndarray]:
    """Track-segment association: which new tracks continue which lost ones.

    After Yeom, Kirubarajan & Bar-Shalom, "Track segment association, fine-step IMM and
    initialization with Doppler for improved track performance", IEEE Trans. AES 40(1),
    2004: a lost (terminated) track segment is predicted over the time it has been gone,
    ``lost_dt`` (K,) [s], with the constant-velocity model, and tested against each young
    track with the track-to-track statistic of the difference of the two (independent)
    estimates, ``d = x_new - x_lost``, ``S = P_new + P_lost`` (Bar-Shalom, Li & Kirubarajan
    2001, sec. 10.3; chi-square gate ``gate`` on 4 degrees of freedom). A pair's score is the
    log-likelihood ratio of "continuation" against "a new target": ``log N(d; 0, S)`` minus
    the log-density of a new target at the young track's state, position uniform with
    density ``exp(log_density)`` [1/m^2] and velocity from the birth prior
    ``N(0, speed_var I)``. The assignment of young to lost tracks maximising the summed
    positive scores is solved as a linear assignment problem. Returns the matched rows
    of ``new_x`` (N, 4) and of ``lost_x`` (K, 4).
    """
    n, k = new_x.shape[0], lost_x.shape[0]
    if n == 0 or k == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    xp = np.empty((k, 4))
    Pp = np.empty((k, 4, 4))
    for j in range(k):
        a, b = kalman.predict(lost_x[j : j + 1], lost_P[j : j + 1], float(lost_dt[j]),
                              accel_var)
        xp[j], Pp[j] = a[0], b[0]
    d = new_x[:, None, :] - xp[None, :, :]
    S = new_P[:, None, :, :] + Pp[None, :, :, :]
    d2, ll = _gaussian_loglik(d, S)
    _, v_ll = _gaussian_loglik(new_x[:, 2:], new_P[:, 2:, 2:] + speed_var * np.eye(2))
    score = ll - log_density - v_ll[:, None]
    ok = (d2 <= gate) & (score > 0.0)
    if not ok.any():
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    cost = np.where(ok, -score, 0.0)
    r, c = linear_sum_assignment(cost)
    m = ok[r, c]
    return r[m].astype(np.int64), c[m].astype(np.int64)
