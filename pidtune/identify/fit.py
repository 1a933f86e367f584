"""Fitting a model to logged records: starts, coarse iterations, the exact polish.

:func:`fit_model` fits a structure of DESIGN.md §3 to a record, :func:`fit_records` one
model to several, by bounded Gauss-Newton on the output error (:mod:`.gauss_newton`) with
exact ZOH simulation on any sampling (:mod:`pidtune.lti.zoh`), from starts that solve the
linear parameters over a grid (:mod:`.starts`). The offsets are estimated with the
dynamics: y = y0 + G (u - u0) (+ the free response of an estimated initial state), with u0
the input level of the rest state — given (``u_before``), the level before the first step,
or a free parameter (the balancing input) for integrating structures. What is known about
the experiment (levels before the log, an earlier step, the initial state, windows,
exclusions) is a :class:`~.record.Record` (:mod:`.record`); robust fits (Huber loss,
spikes, dropouts) are in :mod:`.robust`; warnings on the model in :mod:`.diagnostics`.

The stages (:class:`Fitter`), each a bounded Gauss-Newton run on a
:class:`~.problem.Problem`:

1. starts (:mod:`.starts`) on uniform copies of at most 4000 samples;
2. iterations on uniform copies of 20,000 samples (then 200,000, ... while shorter than a
   fifth of the record) when the record is longer than 40,000 samples, or on one of
   20,000 when it is irregularly sampled (its simulation is exact but slower);
3. the polish on the exact record, from next to the optimum (forward differences when
   a coarse stage ran: half the simulations per Jacobian, the same fixed point). Its
   first step uses the last coarse Jacobian interpolated to the record (no simulation);
   every later Jacobian is computed on the record, and convergence is judged only on
   those (:func:`~.gauss_newton.gauss_newton`). On uniform records (at rest before the
   log) the polish never forms the Jacobian: each point's residual, J^T J and J^T r come
   from one pass over the record with the simulations side by side a block at a time
   (:meth:`~.problem.Problem.gram`). A regular 1e7-sample log takes three passes: the
   residual at the start (with the interpolated columns), then the residual and the two
   forward differences at each of the two points the steps reach, the second judged
   converged on its own Jacobian.

A parameter whose Jacobian column is zero at the start (the delay of a log whose input
never moves) is held and reported as not identifiable. Robust fits (``loss="huber"``,
``outliers=True``) wrap this in :mod:`.robust`.

Examples
--------
>>> import numpy as np
>>> from pidtune.lti.models import Model
>>> from pidtune.lti.zoh import simulate
>>> t = np.arange(0, 60, 0.1); u = (t >= 5).astype(float)
>>> y = 20 + simulate(Model("fopdt", {"K": 2, "T": 5, "L": 1.37}), t, u)
>>> res = fit_model(t, u, y, "fopdt")
>>> [round(float(v), 6) for v in res.model.theta()], res.converged, res.at_bound
([2.0, 5.0, 1.37], True, [])
"""
from __future__ import annotations

import time
from dataclasses import replace
from functools import lru_cache
from typing import Callable

import numpy as np

from ..errors import DataError, OptionError
from ..lti import structures as registry
from ..lti.models import Model
from ..lti.zoh import simulate
from .gauss_newton import gauss_newton, timed
from .problem import Problem
from .record import Prepared, Record, prepare
from .result import FitResult, build_result, fit_percent
from .robust import dropout_notes, find_dropouts, huber_covariance_factor, irls, listed_exclusions, remove_spikes
from .starts import (coarse, first_order_lag, linear_solve, param_scale, scan, step_info, svf_start, tf_denominators,
                     tf_scan)

__all__ = ["fit_model", "fit_records", "validate_model", "identify_experiment", "LOSSES", "Fitter", "FitStopped"]

_COARSE = 20_000
_SCAN = 4000
_COARSE_ABOVE = 40_000
#: Relative effect below which a parameter is held as not identifiable.
NO_EFFECT = 1e-9


class FitStopped(Exception):
    """A fit ended by its watch (:class:`Fitter`): the reason is the message (a candidate of a
    model selection that can no longer be chosen)."""


def _info(p: Prepared):
    """Step information of a record, with the rest level before the log as a first sample."""
    t, u, y = p.t, p.u, p.y
    if not np.all(p.weight > 0):                   # fill samples out of the cost
        keep = np.flatnonzero(p.weight > 0)
        y = np.interp(np.arange(y.size), keep, y[keep])
    if p.u0 is not None and not p.pre_first and p.u0 != u[0]:
        y_rest = p.y0 if p.y0 is not None else y[0]
        t, u, y = np.r_[t[0], t], np.r_[p.u0, u], np.r_[y_rest, y]
    return step_info(t, u, y)


def interpolated_jacobian(coarse: Problem, res, fine: Problem, x) -> np.ndarray | None:
    """The Jacobian of ``fine`` at ``x`` from a coarse stage's (``res.jacobian``, on a
    uniform copy of each record): the columns of simulated parameters interpolated in
    time, the linear ones (gain, offsets, initial states) exact. For the first step of the
    polish only: it saves the two simulations of the record a difference Jacobian costs
    (the polish computes every later one). None when the records carry weights other than
    1 (a masked sample's row is zero in one and not in the other)."""
    if not (all(coarse.unit_w) and all(fine.unit_w)) or res.jacobian.shape[1] != x.size:
        return None
    J = np.empty((int(fine.offsets_at[-1]), x.size), order="F")
    linear = fine.linear_columns()
    for i in range(x.size):
        if i in linear:
            linear[i](x, None, out=J[:, i])
            continue
        for j, (pc, pf) in enumerate(zip(coarse.preps, fine.preps)):
            col = res.jacobian[coarse.offsets_at[j]:coarse.offsets_at[j + 1], i]
            _interp_into(J[fine.offsets_at[j]:fine.offsets_at[j + 1], i], pf, pc, col)
    return J


def interpolated_rows(coarse: Problem, res, fine: Problem):
    """:func:`interpolated_jacobian` a block of rows at a time, for :meth:`Problem.gram`:
    ``rows(j, i, k0, k1)``, rows k0..k1 of record j of column i (the same numbers as the
    whole column's); None when the records carry weights other than 1."""
    if not (all(coarse.unit_w) and all(fine.unit_w)):
        return None

    def rows(j: int, i: int, k0: int, k1: int) -> np.ndarray:
        pf, pc = fine.preps[j], coarse.preps[j]
        col = res.jacobian[coarse.offsets_at[j]:coarse.offsets_at[j + 1], i]
        k = _subsampling(pf, pc)
        if k is None:
            return np.interp(pf.t[k0:k1], pc.t, col)
        # the coarse intervals over rows k0..k1, each k fine rows: slope times offset plus
        # left value, by broadcasting (the arithmetic of _interp_into, block by block)
        c0, c1 = k0 // k, min(-(-k1 // k), pc.n - 1)
        out = np.empty((c1 - c0 + 1) * k)
        grid = out[:(c1 - c0) * k].reshape(c1 - c0, k)
        np.multiply(((col[c0 + 1:c1 + 1] - col[c0:c1]) / k)[:, None], offsets(k)[None, :], out=grid)
        grid += col[c0:c1, None]
        out[(c1 - c0) * k:] = col[-1]              # flat after the last coarse sample, as interp
        return out[k0 - c0 * k:k1 - c0 * k]
    return rows


@lru_cache(maxsize=8)
def offsets(k: int) -> np.ndarray:
    """0, 1, ..., k - 1 as floats: a fine row's offset within its coarse interval."""
    out = np.arange(k, dtype=float)
    out.flags.writeable = False
    return out


def _subsampling(pf: Prepared, pc: Prepared) -> int | None:
    """k when the coarse record ``pc`` is every k-th sample of the uniform ``pf``, else None."""
    k = int(round((pc.t[1] - pc.t[0]) / pf.Ts)) if pf.Ts and pc.n > 1 else 0
    m = pc.n
    if k < 1 or m != -(-pf.n // k) or pc.t[-1] != pf.t[(m - 1) * k]:
        return None
    return k


def _interp_into(out: np.ndarray, pf: Prepared, pc: Prepared, col: np.ndarray) -> None:
    """``out = interp(pf.t, pc.t, col)``; by blocks of k when pc is every k-th sample of a
    uniform pf (a binary search per sample of a 1e7-sample record costs a second)."""
    k = _subsampling(pf, pc)
    if k is None:
        out[:] = np.interp(pf.t, pc.t, col)
        return
    full = pc.n - 1                                 # blocks of k samples with a right neighbour
    block = out[:full * k].reshape(full, k)
    np.multiply(((col[1:] - col[:-1]) / k)[:, None], offsets(k)[None, :], out=block)
    block += col[:-1, None]
    out[full * k:] = col[-1]                     # flat after the last coarse sample, as interp


def _data_scales(problem: Problem) -> tuple[float, float]:
    """``(std of y in the cost, range of u)`` over a problem's records, computed once (each is
    a few passes over a long record)."""
    if problem.data_scales is None:
        parts = [p.y if bool(np.all(p.weight > 0)) else p.y[p.weight > 0] for p in problem.preps]
        ys = float(np.std(parts[0] if len(parts) == 1 else np.concatenate(parts)))
        us = max(float(np.max(p.u)) for p in problem.preps) - min(float(np.min(p.u)) for p in problem.preps)
        problem.data_scales = (max(ys, 1e-9), max(us, 1e-9))
    return problem.data_scales


class Fitter:
    """One structure, several prepared records: the stages of the module docstring.

    ``watch`` (a model selection's, :class:`pidtune.identify.contest.Watch`) is told the end
    of every run (``solved(problem, result)``) and may end a run of the stages
    (``stop(problem, state, fine)``, the Gauss-Newton ``stop`` callback with the problem and
    whether it is the exact records'): a stopped start is left out of the starts, a stopped
    stage ends the fit (:class:`FitStopped`). ``noise_floor``: see
    :func:`~.gauss_newton.gauss_newton`.
    """

    def __init__(self, structure: str, preps: list[Prepared], delay: bool = True,
                 max_iter: int = 100, progress: Callable[[dict], None] | None = None,
                 coarse: int | None = None, watch=None, noise_floor: float = 0.0):
        self.record = registry.structure(structure)
        if not self.record.estimable:
            raise DataError(f"an {self.record.name} model cannot be estimated here: choose a named structure "
                            f"or tf:NP,NZ")
        self.structure = self.record.name
        self.coarse_size = coarse
        self.delay, self.max_iter = delay, max_iter
        self.progress = progress
        self.watch, self.noise_floor = watch, noise_floor
        self.t0 = time.perf_counter()
        self.integrating = self.record.integrating
        self.set_records(preps)

    def set_records(self, preps: list[Prepared]) -> None:
        self.preps = preps
        self.infos = [_info(p) for p in preps]
        self.u0_start = [p.u0 if p.u0 is not None else (float(p.u[0]) if p.pre_first else i.u0)
                         for p, i in zip(preps, self.infos)]
        for j, p in enumerate(preps):
            if p.record.u0_start is not None and p.u0 is None:
                self.u0_start[j] = float(p.record.u0_start)
        p0 = preps[0]
        self.Ts = p0.Ts if p0.Ts is not None else float(np.median(np.diff(p0.t)[np.diff(p0.t) > 0]))
        self.fine = Problem(self.structure, preps, self.delay, self.u0_start)
        needs = [p.Ts is None or p.n > _COARSE_ABOVE for p in preps]
        # Uniform copies of 20,000, 200,000, ... samples, each stage starting the next
        # close to its optimum, so the exact record needs few (costly) iterations.
        # ``coarse`` (screening many structures) asks for a first copy of that size on
        # records more than twice as long.
        self.levels = []
        size = _COARSE
        if self.coarse_size and any(p.n > 2 * self.coarse_size for p in preps):
            size = min(size, int(self.coarse_size))
            needs = [True]
        if any(needs):
            longest = max(p.n for p in preps)
            while True:
                self.levels.append(Problem(self.structure, [coarse(p, size) for p in preps],
                                           self.delay, self.u0_start))
                size *= 10
                if size * 5 > longest or any(p.Ts is None for p in preps):
                    break
        self.coarse = self.levels[0] if self.levels else None
        small = [coarse(p, _SCAN) for p in preps]
        self.scan_problem = Problem(self.structure, small, self.delay, self.u0_start)
        # graphical estimates (a moving average over the step) on the small copies
        self.scan_infos = [_info(p) for p in small]

    # -- one Gauss-Newton run ----------------------------------------------------------------
    def scale(self, problem: Problem, x) -> np.ndarray:
        model = problem.model(x)
        dyn = param_scale(self.record, model.theta(), self.Ts)[problem.free]
        ys, us = _data_scales(problem)
        times = [v for n, v in zip(problem.names, model.theta()) if n in self.record.time_constants]
        t_typ = max(times + [self.Ts])
        out = list(dyn)
        for lab in problem.labels[problem.n_dyn:]:
            if lab.startswith("u0"):
                out.append(us)
            elif lab.startswith("x0"):
                order = 0 if lab.endswith(":y") else (1 if lab.endswith("dy/dt") else int(lab.split(":d")[1][0]))
                out.append(ys / t_typ ** order)
            else:
                out.append(ys)
        return np.array(out)

    def solve(self, problem: Problem, x0, iters: int, forward: bool = False, stage: str = "",
              jacobian0=None, watched: bool = True, streamed: bool = False, given=None):
        """One bounded Gauss-Newton run; parameters without effect at x0 are held. ``watched``:
        the watch may stop it (not a bound probe: its trial is kept only when no worse);
        ``streamed``: each point's Jacobian as its Gram matrix in one pass (:meth:`Problem.gram`)."""
        scale = self.scale(problem, x0)
        fine = problem is self.fine
        stop = (lambda state: self.watch.stop(problem, state, fine)) if watched and self.watch else None
        try:
            res = gauss_newton(problem.residual, x0, problem.lower, problem.upper, scale=scale,
                               linear=problem.linear_columns(), max_iter=iters, forward=forward,
                               no_effect=NO_EFFECT, mu0=1e-6 if forward else 1e-3,
                               jacobian0=jacobian0, noise_floor=self.noise_floor, stop=stop,
                               gram=problem.gram if streamed else None,
                               gram0=(lambda th, steps, skip: problem.gram(th, steps, skip, given))
                               if streamed and given is not None else None,
                               progress=timed(self.progress, self.t0, stage=stage,
                                              structure=self.structure))
        except FloatingPointError as exc:
            raise DataError(f"the {self.structure} model cannot be fitted to this record ({exc}); "
                            f"try another structure or check the log") from exc
        if self.watch is not None:
            self.watch.solved(problem, res)
        return res

    def staged(self, problem: Problem, x0, iters: int, **kw):
        """:meth:`solve` for a stage of the fit: a run the watch stopped ends the fit."""
        res = self.solve(problem, x0, iters, **kw)
        if res.stopped:
            raise FitStopped(res.stopped)
        return res

    # -- starts ------------------------------------------------------------------------------
    def start_point(self, start=None):
        """``x`` of the coarsest problem: from ``start`` (Model or list of Models) or the scans."""
        sp = self.scan_problem
        info = next((i for i in self.scan_infos if i.du != 0), self.scan_infos[0])
        if start is not None:
            cands = []
            for m in (start if isinstance(start, (list, tuple)) else [start]):
                if m.structure == self.structure:
                    cands += self._given(m)
                elif self.record.from_process_fits:
                    cands += tf_scan(self.structure, sp, tf_denominators(self.structure, [m], first_order_lag(m)))
            if not cands:
                raise DataError(f"no usable start for {self.structure} among the given models")
            cands.sort(key=lambda c: c[3])
            return self._refine_best(cands[:4]) if len(cands) > 1 else self._x(cands[0])
        if self.record.from_process_fits:
            return self._tf_start(info)
        polish = self.record.polish_starts
        if polish:
            return self._refine_best(scan(self.structure, sp, info, self.delay, self.Ts, starts=polish))
        return self._x(scan(self.structure, sp, info, self.delay, self.Ts)[0])

    def _given(self, m: Model):
        """A given start model: its dynamics kept, offsets and initial states by least squares."""
        sp = self.scan_problem
        levels0 = [(0.0, self.u0_start[j]) for j in range(len(sp.preps))]
        with np.errstate(all="ignore"):
            comps = sp.components(sp.pack(m, levels0))
            _, levels, etas, cost = linear_solve(sp, comps, [[] for _ in comps], [c[0] for c in comps])
        return [(m, levels, etas, cost)] if np.isfinite(cost) else []

    def _x(self, cand, problem: Problem | None = None):
        model, levels, etas, _ = cand
        return (problem or self.base()).pack(model, levels, etas)

    def base(self) -> Problem:
        return self.coarse or self.fine

    def _refine_best(self, cands):
        """Each start polished by a short run on the coarse problem; the lowest cost wins."""
        prob = self.base()
        best, stopped = None, None
        for c in cands:
            res = self.solve(prob, self._x(c, prob), 40, stage="start")
            if res.stopped:             # this start's valley cannot give a model that is chosen
                stopped = res.stopped
            elif best is None or res.cost < best.cost:
                best = res
        if best is None:
            raise FitStopped(stopped)
        return best.theta

    def _tf_start(self, info):
        """Denominators from fits of the process structures it contains (stable, of no higher
        order and no more zeros: fopdt, then sopdt and sopdt-u from tf:2,0, sopdt-z from
        tf:2,1, whose delay, traded against the zero, differs), SVF and spread-pole starts
        around the first-order fit; the numerator (zeros included) of each candidate solved by
        least squares; the best few polished."""
        order, zeros = self.record.order, self.record.zeros
        process = [r for r in registry.structures()
                   if not r.integrating and r.order <= order and r.zeros <= zeros]
        fits = []
        for rec in process:
            sub = Fitter(rec.name, self.preps, self.delay, 60, self.progress, self.coarse_size)
            sub.t0 = self.t0
            x = sub.start_point()                  # polished when the record says so
            if not rec.polish_starts:
                x = sub.solve(sub.base(), x, 60, stage=f"start {rec.name}").theta
            fits.append(sub.base().model(x))
        spread = next((lag for lag in map(first_order_lag, fits) if lag is not None), None)
        if spread is None:
            raise DataError(f"no start for {self.structure}: no first-order structure is registered")
        T_first, L_first = spread
        dens = tf_denominators(self.structure, fits, spread)
        p0 = self.scan_problem.preps[0]
        for lam in (1.0, 2.0, 4.0):
            y0 = p0.y[p0.weight > 0][0]
            m = svf_start(self.structure, p0.t, p0.u, p0.y, self.u0_start[0], y0,
                          L_first if self.delay else 0.0, lam / T_first)
            if m is not None:
                _, den, L = m.tf()
                dens.append((np.asarray(den) / den[0], L))
        cands = tf_scan(self.structure, self.scan_problem, dens)
        if not cands:
            raise DataError(f"no stable start for {self.structure}: try a lower order or a named structure")
        return self._refine_best(cands[:3])

    # -- the whole fit ---------------------------------------------------------------------
    def run(self, start=None, x0=None):
        """All stages; ``(problem, gn_result)`` on the exact records."""
        x = self.start_point(start) if x0 is None else x0
        last = None
        for k, level in enumerate(self.levels):
            last = self.staged(level, x, self.max_iter, forward=k > 0, stage=f"coarse {level.sizes[0]}")
            x = last.theta
        streamed = last is not None and self.fine.streams
        J0 = None if last is None or streamed else interpolated_jacobian(self.levels[-1], last, self.fine, x)
        given = interpolated_rows(self.levels[-1], last, self.fine) if streamed else None
        res = self.staged(self.fine, x, self.max_iter, forward=self.coarse is not None, stage="exact",
                          jacobian0=J0, streamed=streamed, given=given)
        del J0
        if not res.converged and self.coarse is not None:
            res = self.staged(self.fine, res.theta, self.max_iter, stage="exact")
        return self.fine, self.probe_bounds(self.fine, res)

    def probe_bounds(self, problem: Problem, res):
        """Try each dynamic parameter that sits within its stderr of a bound (or has none) at
        the bound; keep the refit when it is no worse. A second lag running to zero only
        matters at second order (its first-order effect is a delay), so Gauss-Newton creeps
        towards the bound without reaching it; the probe puts it there."""
        from .gauss_newton import gram_covariance
        free = ~res.held & ~res.at_bound
        G = res.gram_of(res.jacobian)
        cov, _ = gram_covariance(G[np.ix_(free, free)], 2 * res.cost, res.residual.size)
        sd = np.full(res.theta.size, np.nan)
        sd[free] = np.sqrt(np.abs(np.diag(cov)))
        for i in range(problem.n_dyn):
            lo = problem.lower[i]
            if not free[i] or not np.isfinite(lo) or problem.labels[i] == "K":
                continue
            gap = res.theta[i] - lo
            if not (np.isnan(sd[i]) or gap < 2 * sd[i]) or gap > 0.05 * max(abs(res.theta[i]), 1e-300) + 1e-6 * self.Ts \
                    and not np.isnan(sd[i]):
                continue
            x = res.theta.copy()
            x[i] = lo
            trial = self.solve(problem, x, self.max_iter, stage="bound probe", watched=False)
            if trial.cost <= res.cost * (1 + 1e-12) + 1e-300 and (trial.converged or not res.converged):
                res = trial
        return res

    def with_weights(self, weights: list[np.ndarray]) -> "Fitter":
        """A copy whose records carry these cost weights (0 drops a sample)."""
        f = Fitter.__new__(Fitter)
        f.__dict__.update(self.__dict__)
        f.set_records([replace(p, weight=w) for p, w in zip(self.preps, weights)])
        return f


LOSSES = ("l2", "huber")


def fit_model(t, u, y, structure: str = "fopdt", delay: bool = True, u0: float | None = None,
              max_iter: int = 100, start: Model | list | None = None, *,
              u_before: float | None = None, y_before: float | None = None,
              step_time: float | None = None, initial: str = "zero", window=None, exclude=(),
              loss: str = "l2", outliers: bool = False, outlier_threshold: float = 5.0,
              progress: Callable[[dict], None] | None = None, weights=None) -> FitResult:
    """Fit ``structure`` to a record by bounded Gauss-Newton on the output error.

    Parameters
    ----------
    t, u, y : array_like
        Time (s, non-decreasing: a repeated time is a step at that instant; irregular
        sampling is simulated exactly), input, output (NaN: missing, left out of the cost).
    structure : str
        A structure of DESIGN.md §3 (not ``ss``).
    delay : bool
        Estimate the delay L (False fixes L = 0).
    u0 : float, optional
        Input level of the initial rest state (default the level before the first step);
        for integrating structures a start value of the estimated balancing input.
    max_iter : int, default 100
        Gauss-Newton iterations allowed in each stage.
    start : Model or list of Model, optional
        Start dynamics instead of the scans (e.g. from a relay analysis); a tf structure
        also takes process models (their denominators).
    u_before, y_before, step_time, initial, window, exclude, weights
        What is known about the experiment: see :class:`Record` (``weights``: per-sample
        cost weights, 0 leaves a sample out, e.g. a clipped output).
    loss : {"l2", "huber"}
        Least squares, or Huber's loss by iteratively reweighted least squares.
    outliers : bool
        Detect isolated spikes in y after a robust fit (more than ``outlier_threshold``
        robust scales) and stuck-output dropouts, exclude them and refit; they are listed
        in ``FitResult.excluded``.
    outlier_threshold : float, default 5.0
        Robust scales (of the residual) beyond which a sample of y counts as a spike.
    progress : callable, optional
        Called after each Gauss-Newton step with ``{"stage", "structure", "iteration",
        "cost", "elapsed"}`` (see :func:`pidtune.progress.terminal_progress`).

    Returns
    -------
    FitResult
        The fitted model with standard errors, offsets, fit percent, cost and covariance,
        warnings and notes.
    """
    integrating = registry.structure(structure).integrating
    u0_hint = None
    if u0 is not None and u_before is None:
        if integrating:
            u0_hint = float(u0)
        else:
            u_before = u0
    rec = Record(t, u, y, u_before=u_before, y_before=y_before, step_time=step_time,
                 initial=initial, window=window, exclude=list(exclude or []), u0_start=u0_hint,
                 weights=weights)
    return fit_records([rec], structure, delay, max_iter=max_iter, start=start, loss=loss,
                       outliers=outliers, outlier_threshold=outlier_threshold, progress=progress)


def _input_notes(preps: list[Prepared]) -> list[str]:
    """Refuse a log whose input never moves (unless the initial state is estimated), or say
    what cannot be identified from it."""
    moves = [bool(np.ptp(p.u) > 0) or (p.u0 is not None and not p.pre_first and p.u0 != p.u[0])
             for p in preps]
    if any(moves):
        return []
    if not any(p.estimate_initial for p in preps):
        raise DataError("the input is constant over the log: give u_before (the input level "
                        "before the log; the step is then at the first sample), step_time (when "
                        "the step happened before the log), or initial='estimate' to fit the "
                        "output from the model's initial state")
    notes = ["the input does not move within the log: the delay L is not identifiable "
             "(no input change shows in the response), the output is fitted from the initial state"]
    if all(p.u0 is None for p in preps):
        notes.append("the input level before the log is not given: the gain K and the output "
                     "offset cannot be told apart (give u_before and y_before)")
    elif all(p.y0 is None for p in preps):
        notes.append("the output level before the log is not given: the gain K and the output "
                     "offset y0 cannot be told apart (give y_before)")
    return notes


def fit_records(records: list[Record], structure: str = "fopdt", delay: bool = True, *,
                max_iter: int = 100, start: Model | list | None = None, loss: str = "l2",
                outliers: bool = False, outlier_threshold: float = 5.0,
                progress: Callable[[dict], None] | None = None,
                coarse: int | None = None, watch=None, noise_floor: float = 0.0) -> FitResult:
    """Fit one model to several records, each with its own offsets (and initial state).

    The dynamics are shared; ``FitResult.experiments`` gives each record's fit percent,
    offsets and initial state, and ``fit_percent`` is over all records together.
    Keyword arguments as in :func:`fit_model`; ``coarse`` runs the starts and first
    iterations on a uniform copy of at most that many samples (records longer than twice
    that), the polish on the exact records (used when screening many structures).

    Parameters
    ----------
    records : list of Record
        The records (:class:`Record`), each with its own offsets and initial state.
    structure : str, default "fopdt"
        A structure of DESIGN.md §3 (not ``ss``).
    delay : bool, default True
        Estimate the delay L (False fixes L = 0).
    max_iter : int, default 100
        Gauss-Newton iterations allowed in each stage.
    start : Model or list of Model, optional
        Start dynamics instead of the scans, as in :func:`fit_model`.
    loss : {"l2", "huber"}, default "l2"
        Least squares, or Huber's loss by iteratively reweighted least squares.
    outliers : bool, default False
        Detect and exclude isolated spikes and stuck-output dropouts, then refit.
    outlier_threshold : float, default 5.0
        Robust scales beyond which a sample of y counts as a spike.
    progress : callable, optional
        Called after each Gauss-Newton step with a dict, as in :func:`fit_model`.
    coarse : int, optional
        At most this many uniform samples for the starts and first iterations (records
        longer than twice that); default None fits the exact records throughout.
    watch : Watch, optional
        A model selection's watch over the candidates (:mod:`~pidtune.identify.contest`): the
        fit raises :class:`FitStopped` when it can no longer win.
    noise_floor : float, default 0.0
        The selection's floor on the residual variance, below which the convergence test does
        not look (a noise-free log converges instead of running to ``max_iter``).

    Returns
    -------
    FitResult
        The shared model, with ``experiments`` (each record's fit percent, offsets, initial
        state) and ``fit_percent`` over all records together.
    """
    if loss not in LOSSES:
        raise OptionError(f"loss={loss!r}: use one of {', '.join(LOSSES)}")
    if not records:
        raise DataError("no record to fit")
    preps = [prepare(r) for r in records]
    warnings, notes = _input_notes(preps), []
    fitter = Fitter(structure, preps, delay, max_iter, progress, coarse, watch, noise_floor)
    excluded = listed_exclusions(preps)
    prob, gn = fitter.run(start)
    s2 = None
    r, J = gn.residual, gn.jacobian
    if loss == "huber" or outliers:
        x, hw, s = irls(fitter, gn.theta)
        if outliers:
            fitter, prob, gn, spike_list, long_runs = remove_spikes(fitter, x, outlier_threshold)
            excluded += spike_list
            warnings += [f"{lr['samples']} consecutive samples from t = {lr['start']:g} deviate from "
                      f"the model by more than {outlier_threshold:g} robust scales: not isolated "
                      f"spikes, not excluded (check the log there)" for lr in long_runs]
            r, J = gn.residual, gn.jacobian
        else:
            prob = fitter.fine
            prob.set_weights([p.weight * w for p, w in zip(prob.preps, hw)])
            gn = fitter.solve(prob, x, fitter.max_iter, stage="huber")
            masks = [p.weight for p in prob.preps]
            J, r, s2 = huber_covariance_factor(prob, gn.theta, masks, s, fitter.scale(prob, gn.theta))
    drops, fitter, prob, gn2 = find_dropouts(fitter, prob, gn, outliers)
    if gn2 is not gn:
        gn, r, J = gn2, gn2.residual, gn2.jacobian
    excluded += drops
    drop_warnings, drop_notes = dropout_notes(drops, outliers)
    return build_result(prob, gn.theta, r, J, gn, notes=notes + drop_notes, warnings=warnings + drop_warnings,
                        excluded=excluded, loss=loss, s2=s2)


def validate_model(model: Model, offsets: dict, t, u, y) -> dict:
    """Fit percent of ``model`` on another log: dynamics fixed, the output offset re-solved.

    Parameters
    ----------
    model : Model
        The identified model; its dynamics are kept fixed.
    offsets : dict
        The fit's offsets; ``u0`` is used for an integrating model (default the log's rest input).
    t, u, y : array_like
        Time (s), input and output of the validation log.

    Returns
    -------
    dict
        ``fit_percent``, ``rmse`` (output units), ``samples`` and the ``offsets`` ``{"u0", "y0"}``
        used (y0 re-solved as the mean of y less the simulated response).
    """
    t, u, y = (np.asarray(a, dtype=float) for a in (t, u, y))
    info = step_info(t, u, y)
    u0 = info.u0 if not model.is_integrating() else float(offsets.get("u0", info.u0))
    s = simulate(model, t, u - u0)
    y0 = float(np.mean(y - s))
    yhat = y0 + s
    return {"fit_percent": fit_percent(y, yhat), "rmse": float(np.sqrt(np.mean((y - yhat) ** 2))),
            "samples": int(y.size), "offsets": {"u0": u0, "y0": y0}}


def identify_experiment(exp, structure: str = "fopdt", delay: bool = True) -> dict:
    """Fit ``structure`` to a loaded :class:`~pidtune.io.experiment.Experiment`; the ``model`` section.

    Parameters
    ----------
    exp : Experiment
        A loaded log (:class:`~pidtune.io.experiment.Experiment`): its ``t``, ``u``, ``y`` are fitted.
    structure : str, default "fopdt"
        A structure of DESIGN.md §3 (not ``ss``).
    delay : bool, default True
        Estimate the delay L (False fixes L = 0).

    Returns
    -------
    dict
        The document's ``model`` section (DESIGN.md §2) of the fit.
    """
    return fit_model(exp.t, exp.u, exp.y, structure, delay).to_section()
