"""An independent simulation of a logged PI loop, for the closed-loop identification tests.

Written apart from pidtune's simulators so that an error shared by the estimator and the
log generator cannot hide: the plant K/((T1 s + 1)(T2 s + 1)) e^{-Ls} is integrated on a
fine grid (dt = 0.01 s, the input held over each step: exact by the matrix exponential), the
delay is a buffer of the plant's input on that grid, the PI controller is integrated on the
same grid (continuous, back-calculation anti-windup) or runs its own Tustin difference
equation at Ts (digital), and the measurement noise is held over each log sample (a sampled
sensor) or is first-order coloured noise.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.signal


def plant_step_matrices(K, T1, T2, dt):
    A = np.array([[-1.0 / T1, 0.0], [1.0 / T2, -1.0 / T2]])
    B = np.array([K / T1, 0.0])
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2] = A * dt, B * dt
    E = scipy.linalg.expm(M)
    return E[:2, :2], E[:2, 2]


def setpoint_sequence(t, levels, times):
    r = np.full(t.size, float(levels[0]))
    for lv, tt in zip(levels[1:], times):
        r[t >= tt] = lv
    return r


def simulate_pi_loop(t_log, r_log, plant, Kp, Ti, b=1.0, noise=0.0, seed=0, limits=None,
                     Tt=None, digital_Ts=None, coloured_tau=None, u0=0.0, y0=0.0, dt=0.01,
                     noise_samples=None):
    """``(y_log, u_log)``: the measured output and the controller output at the log instants.

    plant: dict K, T1, T2, L (L a multiple of dt). The loop starts at rest at y0 = r_log[0],
    the plant's input at u0 (the plant's rest: y = y0 + G (v - u0)). ``noise_samples``: the
    sampled sensor's noise per log sample, given (instead of ``noise`` times a seeded draw).
    """
    K, T1, T2, L = plant["K"], plant["T1"], plant["T2"], plant["L"]
    Ts = float(t_log[1] - t_log[0])
    per = int(round(Ts / dt))
    nd = int(round(L / dt))
    Phi, Gam = plant_step_matrices(K, T1, T2, dt)
    rng = np.random.default_rng(seed)
    n_log = t_log.size
    if coloured_tau:
        a = math.exp(-dt / coloured_tau)
        white = rng.standard_normal(n_log * per) * math.sqrt(1 - a * a)
        n_fine = noise * scipy.signal.lfilter([1.0], [1.0, -a], white)     # acc = a acc + white
    elif noise_samples is not None:
        n_fine = np.repeat(np.asarray(noise_samples, float), per)
    else:
        n_fine = np.repeat(noise * rng.standard_normal(n_log), per)
    lo, hi = (-math.inf, math.inf) if limits is None else limits
    Tt = Ti if Tt is None else Tt
    Ki = Kp / Ti
    x = np.zeros(2)
    buf = [0.0] * (nd + 1)              # plant input deviations, oldest first
    r0 = float(r_log[0])
    integ = u0 - Kp * (b * r0 - y0)     # the integrator that holds u0 at rest
    y_out, u_out = np.empty(n_log), np.empty(n_log)
    u_held = u0
    e_prev = None
    steps_c = int(round(digital_Ts / dt)) if digital_Ts else None
    for i in range(n_log * per):
        k = i // per
        r = r_log[k]
        y = y0 + x[1]
        ym = y + n_fine[i]
        if steps_c is None:
            u = Kp * (b * r - ym) + integ
            v = min(max(u, lo), hi)
            integ += dt * (Ki * (r - ym) + (v - u) / Tt)
        elif i % steps_c == 0:
            # Tustin PI: I[k+1] = I[k] + Ki Ts/2 (e[k] + e[k+1]) written as the usual recursion
            e = r - ym
            Tc = digital_Ts
            if e_prev is None:
                e_prev = e
            integ += Ki * Tc / 2 * (e + e_prev)
            u = Kp * (b * r - ym) + integ
            v = min(max(u, lo), hi)
            integ += (v - u) * Tc / Tt
            e_prev = e
            u_held = v
            v = u_held
        else:
            v = u_held
        if i % per == 0:
            y_out[k], u_out[k] = ym, v
        buf.append(v - u0)
        x = Phi @ x + Gam * buf.pop(0)
    return y_out, u_out
