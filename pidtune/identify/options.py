"""The options of an identification, from the command line, a spec or a batch manifest,
checked in one place (:func:`identify_options`).

What is known about each log (``u_before``, ``y_before``, ``step_time``, ``window``) is
given once for every log or once per log, in the order of the logs; ``exclude``
intervals apply to every log. Times are in each log's own time (:attr:`Experiment.t0`).
An interval is ``"T0:T1"`` (either end may be left open: ``"600:"``) or a pair
``[T0, T1]``.

Examples
--------
>>> opts = identify_options(2, model="fopdt", u_before=[0, 10], window="0:800")
>>> opts.for_log(1)["u_before"], opts.for_log(1)["window"]
(10.0, (0.0, 800.0))
>>> parse_interval("600:", "--window")
(600.0, inf)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from ..errors import OptionError

__all__ = ["IdentifyOptions", "identify_options", "parse_interval", "MIN_FIT", "INITIAL", "LOSSES",
           "PER_LOG"]

#: Default min_fit: a model explaining less than half of the output's variation is no model.
MIN_FIT = 50.0
INITIAL = ("zero", "estimate")
LOSSES = ("l2", "huber")
KINDS = ("auto", "step", "relay")
TIME_UNITS = ("auto", "s", "ms", "min", "h")
#: Options given once for every log or once per log.
PER_LOG = ("u_before", "y_before", "step_time", "window")


@dataclass
class IdentifyOptions:
    """Everything ``pidtune identify`` was told, checked; per-log values as lists."""

    n_logs: int = 1
    model: str = "fopdt"
    kind: str = "auto"
    delay: bool = True
    columns: dict = field(default_factory=dict)
    time_unit: str = "auto"
    sep: str | None = None
    decimal: str | None = None
    header: bool = True
    names: list | None = None
    u_before: list = field(default_factory=list)
    y_before: list = field(default_factory=list)
    step_time: list = field(default_factory=list)
    window: list = field(default_factory=list)
    exclude: list = field(default_factory=list)
    initial: str = "zero"
    outliers: bool = False
    loss: str = "l2"
    min_fit: float = MIN_FIT
    exclude_clipped: bool = False
    validate: str | None = None

    def for_log(self, j: int) -> dict:
        """What is known about log ``j``: ``{u_before, y_before, step_time, window}``."""
        return {k: getattr(self, k)[j] for k in PER_LOG}

    def reader(self) -> dict:
        """Keyword arguments of :func:`pidtune.experiment.load_experiment` (the dialect)."""
        cols = self.columns
        return {"time": cols.get("time"), "input": cols.get("input"), "output": cols.get("output"),
                "time_unit": self.time_unit, "sep": self.sep, "decimal": self.decimal,
                "header": self.header, "names": self.names}

    def step_only(self) -> list[str]:
        """The options given that only a step-test fit uses (not a relay analysis)."""
        given = [k for k in PER_LOG if any(v is not None for v in getattr(self, k))]
        given += ["exclude"] if self.exclude else []
        given += [k for k, default in (("initial", "zero"), ("outliers", False), ("loss", "l2"))
                  if getattr(self, k) != default]
        return given

    def provenance(self) -> dict:
        """The options as the document records them: the model and kind, and every other
        option that differs from its default."""
        out = {"model": self.model, "kind": self.kind, "delay": self.delay,
               "time_unit": self.time_unit}
        defaults = IdentifyOptions()
        for f in fields(self):
            if f.name in out or f.name == "n_logs":
                continue
            value = getattr(self, f.name)
            if f.name in PER_LOG:
                if all(v is None for v in value):
                    continue
                value = [list(v) if isinstance(v, tuple) else v for v in value]
                value = value[0] if self.n_logs == 1 else value
            elif f.name == "exclude":
                value = [list(v) for v in value]
            if value != getattr(defaults, f.name) and value not in ({}, []):
                out[f.name] = value
        return out


def _number(value, what: str) -> float:
    if isinstance(value, bool):
        raise OptionError(f"{what} {value!r}: give a number")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"{what} {value!r}: give a number") from None
    if not math.isfinite(x):
        raise OptionError(f"{what} {value!r}: give a finite number")
    return x


def parse_interval(value, what: str) -> tuple[float, float]:
    """``"T0:T1"`` or ``[T0, T1]`` as ``(T0, T1)``; an empty end of the text is open."""
    if isinstance(value, str):
        parts = value.split(":")
        if len(parts) != 2:
            raise OptionError(f"{what} {value!r}: give T0:T1 (seconds in the log's time, e.g. "
                              f"100:600, or 600: for everything from 600 s on)")
        lo = -math.inf if not parts[0].strip() else _number(parts[0], what)
        hi = math.inf if not parts[1].strip() else _number(parts[1], what)
    elif isinstance(value, (list, tuple)) and len(value) == 2:
        lo, hi = (_number(v, what) for v in value)
    else:
        raise OptionError(f"{what} {value!r}: give T0:T1 or a pair [T0, T1]")
    if not hi > lo:
        raise OptionError(f"{what} {value!r}: the interval is empty (need T0 < T1)")
    return lo, hi


def _per_log(value, n: int, what: str, convert) -> list:
    """``value`` (None, one value, or one per log) as a list of ``n`` converted values."""
    if value is None:
        return [None] * n
    many = isinstance(value, (list, tuple)) and not (what.endswith("window") and _is_pair(value))
    items = list(value) if many else [value]
    if not items:
        return [None] * n
    if len(items) not in (1, n):
        raise OptionError(f"{what} is given {len(items)} times for {n} log{'s' if n > 1 else ''}: "
                          f"give it once (every log) or once per log, in the order of the logs")
    out = [None if v is None else convert(v) for v in items]
    return out * n if len(out) == 1 else out


def _is_pair(value) -> bool:
    return len(value) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)


def _choice(value, choices, what: str) -> str:
    if value not in choices:
        raise OptionError(f"{what} {value!r}: use one of {', '.join(choices)}")
    return value


def identify_options(n_logs: int = 1, *, prefix: str = "--", **given) -> IdentifyOptions:
    """Check ``given`` (the keys of :class:`IdentifyOptions`, values as a spec or the command
    line gives them) and return the options for ``n_logs`` logs.

    ``prefix`` spells the option in messages (``--`` for the command line: ``--u-before``;
    ``"identify."`` for a spec: ``identify.u_before``).
    """
    from ..models import parse_structure

    def name(key: str) -> str:
        return prefix + (key.replace("_", "-") if prefix == "--" else key)

    known = {f.name for f in fields(IdentifyOptions)} - {"n_logs"}
    unknown = sorted(set(given) - known)
    if unknown:
        raise OptionError(f"unknown identify option {unknown[0]!r}; allowed: {', '.join(sorted(known))}")
    given = {k: v for k, v in given.items() if v is not None}
    opts = IdentifyOptions(n_logs=n_logs)
    opts.model = str(given.get("model", opts.model))
    parse_structure(opts.model)                  # an unknown structure fails before any work
    opts.kind = _choice(given.get("kind", opts.kind), KINDS, name("kind"))
    opts.time_unit = _choice(given.get("time_unit", opts.time_unit), TIME_UNITS, name("time_unit"))
    opts.initial = _choice(given.get("initial", opts.initial), INITIAL, name("initial"))
    opts.loss = _choice(given.get("loss", opts.loss), LOSSES, name("loss"))
    for key in ("delay", "header", "outliers", "exclude_clipped"):
        if key in given:
            if not isinstance(given[key], bool):
                raise OptionError(f"{name(key)} {given[key]!r}: give true or false")
            setattr(opts, key, given[key])
    opts.columns = {k: str(v) for k, v in (given.get("columns") or {}).items() if v}
    for key in ("sep", "decimal", "validate"):
        if key in given:
            setattr(opts, key, str(given[key]))
    if "names" in given:
        names = given["names"]
        opts.names = [s.strip() for s in names.split(",")] if isinstance(names, str) else [str(s) for s in names]
    if "min_fit" in given:
        mf = given["min_fit"]
        if isinstance(mf, bool) or not isinstance(mf, (int, float)) or not math.isfinite(mf) or mf > 100:
            raise OptionError(f"{name('min_fit')} {mf!r}: give a percentage <= 100 (default {MIN_FIT:g})")
        opts.min_fit = float(mf)
    for key in ("u_before", "y_before", "step_time"):
        setattr(opts, key, _per_log(given.get(key), n_logs, name(key), lambda v, k=key: _number(v, name(k))))
    opts.window = _per_log(given.get("window"), n_logs, name("window"),
                           lambda v: parse_interval(v, name("window")))
    exclude = given.get("exclude") or []
    if isinstance(exclude, str) or (isinstance(exclude, (list, tuple)) and _is_pair(exclude)):
        exclude = [exclude]
    opts.exclude = [parse_interval(v, name("exclude")) for v in exclude]
    if any(s is not None for s in opts.step_time):
        missing = [j for j, (s, u) in enumerate(zip(opts.step_time, opts.u_before)) if s is not None and u is None]
        if missing:
            raise OptionError(f"{name('step_time')} needs {name('u_before')}: the input level before "
                              f"the step")
    return opts
