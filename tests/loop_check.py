"""Independent loop computations for the optimisation tests (none of pidtune's simulators or margins).

* :func:`fine_response`: the closed loop of a plant with an exact input delay and a PI/PID
  (ideal derivative computed from the state, y' = C A x + C B w(t - L), and its Dirac impulses
  carried through the delay), integrated at a fine step with the delayed input taken piecewise
  linear between samples (exact matrix exponential of the plant over each step); delay-free
  loops by the exact exponential of the closed loop.
* :func:`dense_ms`: Ms (and Mt) on a dense logarithmic frequency grid, vectorised over many
  candidate gains, with the w -> inf limit of a biproper loop.
* :func:`grid_best`: a brute-force grid (refined twice around its best points) of the IAE
  over the gains with Ms <= ms.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg


def _ss(num, den):
    """Controllable canonical form of a strictly proper num/den (descending powers)."""
    den = np.asarray(den, float)
    num = np.asarray(num, float) / den[0]
    den = den / den[0]
    n = den.size - 1
    num = np.concatenate([np.zeros(n - num.size + 1), num])
    assert abs(num[0]) < 1e-14, "strictly proper plants only"
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1] = -den[1:][::-1]
    B = np.zeros(n)
    B[-1] = 1.0
    C = num[1:][::-1].copy()
    return A, B, C


def fine_response(num, den, delay, kp, ki, kd, which="load", horizon=60.0, steps_per_delay=400, dt=None):
    """``(t, e)``: e = r - y for a unit load step at the plant input or a unit setpoint step."""
    A, B, C = _ss(num, den)
    n = A.shape[0]
    d_in, r = (1.0, 0.0) if which == "load" else (0.0, 1.0)
    # augmented state X = [x, z], z' = r - y (the integral of the error)
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = A
    Aa[n, :n] = -C
    Ba = np.r_[B, 0.0]
    if delay == 0:
        CB = C @ B
        # u = kp e + ki z + kd e', e = r - Cx, e' = -C(Ax + B(u + d)): solve for u
        gx = (-kp * C - kd * (C @ A)) / (1 + kd * CB)
        gz = ki / (1 + kd * CB)
        g0 = (kp * r - kd * CB * d_in) / (1 + kd * CB)
        Acl = Aa + np.outer(Ba, np.r_[gx, gz])
        bcl = Ba * (g0 + d_in) + np.r_[np.zeros(n), r]
        h = dt or 0.01
        N = int(round(horizon / h))
        M = np.zeros((n + 2, n + 2))
        M[:n + 1, :n + 1] = Acl * h
        M[:n + 1, n + 1] = bcl * h
        E = scipy.linalg.expm(M)
        X = np.zeros(n + 1)
        if r and kd:                          # the derivative kick of the setpoint step: Kd delta(t)
            assert CB == 0, "delay-free setpoint with an ideal derivative: relative degree >= 2 only"
            X[:n] += B * kd * r
        out = np.empty(N + 1)
        out[0] = r - C @ X[:n]
        for k in range(N):
            X = E[:n + 1, :n + 1] @ X + E[:n + 1, n + 1]
            out[k + 1] = r - C @ X[:n]
        return np.arange(N + 1) * h, out
    m = steps_per_delay
    h = delay / m
    N = int(math.ceil(horizon / h))
    # exact step of X' = Aa X + Ba v with v linear from v0 to v1 over [0, h]
    M = np.zeros((n + 3, n + 3))
    M[:n + 1, :n + 1] = Aa * h
    M[:n + 1, n + 1] = Ba * h
    M[n + 1, n + 2] = 1.0
    E = scipy.linalg.expm(M)
    Phi, G1, G2 = E[:n + 1, :n + 1], E[:n + 1, n + 1], E[:n + 1, n + 2]
    Gam0, Gam1 = G1 - G2, G2                  # v(s) = v0 + (v1 - v0) s/h
    Mc = np.zeros((n + 2, n + 2))             # the constant setpoint r driving z' = r - y
    Mc[:n + 1, :n + 1] = Aa * h
    Mc[n, n + 1] = h
    Gc = scipy.linalg.expm(Mc)[:n + 1, n + 1] * r
    w = np.zeros(N + m + 2)                   # plant input history, w[j] at t = (j - m) h
    X = np.zeros(n + 1)
    out = np.empty(N + 1)
    CB, CA = C @ B, C @ A

    def control(k, X):
        y = C @ X[:n]
        dy = CA @ X[:n] + CB * w[k]           # w[k] is the plant input at t_k - L
        return kp * (r - y) + ki * X[n] - kd * dy

    w[m] = control(0, X) + d_in
    # Dirac impulses of u (ideal derivative on the error): the setpoint step at 0 gives Kd r at t = L;
    # each impulse arriving makes y jump by CB times it, and the derivative answers with -Kd CB times that
    imp = np.zeros(N + m + 2)
    imp[m] = kd * r
    out[0] = r
    for k in range(N):
        X = Phi @ X + Gam0 * w[k] + Gam1 * w[k + 1] + Gc
        if imp[k + 1]:
            X[:n] += B * imp[k + 1]
            if k + 1 + m < imp.size:
                imp[k + 1 + m] += -kd * CB * imp[k + 1]
        out[k + 1] = r - C @ X[:n]
        w[k + 1 + m] = control(k + 1, X) + d_in
    return np.arange(N + 1) * h, out


def fine_iae(num, den, delay, kp, ki, kd, which="load", horizon=60.0, **kw) -> float:
    t, e = fine_response(num, den, delay, kp, ki, kd, which, horizon, **kw)
    return float(np.trapezoid(np.abs(e), t))


def dense_ms(num, den, delay, KP, KI, KD, w=None, chunk=400, N=None) -> tuple[np.ndarray, np.ndarray]:
    """Ms and Mt of C = Kp + Ki/s + Kd s (Kd s/(Tf s + 1), Tf = Kd/(N Kp), with ``N``) for arrays
    of gains, on a dense frequency grid."""
    if w is None:
        w = np.logspace(-4, 3, 30000)
    s = 1j * w
    G = np.polyval(num, s) / np.polyval(den, s) * np.exp(-s * delay)
    KP, KI, KD = (np.asarray(x, float).ravel() for x in np.broadcast_arrays(KP, KI, KD))
    ms, mt = np.empty(KP.size), np.empty(KP.size)
    nt, dt = np.trim_zeros(np.asarray(num, float), "f"), np.trim_zeros(np.asarray(den, float), "f")
    lead = nt[0] / dt[0] if dt.size - nt.size == 1 else 0.0
    for i in range(0, KP.size, chunk):
        sl = slice(i, i + chunk)
        if N:
            TF = KD[sl, None] / (N * np.maximum(KP[sl, None], 1e-300))
            L = G * (KP[sl, None] + KI[sl, None] / s + KD[sl, None] * s / (TF * s + 1.0))
        else:
            L = G * (KP[sl, None] + KI[sl, None] / s + KD[sl, None] * s)
        S = 1.0 / np.abs(1.0 + L)
        ms[sl] = S.max(axis=1)
        mt[sl] = (np.abs(L) * S).max(axis=1)
        linf = np.abs(KD[sl] * lead) if not N else np.zeros(KP[sl].size)
        if delay > 0:
            lim_s = np.where(linf < 1, 1.0 / np.maximum(1 - linf, 1e-300), np.inf)
            lim_t = np.where(linf < 1, linf / np.maximum(1 - linf, 1e-300), np.inf)
            ms[sl] = np.maximum(ms[sl], lim_s)
            mt[sl] = np.maximum(mt[sl], lim_t)
    return ms, mt


def grid_best(num, den, delay, ms_bound, ranges, n, iae, levels=3, keep=3, w=None, N=None):
    """Brute force: the lowest ``iae(kp, ki, kd)`` with dense Ms <= ms_bound.

    Level one: ``n`` points per range, Ki spaced geometrically (an integrating plant's optimum
    sits at a small fraction of its range); each further level: ``n`` points per axis between
    the grid neighbours of each of the ``keep`` best points. ``iae`` returns inf for a loop that
    does not settle (an unstable loop can have a finite |S| on the imaginary axis).
    """
    (p_lo, p_hi), (i_lo, i_hi), (d_lo, d_hi) = ranges
    axes = [np.linspace(p_lo if not N else p_hi / n, p_hi, n), np.geomspace(max(i_lo, i_hi * 1e-3), i_hi, n),
            np.linspace(d_lo, d_hi, n) if d_hi > d_lo else np.array([d_lo])]
    boxes = [axes]
    best = (math.inf, None)
    for _ in range(levels):
        found = []
        for ax in boxes:
            P, I, D = (g.ravel() for g in np.meshgrid(*ax, indexing="ij"))
            msv, _ = dense_ms(num, den, delay, P, I, D, w=w, N=N)
            for j in np.flatnonzero(msv <= ms_bound):
                found.append((iae(P[j], I[j], D[j]), (P[j], I[j], D[j]), ax))
        found = [f for f in found if np.isfinite(f[0])]
        found.sort(key=lambda f: f[0])
        if found and found[0][0] < best[0]:
            best = found[0][:2]
        boxes = []
        for _, g, ax in found[:keep]:
            new = []
            for c, a in zip(g, ax):
                if a.size == 1:
                    new.append(a)
                    continue
                k = int(np.argmin(np.abs(a - c)))
                new.append(np.linspace(a[max(k - 1, 0)], a[min(k + 1, a.size - 1)], n))
            boxes.append(new)
    return best
