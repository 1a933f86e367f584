"""Time in a log: numeric columns in a unit, epoch stamps, ISO 8601 stamps as instants.

:func:`time_column` reads a text time column (numbers with a stray cell, or ISO 8601
stamps, which are read as UTC instants when they carry offsets, so a daylight-saving
switch inside the log is no jump); :func:`seconds_from_first` makes seconds from the
first row and checks that time increases (or repeats where the input changes: a step
logged as two rows); :func:`iso_text` writes a stamp back in the log's own form.

Epoch stamps are recognised by their magnitude and their step: an instant between
2001-09-09 and 2286-11-20 is 1e9 to 1e10 seconds after 1970, so a first stamp of 1e9 to
1e10 is epoch seconds, 1e12 to 1e14 milliseconds, 1e15 to 1e17 microseconds and 1e18 to
1e20 nanoseconds (``Time(ns)`` as TCLab's logger writes it), when the median step in that
unit is a sample time a log can have (1e-7 s to a day). Whole-number stamps are
differenced as integers before they become floats, so nanoseconds since 1970 (beyond
2**53) lose nothing.

:func:`stamp_precision` is the precision the stamps were printed with (their last
significant digit), and :func:`uniform_grid` reads stamps that are uniform to within that
precision (when it is finer than 1e-3 of the sample time) as the uniform grid they print:
ten significant digits at a sample time of 1.33 ms round each stamp by up to 5e-9 s, 4e-6
of the interval.
"""
from __future__ import annotations

from decimal import Decimal

import numpy as np

from ..errors import DataError

__all__ = ["TIME_UNITS", "time_column", "seconds_from_first", "iso_text", "epoch_unit",
           "stamp_precision", "uniform_grid"]

#: --time-unit -> seconds per unit
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9, "min": 60.0, "h": 3600.0}
#: units finer than a second -> units per second: stamps are divided by this (exact for whole
#: numbers of the unit, unlike a product with 1e-3)
_PER_SECOND = {"ms": 1e3, "us": 1e6, "ns": 1e9}
#: first stamps in these ranges are epoch instants in that unit (module docstring)
_EPOCH = {"s": (1e9, 1e10), "ms": (1e12, 1e14), "us": (1e15, 1e17), "ns": (1e18, 1e20)}
_EPOCH_NAMES = {"s": "seconds", "ms": "milliseconds", "us": "microseconds", "ns": "nanoseconds"}
#: the sample times (s) an epoch log can have: the step check of the detection
_SAMPLE_TIMES = (1e-7, 86400.0)
#: stamps looked at for their printed precision
_PRECISION_SAMPLE = 2000
#: relative tolerance of a uniform interval beyond the stamps' precision (float round-off)
_UNIFORM_RTOL = 1e-6
#: stamps printed coarser than this share of the sample time are taken as they are
_GRID_PRECISION = 1e-3
_UTC_OFFSET = r"(?:Z|[+-]\d\d:?\d\d)$"
_UTC_OFFSET_GROUP = r"(Z|[+-]\d\d:?\d\d)$"


def iso_text(first_stamp, seconds: float) -> str:
    """The ISO 8601 text of ``first_stamp`` + ``seconds`` (naive stamps stay naive).

    Parameters
    ----------
    first_stamp : (pandas.Timestamp, bool)
        The first stamp of an ISO time column, in UTC, and whether the column's stamps carry
        UTC offsets (as :func:`time_column` returns it).
    seconds : float
        The time after the first stamp, s.

    Returns
    -------
    str
        ``Timestamp.isoformat()`` of that instant: with ``+00:00`` when the stamps were zoned,
        without an offset when they were naive.
    """
    import pandas as pd

    stamp, zoned = first_stamp
    when = stamp + pd.Timedelta(seconds=float(seconds))
    return (when if zoned else when.tz_localize(None)).isoformat()



def epoch_unit(first: float, step: float) -> str | None:
    """The unit of epoch stamps whose first value is ``first`` and median step ``step``
    (module docstring), or None when they are not epoch stamps.

    Parameters
    ----------
    first : float
        The first stamp, in the column's own unit.
    step : float
        The median interval between stamps, in the same unit.

    Returns
    -------
    {'s', 'ms', 'us', 'ns'} or None
        The unit whose epoch range (1e9 to 1e10 s after 1970, and the same instants in ms, us,
        ns) holds |first|, when ``step`` in that unit is 1e-7 s to a day; else None.
    """
    for unit, (lo, hi) in _EPOCH.items():
        if lo <= abs(first) < hi:
            seconds = step * TIME_UNITS[unit]
            return unit if _SAMPLE_TIMES[0] <= seconds <= _SAMPLE_TIMES[1] else None
    return None


def _median_step(t: np.ndarray) -> float:
    head = t[:100_001]                # the head: no array of a long log's intervals
    return float(np.median(np.diff(head))) if head.size > 1 else 0.0


def seconds_from_first(name, col, t, keep, lines, time_unit, numeric, notes, steps=None,
                       origin: int | float = 0):
    """``(time from the first row in seconds, the first row's time)``; time must increase,
    or repeat where the column ``steps`` (the input) changes. Neither array is copied
    when the time is already seconds from 0 (a view of pandas' column is fine then).

    ``origin`` was subtracted from the column already (whole-number stamps, differenced as
    integers; an int, kept exact): the log's times are ``origin + t``. ``time_unit`` ``auto`` is seconds, or
    the unit of epoch stamps (:func:`epoch_unit`).

    Parameters
    ----------
    name : str
        The log's name, which an error starts with.
    col : str
        The time column's name, for messages.
    t : numpy.ndarray
        The time column's values (less ``origin``), float; ISO stamps already in seconds.
    keep : numpy.ndarray or None
        The frame's rows the values come from (rows with blank cells dropped); None: every row.
    lines : pidtune.io.logfile.Lines
        Where a row is in the file, for messages.
    time_unit : str
        ``auto`` or a key of :data:`TIME_UNITS` (s, ms, us, ns, min, h): the unit of a numeric
        column.
    numeric : bool
        Whether the column is numbers (False: ISO stamps, taken as seconds whatever the unit).
    notes : list of str
        The note that a column was read as epoch stamps is appended here.
    steps : numpy.ndarray, optional
        The column (the input) where a change allows a repeated time; None: no time repeats.
    origin : int or float, default 0
        What was subtracted from the column, in its unit.

    Returns
    -------
    t : numpy.ndarray
        Seconds from the first row (``t`` itself when it already is).
    t0 : float
        The first row's time in seconds, ``(origin + t[0])`` in seconds (epoch seconds for epoch
        stamps; 0 for ISO stamps read from their first).

    Raises
    ------
    DataError
        Naming the line and column: a time that decreases, or repeats where ``steps`` does not
        change (or anywhere without ``steps``).
    """
    if numeric and t.size and time_unit == "auto":
        shown = origin if float(t[0]) == 0.0 else origin + float(t[0])
        unit = epoch_unit(float(shown), _median_step(t))
        if unit is not None:
            text = str(shown) if isinstance(shown, int) else f"{shown:.0f}"
            notes.append(f"time column {col!r} read as epoch {_EPOCH_NAMES[unit]} (first value "
                         f"{text}){'' if unit == 's' else '; give --time-unit s if it is seconds'}")
            time_unit = unit
    scale = TIME_UNITS.get(time_unit, 1.0) if numeric else 1.0
    bad = t[1:] <= t[:-1]             # a boolean pass, not a float copy of the intervals
    if steps is not None and bad.any():
        bad &= ~((t[1:] == t[:-1]) & (steps[1:] != steps[:-1]))
    if bad.any():
        i = int(np.argmax(bad))
        row = int(keep[i + 1]) if keep is not None else i + 1
        where = f"{name}: {lines.where(row)}, column {col!r}: time {(origin + t[i + 1]) * scale:g}"
        if t[i + 1] == t[i] and steps is not None:
            raise DataError(f"{where} repeats the previous row's with the input unchanged: a repeated "
                            f"time is a step only where the input changes; remove the repeated row")
        raise DataError(f"{where} does not increase (previous {(origin + t[i]) * scale:g}); sort "
                        f"the log or remove repeated rows")
    first = float(t[0])
    if first == 0.0 and origin == 0.0 and scale == 1.0:
        return t, 0.0
    t = t - first                     # before scaling: epoch stamps difference exactly
    per_second = _PER_SECOND.get(time_unit) if numeric else None
    if per_second is not None:
        t /= per_second               # exact for whole numbers of the unit, unlike * 1e-3
        return t, (origin + first) / per_second
    if scale != 1.0:
        t *= scale
    return t, (origin + first) * scale


def stamp_precision(stamps: np.ndarray) -> float:
    """The precision the numeric ``stamps`` were printed with, in their unit: the place of the
    last significant digit of the largest, for a log printed either with a fixed number of
    decimals D or of significant digits S, max(10**-D, 10**(e - S + 1)) with e the exponent
    of the largest stamp and D, S the most any stamp needs (read from the shortest text of
    each value that reads back as it, on at most 2000 evenly spaced stamps). 0 for stamps
    that need every digit of a double (computed, not printed).

    Parameters
    ----------
    stamps : numpy.ndarray
        The numeric time column as read, in its own unit.

    Returns
    -------
    float
        The precision in the stamps' unit, e.g. 0.001 for stamps printed to milliseconds; 0.0
        for no finite non-zero stamp or for stamps of 16 significant digits or more.
    """
    if stamps.size == 0:
        return 0.0
    pick = np.unique(np.linspace(0, stamps.size - 1, min(stamps.size, _PRECISION_SAMPLE)).astype(np.int64))
    values = [float(v) for v in stamps[pick] if np.isfinite(v)]
    if not values:
        return 0.0
    decimals = digits = 0
    for v in values:
        if v == 0.0:
            continue
        sign, ds, exponent = Decimal(repr(v)).normalize().as_tuple()
        decimals, digits = max(decimals, -exponent), max(digits, len(ds))
    if digits >= 16:                  # the round-off of a computed double, not a printed digit
        return 0.0
    largest = max(abs(v) for v in values)
    if largest == 0.0:
        return 0.0
    e = int(np.floor(np.log10(largest)))
    return float(max(10.0 ** -decimals, 10.0 ** (e - digits + 1)))


def uniform_grid(t: np.ndarray, precision: float) -> np.ndarray | None:
    """The uniform grid ``t[0] + k (t[-1] - t[0]) / (n - 1)`` when every interval of ``t``
    equals the median within ``precision`` (the stamps' printed precision, in the unit of
    ``t``) and 1e-6 of the median; None otherwise, when ``t`` is uniform already (nothing
    to read differently), or when the precision is above 1e-3 of the sample time (whole
    seconds at 1 s cannot tell a jitter from the printing).

    Parameters
    ----------
    t : numpy.ndarray
        Time, s (or any unit, the same as ``precision``'s), increasing.
    precision : float
        The stamps' printed precision in the unit of ``t`` (:func:`stamp_precision`, scaled);
        0 for none known.

    Returns
    -------
    numpy.ndarray or None
        The uniform grid from t[0] to t[-1], one point per stamp; None for fewer than 3 stamps,
        no precision, or the cases above.
    """
    if precision <= 0.0 or t.size < 3:
        return None
    dt = np.diff(t)
    lo, hi = float(dt.min()), float(dt.max())
    if lo > 0.0 and hi - lo <= _UNIFORM_RTOL * lo:
        return None             # uniform already: every |dt - median| <= hi - lo (no median needed)
    # the largest deviation from the median is max(hi - med, med - lo), whatever the order
    # of dt, so the median may reorder it in place
    med = float(np.median(dt, overwrite_input=True))
    if med <= 0.0 or precision > _GRID_PRECISION * med:
        return None
    strict = _UNIFORM_RTOL * med
    dev = max(hi - med, med - lo)
    if dev <= strict or dev > strict + precision:
        return None
    return t[0] + (t[-1] - t[0]) * (np.arange(t.size, dtype=float) / (t.size - 1))


def time_column(name, col, text, blank, lines):
    """A text time column: numbers with a stray cell, or ISO 8601 stamps (read as UTC instants).

    Returns ``(values, notes, numeric, first_stamp)``; ISO values are seconds from the first
    stamp, and ``first_stamp`` is ``(Timestamp, zoned)``.

    Parameters
    ----------
    name : str
        The log's name, which an error starts with.
    col : str
        The column's name, for messages.
    text : pandas.Series of str
        The column's cells as stripped text.
    blank : pandas.Series of bool
        The cells that are blank or NaN (read as NaN, not as errors).
    lines : pidtune.io.logfile.Lines
        Where a row is in the file, for messages.

    Returns
    -------
    values : numpy.ndarray
        The numbers, or for ISO stamps the seconds from the first stamp; NaN at blank cells.
    notes : list of str
        A note when the stamps' UTC offsets change (a daylight-saving switch), else empty.
    numeric : bool
        True for numbers, False for ISO stamps.
    first_stamp : (pandas.Timestamp, bool) or None
        For ISO stamps the first one, in UTC, and whether the stamps carry offsets; None for
        numbers.

    Raises
    ------
    DataError
        Naming the line: a cell that is not a number among numbers, one that is neither a
        number nor an ISO 8601 time, or stamps of which only some carry a UTC offset.
    """
    import pandas as pd

    numeric = pd.to_numeric(text.where(~blank, None), errors="coerce").to_numpy(dtype=float)
    bad = np.isnan(numeric) & ~blank.to_numpy()
    if not bad.any():
        return numeric, [], True, None
    if bad.sum() < (~blank).sum():      # mixed numbers and text
        i = int(np.argmax(bad))
        raise DataError(f"{name}: {lines.where(i)}, column {col!r}: {text.iloc[i]!r} is not a number")
    given = text.where(~blank, None)
    zoned = given.str.contains(_UTC_OFFSET, na=False).to_numpy()
    present = ~blank.to_numpy()
    if zoned[present].any() and not zoned[present].all():
        i = int(np.argmax(present & (zoned != zoned[np.argmax(present)])))
        raise DataError(f"{name}: {lines.where(i)}, column {col!r}: {text.iloc[i]!r}: some time "
                        f"stamps carry a UTC offset and some do not; give every stamp an offset "
                        f"(or none)")
    stamps = pd.to_datetime(given, errors="coerce", format="ISO8601", utc=True)
    missing = stamps.isna().to_numpy()
    if (missing & present).any():
        i = int(np.argmax(missing & present))
        raise DataError(f"{name}: {lines.where(i)}, column {col!r}: {text.iloc[i]!r} is neither a number "
                        f"nor an ISO 8601 time (e.g. 2026-01-05T10:00:00.5)")
    first = stamps[~missing].iloc[0]
    seconds = np.array((stamps - first) / pd.Timedelta(1, "s"), dtype=float)
    seconds[missing] = np.nan
    note = ["time stamps with changing UTC offsets read as instants (UTC)"] \
        if zoned.any() and given[zoned].str.extract(_UTC_OFFSET_GROUP)[0].nunique() > 1 else []
    return seconds, note, False, (first, bool(zoned.any()))
