"""The dialect of a logged CSV: delimiter, decimal mark, comment lines, units row and header.

:func:`dialect` reads it from the head of the file (its first 64 KiB), as
:mod:`pidtune.logfile` describes: the delimiter is the one that splits the header and the
data lines into the same number of fields, a decimal comma is recognised when the
delimiter is not a comma, and a first line of numbers is not a header.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from .errors import DataError, OptionError

__all__ = ["Dialect", "dialect", "comment_lines", "column_names"]

_CANDIDATES = (",", ";", "\t", "|")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf|infinity)$", re.I)
_COMMA_NUMBER = re.compile(r"^[+-]?\d+,\d+([eE][+-]?\d+)?$")
_DOT_DECIMAL = re.compile(r"^[+-]?\d*\.\d+([eE][+-]?\d+)?$")


def _fields(line: str, sep: str) -> list[str]:
    return line.split() if sep == r"\s+" else line.split(sep)


def _is_number(cell: str, decimal: str) -> bool:
    cell = cell.strip().strip('"')
    if decimal == ",":
        cell = cell.replace(",", ".")
    return bool(_NUMBER.match(cell))


def _sniff_sep(lines: list[str]) -> str:
    """The candidate that gives the header and most data lines the same field count (> 1)."""
    best, best_score = None, 0
    header, data = lines[0], lines[1:] or lines[:1]
    for cand in _CANDIDATES:
        n = header.count(cand)
        if n == 0:
            continue
        score = sum(1 for ln in data if ln.count(cand) == n
                    or (ln.count(cand) == n + 1 and ln.rstrip().endswith(cand)))
        if score > best_score:
            best, best_score = cand, score
    if best is not None and best_score * 2 >= len(data):
        return best
    if len(header.split()) > 1 and all(len(ln.split()) == len(header.split()) for ln in data):
        return r"\s+"
    return ","          # one column (or nothing sensible): the column checks name the problem


def _sniff_decimal(data: list[str], sep: str) -> str:
    if sep == ",":
        return "."
    cells = [c.strip().strip('"') for ln in data for c in _fields(ln, sep)]
    comma = sum(1 for c in cells if _COMMA_NUMBER.match(c))
    dot = sum(1 for c in cells if _DOT_DECIMAL.match(c))
    return "," if comma > 0 and dot == 0 else "."


def comment_lines(raw: bytes) -> set[int]:
    """0-based lines that start with ``#`` (full-line comments only: a '#' in a header stays)."""
    out, pos, line = set(), 0, 0
    if raw.find(b"#") < 0:              # memchr: most logs have no '#' at all
        return out
    if raw.startswith(b"#"):
        out.add(0)
    while True:
        nxt = raw.find(b"\n#", pos)
        if nxt < 0:
            return out
        line += raw.count(b"\n", pos, nxt + 1)
        out.add(line)
        pos = nxt + 1


def _units_row(lines: list[tuple[int, str]], sep: str, decimal: str) -> int | None:
    """The physical line of a units row right under the header, or None."""
    if len(lines) < 3:
        return None
    (k, units), (_, after) = lines[1], lines[2]
    cells, nxt = _fields(units, sep), _fields(after, sep)
    if not any(c.strip() for c in cells) or any(_is_number(c, decimal) for c in cells):
        return None
    numeric_after = [i for i, c in enumerate(nxt) if _is_number(c, decimal)]
    return k if numeric_after else None


def column_names(names) -> list[str] | None:
    if names is None:
        return None
    out = [str(n).strip() for n in (names.split(",") if isinstance(names, str) else names)]
    if not out or any(not n for n in out) or len(set(out)) < len(out):
        raise OptionError(f"--names {','.join(out)!r}: give distinct, non-empty column names "
                          f"separated by commas, e.g. --names t,u,y")
    return out


@dataclass
class Dialect:
    sep: str
    decimal: str
    skipped: set            # physical 0-based lines to skip (comments, the units row)
    units: int | None       # physical line of a units row
    comments: set
    spaced: bool            # a blank after the delimiter: pandas' skipinitialspace
    notes: list


def dialect(head: str, name: str, comments: set, sep, decimal, header: bool, names) -> Dialect:
    """Delimiter, decimal mark, units row and the header check, from the head of the file."""
    content = [(k, ln) for k, ln in enumerate(head.split("\n")) if k not in comments and ln.strip()]
    if not content:
        raise DataError(f"{name}: has no header row, only comments or blank lines")
    sample = [ln for _, ln in content[:200]]
    sep = sep or _sniff_sep(sample)
    decimal = decimal or _sniff_decimal(sample[1:] if header else sample, sep)
    notes, skipped = [], set(comments)
    first = [c for c in _fields(content[0][1], sep)]
    while len(first) > 1 and not first[-1].strip():      # a trailing delimiter
        first.pop()
    if header and len(content) >= 2 and all(_is_number(c, decimal) for c in first):
        shown = ", ".join(c.strip() for c in first[:6])
        raise DataError(f"{name}: line {content[0][0] + 1} ({shown}) is numbers, not a header: the "
                        f"log has no header row; pass --no-header --names t,u,y (or --no-header "
                        f"with --time 1 --input 2 --output 3)")
    if names is not None and len(names) != len(first):
        raise OptionError(f"--names gives {len(names)} names ({','.join(names)}) but line "
                          f"{content[0][0] + 1} of {name} has {len(first)} fields")
    units = _units_row(content, sep, decimal) if header else None
    if units is not None:
        skipped.add(units)
        notes.append(f"line {units + 1} ({content[1][1].strip()}) read as a units row and skipped")
    if decimal == ",":
        notes.append("decimal comma")
    spaced = len(sep) == 1 and any(sep + " " in ln or sep + "\t" in ln for ln in sample)
    return Dialect(sep, decimal, skipped, units, comments, spaced, notes)
