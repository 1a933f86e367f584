"""Parameter covariance of a least-squares fit from the Gram matrix of its Jacobian.

With white residuals, cov = s^2 (J_F^T J_F)^-1 over the free parameters F, s^2 = RSS/(N - p_F);
directions of J with singular values below 1e-7 of the largest (in the column scaling
that gives J^T J a unit diagonal) are not determined by the data and name the groups of
parameters that cannot be told apart. Everything is computed from G = J^T J (p x p), so
a long Jacobian is never copied or factorised.
"""
from __future__ import annotations

import numpy as np

__all__ = ["gram_svd", "gram_covariance", "reduced_covariance", "covariance"]


def gram_svd(G: np.ndarray):
    """``(S, Vt)``: singular values and right vectors of J from its Gram matrix G = J^T J.

    Singular values below about 1e-8 of the largest are lost in rounding (squared
    condition), which is why :func:`gram_covariance` treats directions below 1e-7 as
    undetermined. Chosen over a thin QR/SVD of J because it needs no copy of J (a
    1e7-sample Jacobian is 400 MB) and because on a shared machine LAPACK's blocked QR of
    a 75,000 x 8 matrix took 140 ms against 5 ms for this (threads fighting).
    """
    w, V = np.linalg.eigh(G)
    order = np.argsort(w)[::-1]
    return np.sqrt(np.maximum(w[order], 0.0)), V[:, order].T


def gram_covariance(G: np.ndarray, rss: float, n: int, rank_tol: float = 1e-7):
    """``(cov, groups)``: s^2 (J^T J)^+ and the groups of columns that cannot be told apart.

    From the Gram matrix G = J^T J of the free columns, scaled to unit diagonal: singular
    values of J below ``rank_tol`` of the largest span directions the data do not
    determine. Each such direction gives a group (the columns with a component above 0.1
    in it); a zero column is a group of one. The pseudo-inverse gives the covariance of the
    estimable combinations; entries of a column in a group are not meaningful (report
    null). s^2 = RSS/(N - rank).
    """
    p = G.shape[0]
    if p == 0:
        return np.zeros((0, 0)), []
    norms = np.sqrt(np.maximum(np.diag(G), 0.0))
    groups = [[i] for i in range(p) if not norms[i] > 0]
    live = norms > 0
    cov = np.full((p, p), np.nan)
    if np.any(live):
        nl = norms[live]
        S, Vt = gram_svd(G[np.ix_(live, live)] / np.outer(nl, nl))
        keep = S > rank_tol * S[0]
        rank = int(keep.sum())
        s2 = rss / max(n - rank, 1)
        V = Vt[keep].T / S[keep]
        cov[np.ix_(live, live)] = s2 * (V @ V.T) / np.outer(nl, nl)
        idx = np.flatnonzero(live)
        for v in Vt[~keep]:
            members = [int(idx[k]) for k in np.flatnonzero(np.abs(v) > 0.1)]
            if members:
                groups.append(members)
    return cov, groups


def reduced_covariance(J: np.ndarray, rss: float, n: int, rank_tol: float = 1e-7):
    """:func:`gram_covariance` of the columns of J."""
    return gram_covariance(J.T @ J, rss, n, rank_tol)


def covariance(J: np.ndarray, rss: float, n: int) -> np.ndarray:
    """s^2 (J^T J)^-1 with s^2 = RSS/(N - p) (pseudo-inverse where J is rank-deficient)."""
    return reduced_covariance(J, rss, n)[0]
