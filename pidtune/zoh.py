"""Exact zero-order-hold simulation of a model with a fractional delay.

With the input held, u(t) = u[k] on [t_k, t_k+1), and a delay L = d Ts + f
(0 <= f < Ts), the delayed input on [k Ts, (k+1) Ts) is u[k-d-1] for the first
f seconds and u[k-d] after, so

    x[k+1] = Phi x[k] + Gamma1 u[k-d-1] + Gamma0 u[k-d]
    Phi = e^{A Ts},  Gamma0 = int_0^{Ts-f} e^{As} ds B,
    Gamma1 = e^{A(Ts-f)} int_0^f e^{As} ds B.

Both integrals come from ``scipy.linalg.expm`` of the augmented matrix
[[A, B], [0, 0]]. The output is a smooth function of L inside a sample interval
and continuous across d -> d+1, so Gauss-Newton can move L. For uniform
sampling the recursion becomes one discrete transfer function and one
linear filter: the numerator as one ``numpy.convolve`` and the denominator as a
banded lower-triangular solve, BLAS ``dtbsv`` (forward substitution, which is
exactly the IIR recursion, in C). This keeps ``scipy.signal`` (1 s of imports) off
the identify path; the result equals ``scipy.signal.lfilter`` to rounding.

Irregular sampling (jittered stamps, a repeated time stamp at a step) is simulated
exactly, not resampled: the delayed input changes at t_j + L, so the time axis is
split at the union of the sample instants and the shifted input instants, and each
mode of the model is propagated over all pieces at once (:mod:`pidtune.zoh_irregular`:
O(N) vectorised work, no Python loop over intervals).

The system starts at rest: the simulated output is the deviation response to the
input deviation, with the input deviation zero before the first sample.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.linalg import blas

from .zoh_irregular import IrregularGrid

__all__ = ["zoh_delay", "discrete_tf", "linear_filter", "simulate", "simulate_ss", "is_uniform",
           "charpoly"]

_UNIFORM_RTOL = 1e-6


def is_uniform(t: np.ndarray) -> bool:
    """True when all sample intervals equal the median to a relative 1e-6."""
    if t.size < 2:
        return True
    # the extreme intervals chunk by chunk (no array of 1e7 intervals for a uniform log)
    lo, hi = np.inf, -np.inf
    for a in range(0, t.size - 1, _CHUNK):
        d = np.diff(t[a:a + _CHUNK + 1])
        lo, hi = float(np.minimum(lo, d.min())), float(np.maximum(hi, d.max()))   # NaN stays
    if hi - lo <= _UNIFORM_RTOL * lo:          # then every interval is that close to the median
        return True
    dt = np.diff(t)
    med = float(np.median(dt))
    return bool(np.all(np.abs(dt - med) <= _UNIFORM_RTOL * med))


def _split_delay(L: float, Ts: float) -> tuple[int, float]:
    d = int(np.floor(L / Ts + 1e-12))
    f = L - d * Ts
    if f < 1e-12 * Ts:
        f = 0.0
    return d, f


def charpoly(M: np.ndarray) -> np.ndarray:
    """det(sI - M), monic, descending powers (closed forms up to 3 x 3, else ``np.poly``).

    The closed forms (traces and the determinant) avoid an eigenvalue decomposition per
    simulation; their rounding is that of ``np.poly``'s (eps relative to the coefficients).
    """
    n = M.shape[0]
    if n == 1:
        return np.array([1.0, -M[0, 0]])
    if n == 2:
        return np.array([1.0, -(M[0, 0] + M[1, 1]), M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]])
    if n == 3:
        tr = M[0, 0] + M[1, 1] + M[2, 2]
        minors = (M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0] + M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0]
                  + M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1])
        det = (M[0, 0] * (M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1])
               - M[0, 1] * (M[1, 0] * M[2, 2] - M[1, 2] * M[2, 0])
               + M[0, 2] * (M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]))
        return np.array([1.0, -tr, minors, -det])
    return np.poly(M)


def zoh_delay(A, B, Ts: float, L: float):
    """``(Phi, Gamma0, Gamma1, d, f)`` of the exact ZOH discretisation with delay L."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n, m = B.shape
    d, f = _split_delay(L, Ts)
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = scipy.linalg.expm(np.stack([M * (Ts - f), M * f]))
    Ea, Ef = E[0], E[1]
    Phi_a, Gamma0 = Ea[:n, :n], Ea[:n, n:]
    Phi = Phi_a @ Ef[:n, :n]
    Gamma1 = Phi_a @ Ef[:n, n:]
    return Phi, Gamma0, Gamma1, d, f


def discrete_tf(A, B, C, D, Ts: float, L: float) -> tuple[np.ndarray, np.ndarray, int]:
    """``(num, den, d)``: y[k] = num/den (z^-1) applied to u[k-d] (SISO, exact ZOH + delay)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    C = np.atleast_2d(np.asarray(C, dtype=float))
    Dv = float(np.asarray(D, dtype=float).ravel()[0]) if np.size(D) else 0.0
    n = A.shape[0]
    if n == 0:
        d, f = _split_delay(L, Ts)
        return (np.array([0.0, Dv]) if f > 0 else np.array([Dv, 0.0])), np.array([1.0, 0.0]), d
    Phi, G0, G1, d, f = zoh_delay(A, B, Ts, L)
    # With v[k] = u[k-d]: X(z) = (zI - Phi)^-1 (Gamma0 + Gamma1 z^-1) V(z). Each
    # C (zI - Phi)^-1 Gamma is (det(zI - Phi + Gamma C) - det(zI - Phi)) / det(zI - Phi),
    # so the denominator keeps the plant's order n (no extra pole at z = 0 from the
    # delayed-input state, which would widen the band of the filter).
    den = charpoly(Phi)
    num = np.zeros(n + 2)
    num[:n + 1] += charpoly(Phi - G0 @ C) - den
    num[1:] += charpoly(Phi - G1 @ C) - den
    if f > 0:
        num[1:] += Dv * den      # at t = kTs the delayed input is still u[k-d-1]
    else:
        num[:n + 1] += Dv * den
    return num, den, d


_CHUNK = 1 << 16


def linear_filter(num, den, x: np.ndarray, delay: int = 0) -> np.ndarray:
    """y = num(z^-1)/den(z^-1) x with zero initial conditions (as ``scipy.signal.lfilter``).

    In chunks of 65,536 samples: the numerator, applied to x[k - d] (zero before the
    start), is convolved into the output chunk (only the taps' few samples before it are
    needed), then the denominator solved there in place, a banded lower-triangular
    (Toeplitz) solve, BLAS ``dtbsv`` with a unit diagonal sharing one small band: the
    samples of the previous chunk that the first rows need move to the right-hand side.
    A band for the whole record would cost (order + 1) N numbers written per simulation
    (240 MB at 1e7 samples, slower than the solve itself), and a whole-record convolution
    a second long array. ``delay`` d shifts the numerator's input instead of copying x.
    """
    num = np.asarray(num, dtype=float) / den[0]
    den = np.asarray(den, dtype=float) / den[0]
    n = x.size
    kd, nb = den.size - 1, num.size - 1
    if kd == 0 and nb == 0:
        y = np.zeros(n)
        if delay < n:
            np.multiply(x[:n - delay], num[0], out=y[delay:])
        return y
    m = min(n, _CHUNK)
    rows = np.empty((m, kd + 1))
    rows[...] = den
    band = rows.T                                    # Fortran-ordered (kd + 1, m)
    y = np.empty(n)
    pad = np.zeros(m + nb)
    for k0 in range(0, n, m):
        k1 = min(k0 + m, n)
        # y[k] = sum_j num[j] x[k - d - j] for k in [k0, k1): x over [k0 - d - nb, k1 - d)
        lo, hi = k0 - delay - nb, k1 - delay
        if hi <= 0:
            y[k0:k1] = 0.0
        elif lo >= 0:
            y[k0:k1] = np.convolve(x[lo:hi], num, "valid")
        else:
            seg = pad[:k1 - k0 + nb]
            seg[:-lo] = 0.0
            seg[-lo:] = x[:hi]
            y[k0:k1] = np.convolve(seg, num, "valid")
        if kd == 0:
            continue
        for j in range(min(kd, k1 - k0) if k0 else 0):
            y[k0 + j] -= float(den[j + 1:] @ y[k0 + j - np.arange(j + 1, kd + 1)])
        out = blas.dtbsv(kd, band[:, :k1 - k0], y[k0:k1], lower=1, diag=1, overwrite_x=1)
        if not np.shares_memory(out, y):
            y[k0:k1] = out
    return y


def simulate_ss(A, B, C, D, t, u, L: float = 0.0, Ts: float | None = None) -> np.ndarray:
    """Exact response at the instants ``t`` of a SISO system to the ZOH input ``u`` delayed by L.

    ``Ts`` declares the sampling uniform with that interval (skipping the check, for
    callers that simulate the same grid many times).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if t.size < 2:
        return np.zeros_like(u)
    if Ts is not None or is_uniform(t):
        Ts = float((t[-1] - t[0]) / (t.size - 1)) if Ts is None else float(Ts)
        num, den, d = discrete_tf(A, B, C, D, Ts, L)
        return linear_filter(num, den, u, delay=d)
    return _simulate_irregular(A, B, C, D, t, u, L)


def _simulate_irregular(A, B, C, D, t, u, L):
    return IrregularGrid(t).simulate(A, B, C, D, u, L)


def simulate(model, t, u, Ts: float | None = None) -> np.ndarray:
    """Exact deviation response of a SISO :class:`~pidtune.models.Model` to a ZOH input.

    ``Ts``: see :func:`simulate_ss`.
    """
    A, B, C, D = model.state_space()
    return simulate_ss(A, B, C, D, t, u, model.delay, Ts)
