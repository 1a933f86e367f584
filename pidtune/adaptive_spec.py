"""The ``adaptive`` section of a simulate spec, checked: :class:`AdaptiveProblem`.

Matrices and vectors of the plant and of the reference model, the gains H1, H2, gamma_I
and Gamma of seed 004's law (see :mod:`pidtune.adaptive`), and the run's horizon, output
grid and solver settings. Everything that would make a run impossible or endless (a
horizon of 1e12 periods, a grid of 1e9 rows, entries of 1e300) is refused here, naming
the key, before anything is integrated.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import SpecError

__all__ = ["AdaptiveProblem", "parse_adaptive", "ADAPTIVE_KEYS", "GAMMA_OF"]

#: The Gamma of each adaptive gain matrix (Gamma_P1 adapts K_P1, ...).
GAMMA_OF = {"KP1": "P1", "KD1": "D1", "KP2": "P2", "KD2": "D2"}

#: Keys of the ``adaptive`` section, and of its sub-sections.
ADAPTIVE_KEYS = {
    "case": None, "horizon": None, "sample_time": None, "solver": ("method", "rtol", "atol"),
    "plant": ("A", "B", "C", "x0", "d_i", "d_o"),
    "reference": ("A", "B", "C", "x0", "u"),
    "gains": ("H1", "H2", "gamma_I", "Gamma"),
}
_METHODS = ("LSODA", "RK45", "RK23", "DOP853", "Radau", "BDF")     # scipy.integrate.solve_ivp's
_MAX_SAMPLES = 1_000_000    # rows of the output grid (the CSV: ~250 MB at 15 columns)
_MIN_SAMPLES = 10           # intervals, so that the last 20 % holds a few samples
_MAX_PERIODS = 1e5          # periods of the fastest mode (plant or reference) a run may span
_MAX_ENTRY = 1e12           # largest |entry| of a spec's matrix or vector: products stay far from overflow


@dataclass
class AdaptiveProblem:
    """A checked ``adaptive`` section: plant, reference model, gains and the run's settings."""

    case: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    x0: np.ndarray
    d_i: np.ndarray
    d_o: np.ndarray
    AM: np.ndarray
    BM: np.ndarray
    CM: np.ndarray
    xM0: np.ndarray
    uM: np.ndarray
    H1: np.ndarray
    H2: np.ndarray
    gamma_I: float
    Gamma: dict
    horizon: float
    sample_time: float
    solver: dict = field(default_factory=dict)



def _matrix(value, where: str, shape=None, vector: bool = False) -> np.ndarray:
    try:
        M = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise SpecError(f"{where}: expected {'a list' if vector else 'a matrix (list of rows)'} of numbers") from None
    if vector:
        M = M.reshape(-1) if M.ndim <= 1 else M
        if M.ndim != 1:
            raise SpecError(f"{where}: expected a list of numbers, got an array of shape {M.shape}")
    elif M.ndim != 2:
        raise SpecError(f"{where}: expected a matrix (a list of rows), got an array of shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise SpecError(f"{where}: every entry must be a finite number")
    if M.size and np.max(np.abs(M)) > _MAX_ENTRY:
        raise SpecError(f"{where}: an entry of {np.max(np.abs(M)):.3g} is beyond {_MAX_ENTRY:g} in magnitude; "
                        f"rescale the units")
    if shape is not None and M.shape != tuple(shape):
        raise SpecError(f"{where}: expected shape {tuple(shape)}, got {M.shape}")
    return M


def _square(value, m: int, where: str) -> np.ndarray:
    """A number (times I), a diagonal list or an m x m matrix."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value) * np.eye(m)
    if isinstance(value, (list, tuple)) and all(not isinstance(v, (list, tuple)) for v in value):
        return np.diag(_matrix(value, where, (m,), vector=True))
    return _matrix(value, where, (m, m))


def _mapping(section, where: str, keys) -> dict:
    if not isinstance(section, dict):
        raise SpecError(f"{where}: expected a mapping with keys {', '.join(keys)}")
    unknown = [k for k in section if k not in keys]
    if unknown:
        raise SpecError(f"{where}: unknown key {unknown[0]!r}; allowed keys: {', '.join(keys)}")
    return section


def _required(section: dict, key: str, where: str):
    if section.get(key) is None:
        raise SpecError(f"{where}: {key} is missing")
    return section[key]


def _positive_number(value, where: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpecError(f"{where}: {value!r} is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise SpecError(f"{where}: {value!r} must be a finite number > 0")
    return v


def parse_adaptive(section, where: str = "adaptive") -> AdaptiveProblem:
    """Check the ``adaptive`` section of a spec (keys, shapes, signs) and return the problem."""
    sec = _mapping(section, where, ADAPTIVE_KEYS)
    case = str(_required(sec, "case", where)).upper()
    if case not in ("A", "B"):
        raise SpecError(f"{where}.case: {sec['case']!r}; use A (CB = 0, CAB > 0) or B (CB > 0)")
    pl = _mapping(_required(sec, "plant", where), f"{where}.plant", ADAPTIVE_KEYS["plant"])
    A = _matrix(_required(pl, "A", f"{where}.plant"), f"{where}.plant.A")
    n = A.shape[0]
    A = _matrix(pl["A"], f"{where}.plant.A", (n, n))
    B = _matrix(_required(pl, "B", f"{where}.plant"), f"{where}.plant.B")
    m = B.shape[1]
    B = _matrix(pl["B"], f"{where}.plant.B", (n, m))
    C = _matrix(_required(pl, "C", f"{where}.plant"), f"{where}.plant.C")
    if C.shape != (m, n):
        raise SpecError(f"{where}.plant.C: the plant must be square (as many outputs as inputs, {m}) with "
                        f"{n} states: expected shape {(m, n)}, got {C.shape}")
    vec = {k: _matrix(pl.get(k, np.zeros(size)), f"{where}.plant.{k}", (size,), vector=True)
           for k, size in (("x0", n), ("d_i", n), ("d_o", m))}
    ref = _mapping(_required(sec, "reference", where), f"{where}.reference", ADAPTIVE_KEYS["reference"])
    AM = _matrix(_required(ref, "A", f"{where}.reference"), f"{where}.reference.A")
    nM = AM.shape[0]
    AM = _matrix(ref["A"], f"{where}.reference.A", (nM, nM))
    CM = _matrix(_required(ref, "C", f"{where}.reference"), f"{where}.reference.C", (m, nM))
    uM = _matrix(ref.get("u", [0.0] * m), f"{where}.reference.u", vector=True)
    BM = _matrix(ref.get("B", np.zeros((nM, uM.size))), f"{where}.reference.B", (nM, uM.size))
    xM0 = _matrix(ref.get("x0", np.zeros(nM)), f"{where}.reference.x0", (nM,), vector=True)
    gains = _mapping(_required(sec, "gains", where), f"{where}.gains", ADAPTIVE_KEYS["gains"])
    H1 = _square(_required(gains, "H1", f"{where}.gains"), m, f"{where}.gains.H1")
    H2 = _square(gains.get("H2", 0.0), m, f"{where}.gains.H2")
    _check_h(H1, f"{where}.gains.H1", zero=False)
    _check_h(H2, f"{where}.gains.H2", zero=case == "B")
    Gamma = _gammas(gains.get("Gamma", 1.0), m, f"{where}.gains.Gamma")
    horizon = _positive_number(_required(sec, "horizon", where), f"{where}.horizon")
    _check_horizon(horizon, (A, AM), where)
    ts = _positive_number(sec.get("sample_time", horizon / 5000.0), f"{where}.sample_time")
    intervals = horizon / ts
    if not _MIN_SAMPLES <= intervals <= _MAX_SAMPLES:
        raise SpecError(f"{where}.sample_time: {ts:g} s gives {intervals:.3g} intervals over the horizon "
                        f"{horizon:g} s; give one between horizon/{_MAX_SAMPLES:g} ({horizon / _MAX_SAMPLES:.3g} s) "
                        f"and horizon/{_MIN_SAMPLES} ({horizon / _MIN_SAMPLES:.3g} s)")
    solver = _solver_settings(sec.get("solver"), f"{where}.solver")
    return AdaptiveProblem(case, A, B, C, vec["x0"], vec["d_i"], vec["d_o"], AM, BM, CM, xM0, uM, H1, H2,
                           _positive_number(gains.get("gamma_I", 1.0), f"{where}.gains.gamma_I"), Gamma,
                           horizon, ts, solver)


def _check_horizon(horizon: float, matrices, where: str) -> None:
    """A horizon that spans more than ``_MAX_PERIODS`` periods of the fastest mode is refused.

    Any accurate integrator takes several steps per period of the fastest motion, so such a
    run would not end in a useful time (1e12 s of a 1 rad/s reference is ~1e12 steps).
    """
    omega = max(float(np.max(np.abs(np.linalg.eigvals(M)))) if M.size else 0.0 for M in matrices)
    periods = horizon * omega / (2.0 * math.pi)
    if periods > _MAX_PERIODS:
        raise SpecError(f"{where}.horizon: {horizon:g} s spans {periods:.3g} periods of the fastest mode "
                        f"({omega:.4g} rad/s, of the plant or the reference model); an ODE run needs steps in "
                        f"every one: give at most {_MAX_PERIODS * 2.0 * math.pi / omega:.4g} s")


def _solver_settings(section, where: str) -> dict:
    """``{method, rtol, atol}``: a solve_ivp method and positive tolerances (LSODA, 1e-6, 1e-9 by default)."""
    sec = _mapping(section or {}, where, ADAPTIVE_KEYS["solver"])
    method = str(sec.get("method", "LSODA"))
    if method not in _METHODS:
        raise SpecError(f"{where}.method: {method!r}; use one of {', '.join(_METHODS)}")
    out = {"method": method}
    for key, default in (("rtol", 1e-6), ("atol", 1e-9)):
        out[key] = _positive_number(sec.get(key, default), f"{where}.{key}")
    if out["rtol"] >= 1:
        raise SpecError(f"{where}.rtol: {out['rtol']:g} must be below 1 (a relative tolerance, e.g. 1e-6)")
    return out


def _check_h(H: np.ndarray, where: str, zero: bool) -> None:
    """H1, H2 are diag{h_j} with h_j > 0 (Theorem 1); Case B has H2 = 0 (Corollary 1)."""
    if zero:
        if np.any(H != 0):
            raise SpecError(f"{where}: Case B has H2 = 0 (Corollary 1); leave it out")
        return
    if np.any(H != np.diag(np.diag(H))) or np.any(np.diag(H) <= 0):
        raise SpecError(f"{where}: must be diagonal with positive entries (diag{{h_j}}, h_j > 0), got "
                        f"{H.tolist()}")


def _gammas(value, m: int, where: str) -> dict:
    """Gamma_P1, Gamma_D1, Gamma_P2, Gamma_D2: one value for all, or a mapping; each positive definite."""
    if isinstance(value, dict):
        _mapping(value, where, tuple(GAMMA_OF.values()))
        out = {k: _square(value.get(k, 1.0), m, f"{where}.{k}") for k in GAMMA_OF.values()}
    else:
        out = {k: _square(value, m, where) for k in GAMMA_OF.values()}
    for k, G in out.items():
        if not np.allclose(G, G.T) or np.min(np.linalg.eigvalsh((G + G.T) / 2)) <= 0:
            raise SpecError(f"{where}.{k}: must be symmetric positive definite")
    return out
