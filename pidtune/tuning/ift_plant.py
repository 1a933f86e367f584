"""``ift --set mode=plant``: iterative feedback tuning on a real loop, one experiment at a time.

Each call is one step of the loop below; the state travels in the document of the
previous call (its ``controller.design``: gains, iterations, the experiment expected
next), the logged experiment(s) of this step come in ``experiment`` as arrays (a
:class:`PlantLog`, or a mapping with ``t, r, y, u``; in deviation from the operating
point, sampled at the design's Ts), and the reference of the next experiment goes out
in the controller's ``design.next.signal`` (the samples r(k Ts), k = 0..samples - 1;
:func:`next_reference` reads it):

1. no experiment yet: the normal experiment's reference, a setpoint step, with the
   starting gains (``start``, or the SIMC tune of the model);
2. ``experiment=normal``: J of the normal experiment is recorded as an iteration; if it
   did not decrease, IFT stops (``status: converged``, no next experiment) and the best
   gains are kept; otherwise the gradient experiment's reference r - y1 is next;
3. ``experiment=[normal, gradient]``: the Gauss-Newton update of
   :func:`pidtune.tuning.ift_core.ift_update`, and the next normal experiment's reference.

The method reads and writes no file: ``pidtune tune`` (:func:`pidtune.tuning.tune_files.tune_files`)
reads ``--set experiment=log.csv`` into a :class:`PlantLog` and writes ``design.next.signal``
to ``--set reference=FILE.csv``.

Examples
--------
One iteration from Python, the loop run by the caller (``run_on_the_loop`` is yours)::

    from pidtune.tuning.api import tune_document
    state = tune_document({"model": {...}}, "ift", options={"mode": "plant"})
    t, r = next_reference(state)
    y, u = run_on_the_loop(t, r)                  # with state's gains
    state = tune_document(state, "ift", options={"experiment": {"t": t, "r": r, "y": y, "u": u}})
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from ..errors import DataError, DocumentError, OptionError
from .ift_core import IFTSetup, criterion, design_controller, ift_update, setup_of, start_of, target_of, target_response

__all__ = ["PlantLog", "plant_logs", "next_reference", "plant_iteration"]

#: the keys a mapping may give each signal of a log under
_KEYS = {"t": ("t", "time"), "r": ("r", "setpoint"), "y": ("y", "output"), "u": ("u", "input")}
_ROLES = {"t": "time", "r": "setpoint", "y": "output", "u": "input"}


@dataclass
class PlantLog:
    """One experiment logged on the loop: time t (s), reference r, output y and input u.

    ``name`` says where it came from (a file name, or what the caller calls it), ``where(i)``
    the place of sample i in that source (e.g. ``line 27``), ``columns`` the column of each
    signal (t, r, y, u): all three only shape the error messages and the document.
    """

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray
    name: str = "experiment"
    where: Callable[[int], str] | None = None
    columns: dict | None = None

    @classmethod
    def of(cls, value, name: str) -> "PlantLog":
        """A :class:`PlantLog` from itself or from a mapping (a dict, a DataFrame) with t, r, y, u."""
        if isinstance(value, PlantLog):
            return value
        if isinstance(value, (str, bytes)) or hasattr(value, "__fspath__"):
            raise OptionError(f"option 'experiment' of method 'ift': {str(value)!r} is a file name; the method "
                              f"takes the logged experiment as arrays (a PlantLog or {{t, r, y, u}}): pidtune tune "
                              f"reads the file (in Python: pidtune.tuning.tune_files.tune_files)")
        if not (isinstance(value, Mapping) or hasattr(value, "columns")):
            raise OptionError(f"option 'experiment' of method 'ift': expected a logged experiment {{t, r, y, u}} "
                              f"of arrays, got {type(value).__name__}")
        arrays = {}
        for key, names in _KEYS.items():
            found = next((k for k in names if k in value), None)
            if found is None:
                raise OptionError(f"option 'experiment' of method 'ift': {name} has no {key!r} "
                                  f"({_ROLES[key]}); give t, r, y and u")
            arrays[key] = value[found]
        return cls(**arrays, name=str(value["name"]) if "name" in value else name)

    def at(self, i: int) -> str:
        return f"{self.name}: {self.where(i)}" if self.where is not None else f"{self.name}: sample {i}"

    def column(self, key: str) -> str:
        return repr((self.columns or {}).get(_ROLES[key], _ROLES[key]))

    def first(self, setup: IFTSetup) -> dict:
        """The first N + 1 samples as arrays t (from 0), r, y, u, checked against the design's N and Ts."""
        n = setup.N + 1
        arrays = {}
        for key in _KEYS:
            try:
                a = np.asarray(getattr(self, key), dtype=float)
            except (TypeError, ValueError):
                raise OptionError(f"option 'experiment' of method 'ift': {self.name}: {key} is not an array "
                                  f"of numbers") from None
            if a.ndim != 1:
                raise OptionError(f"option 'experiment' of method 'ift': {self.name}: {key} must be one "
                                  f"signal (1-D), got shape {a.shape}")
            arrays[key] = a
        size = min(a.size for a in arrays.values())
        if size < n:
            raise DataError(f"{self.name}: {size} samples, the experiment needs {n} (N = {setup.N} at "
                            f"Ts = {setup.Ts:g} s); log the whole reference")
        arrays = {k: a[:n] for k, a in arrays.items()}
        for key, a in arrays.items():
            bad = ~np.isfinite(a)
            if bad.any():
                i = int(np.argmax(bad))
                raise DataError(f"{self.at(i)}, column {self.column(key)}: {a[i]} is not a number; "
                                f"repair the log")
        t = arrays["t"] - arrays["t"][0]
        off = np.abs(np.diff(t) - setup.Ts) > 1e-3 * setup.Ts
        if off.any():
            i = int(np.argmax(off)) + 1
            raise DataError(f"{self.at(i)}, column {self.column('t')}: a time step of {t[i] - t[i - 1]:g} s; the "
                            f"experiment must be sampled every Ts = {setup.Ts:g} s (the design's sample_time)")
        return {**arrays, "t": t, "name": self.name}


def plant_logs(value) -> list[PlantLog]:
    """``experiment`` as 0, 1 (normal) or 2 (normal, gradient) :class:`PlantLog`s."""
    if value is None:
        return []
    one = isinstance(value, (PlantLog, Mapping, str, bytes)) or hasattr(value, "columns")
    items = [value] if one else list(value)
    if len(items) > 2:
        raise OptionError("option 'experiment' of method 'ift': give the normal experiment's log, or the "
                          "normal and the gradient experiment's logs, e.g. --set experiment=[log1.csv,log2.csv]")
    names = ("the normal experiment", "the gradient experiment")
    return [PlantLog.of(v, names[i]) for i, v in enumerate(items)]


def next_reference(doc: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """``(t, r)`` of the next experiment from a document (or a controller section) of ``ift`` on the plant.

    None when IFT has converged (no experiment is next) or the signal is not there.
    """
    ctrl = doc.get("controller", doc) if isinstance(doc, dict) else {}
    nxt = ((ctrl or {}).get("design") or {}).get("next")
    if not isinstance(nxt, dict) or nxt.get("signal") is None:
        return None
    r = np.asarray(nxt["signal"], dtype=float)
    return np.arange(r.size) * float(nxt["sample_time"]), r


def _state(opts) -> dict | None:
    doc = opts.extra.get("document") or {}
    ctrl = doc.get("controller")
    if isinstance(ctrl, dict) and ctrl.get("method") == "ift":
        design = ctrl.get("design") or {}
        if design.get("mode") == "plant":
            return {"gains": ctrl.get("gains") or {}, **design}
    return None


def _resume(state: dict):
    """``(target, setup, gains, iterations, expected)`` from the previous call's design."""
    try:
        target = (float(state["target"]["T"]), float(state["target"]["L"]))
        Ts, N, lam = float(state["sample_time"]), int(state["samples"]), float(state.get("lambda", 0.0))
        step = float(state["step"])
        rho = np.array([float(state["gains"][k]) for k in ("Kp", "Ki", "Kd")])
    except (KeyError, TypeError, ValueError) as exc:
        raise DocumentError(f"controller.design: the IFT state of the previous call is incomplete ({exc}); "
                            f"start again with --set mode=plant") from None
    t = np.arange(N + 1) * Ts
    setup = IFTSetup(Ts=Ts, N=N, step=step, yd=target_response(*target, t, np.full(N + 1, step)), lam=lam)
    return target, setup, rho, list(state.get("iterations") or []), (state.get("next") or {}).get("experiment",
                                                                                                     "normal")


def plant_iteration(model, opts):
    """One step of IFT on the plant (module docstring); reads no file, writes none."""
    logs = plant_logs(opts.experiment)
    state = _state(opts)
    if state is None:
        target = target_of(model, opts)
        setup = setup_of(model, opts, target)
        rho, history, expected = start_of(model, opts), [], "normal"
    else:
        target, setup, rho, history, expected = _resume(state)
    status, next_kind = "running", "normal"
    if len(logs) == 0:
        r_next = setup.r
    elif len(logs) == 1:
        if expected == "gradient":
            raise OptionError("option 'experiment' of method 'ift': the gradient experiment is next; give the "
                              "normal and the gradient logs, e.g. --set experiment=[log1.csv,log2.csv]")
        exp = logs[0].first(setup)
        J = criterion(IFTSetup(setup.Ts, setup.N, setup.step, target_response(*target, exp["t"], exp["r"]),
                               setup.lam), exp["y"], exp["u"])
        best = min((h["J"] for h in history), default=math.inf)
        history.append({"iteration": len(history), "J": J, "gains": dict(zip(("Kp", "Ki", "Kd"), map(float, rho))),
                        "log": exp["name"]})
        if J >= best:
            history[-1]["note"] = "J did not decrease: stopped, the gains of the lowest J are kept"
            kept = min(history, key=lambda h: h["J"])
            rho = np.array([kept["gains"][k] for k in ("Kp", "Ki", "Kd")])
            status, next_kind, r_next = "converged", None, None
        else:
            next_kind, r_next = "gradient", exp["r"] - exp["y"]
    else:
        if expected != "gradient":
            raise OptionError("option 'experiment' of method 'ift': the normal experiment is next; give its "
                              "log alone, e.g. --set experiment=log1.csv")
        normal, gradient = (log.first(setup) for log in logs)
        yd = target_response(*target, normal["t"], normal["r"])
        rho, _ = ift_update(IFTSetup(setup.Ts, setup.N, setup.step, yd, setup.lam), rho,
                            normal["y"], normal["u"], gradient["y"], gradient["u"], opts.gamma)
        r_next = setup.r
    nxt = None
    if next_kind is not None:
        nxt = {"experiment": next_kind, "samples": setup.N + 1, "sample_time": setup.Ts,
               **({"reference": str(opts.reference)} if opts.reference else {}),
               "signal": [float(x) for x in r_next]}
    extra = {"mode": "plant", "status": status, "step": setup.step, "gamma": opts.gamma, "next": nxt,
             "experiments": "logged on the plant (deviation from the operating point)"}
    return design_controller(rho, setup, target, history, extra)
