"""Log files as plants and spreadsheets write them: bytes in, a pandas frame out.

:func:`read_frame` reads a logged table and says how it read it:

* compressed logs (gzip, bzip2, xz, a zip archive of one file), recognised by their
  magic bytes, so ``-`` (standard input) works too; the SHA-256 of the provenance is
  that of the bytes as given. A plain CSV file over 64 KiB is parsed by pandas' C parser
  from its path while a thread hashes the file (its bytes are never held whole: a 1e7-row
  log is 200 MB), and its size and modification time are checked unchanged after the parse;
  one with full-line comments (seen in the head, or by the hashing thread anywhere) is
  streamed to the parser instead, the comments cut out and the bytes hashed on the way.
  The C parser reading its own file is the fastest parser here: 0.6 s for a 1e7-row log,
  where pandas' pyarrow engine took 0.5-1.1 s on two cores after 0.2 s of importing
  pyarrow, and either parser through a Python stream 1.5 s (issue 25);
* Parquet (``PAR1`` magic, ``.parquet``), through pandas with pyarrow (the optional
  extra ``pidtune[parquet]``);
* the encoding: UTF-8 (with or without a byte-order mark), UTF-16 with a BOM (a file of
  odd length or with a broken character is refused naming it), and otherwise cp1252 then
  latin-1 (a ``°C`` written by Excel on Windows), named in the notes;
* the dialect: the delimiter (``,`` ``;`` tab ``|`` or blanks) is the one that splits the
  header and the data lines into the same number of fields; a decimal comma is
  recognised when the delimiter is not a comma; ``--sep``/``--decimal`` force them;
* full-line ``#`` comments, blank lines and trailing delimiters on data rows;
* a units row under the header (every cell text, the rows after it numbers), skipped
  and named in the notes; its cells are the columns' units (:attr:`Frame.units`);
* a file without a header row (its first line is numbers) is refused with the hint
  ``--no-header``; ``header=False`` reads it, naming the columns ``1, 2, ...`` or by
  ``names`` (``--names t,u,y``), which also renames the columns of a file with a header.

Rows of the frame are located by :class:`Lines`: the line of the file for a CSV (the
header is line 1 when nothing is above it; comments and blank lines count, as in an
editor) or the row for Parquet. The file is read again for that, on the first message
only (standard input is kept).


The dialect of a CSV (delimiter, decimal mark, comment lines, units row and header) is
read by :func:`dialect` from the head of the file (its first 64 KiB), by the rules above:
the delimiter is the one that splits the header and the data lines into the same number of
fields, a decimal comma is recognised when the delimiter is not a comma, and a first line
of numbers is not a header.
"""
from __future__ import annotations

import bz2
import gzip
import hashlib
import io
import lzma
import re
import sys
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..errors import DataError, InputError, OptionError

__all__ = ["Frame", "Lines", "read_frame", "SEPARATORS", "parse_sep", "Dialect", "dialect", "comment_lines",
           "column_names"]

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
    """0-based lines that start with ``#`` (full-line comments only: a '#' in a header stays).

    Parameters
    ----------
    raw : bytes
        The file's bytes (or its head).

    Returns
    -------
    set of int
        The 0-based numbers of the lines that start with ``#``.
    """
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
    """The column names of ``--names``, checked.

    Parameters
    ----------
    names : str or sequence of str or None
        Comma-separated names (``"t,u,y"``) or a sequence of them; None: not given.

    Returns
    -------
    list of str or None
        The names stripped, or None when not given.

    Raises
    ------
    OptionError
        For an empty, blank or repeated name.
    """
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
    unit_cells: list = field(default_factory=list)   # the units row's cells, one per column


def dialect(head: str, name: str, comments: set, sep, decimal, header: bool, names) -> Dialect:
    """Delimiter, decimal mark, units row and the header check, from the head of the file.

    Parameters
    ----------
    head : str
        The first lines of the file, decoded.
    name : str
        The log's name, for messages.
    comments : set of int
        The 0-based lines that are comments (:func:`comment_lines`).
    sep : str or None
        The delimiter (:func:`parse_sep`); None: sniffed.
    decimal : str or None
        The decimal mark (``.`` or ``,``); None: sniffed.
    header : bool
        Whether the first content line is a header (False: ``--no-header``).
    names : list of str or None
        The ``--names`` columns (:func:`column_names`), checked against the first line's fields.

    Returns
    -------
    Dialect
        Delimiter, decimal mark, lines to skip, the units row and its cells, and notes.

    Raises
    ------
    DataError
        When there is no content line, or a header is expected but the first line is numbers.
    OptionError
        When ``names`` does not match the first line's field count.
    """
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
    cells = []
    if units is not None:
        skipped.add(units)
        notes.append(f"line {units + 1} ({content[1][1].strip()}) read as a units row and skipped")
        cells = [c.strip() for c in _fields(content[1][1], sep)]
    if decimal == ",":
        notes.append("decimal comma")
    spaced = len(sep) == 1 and any(sep + " " in ln or sep + "\t" in ln for ln in sample)
    return Dialect(sep, decimal, skipped, units, comments, spaced, notes, cells)


#: --sep spellings -> the delimiter given to pandas.
SEPARATORS = {",": ",", ";": ";", "tab": "\t", "\t": "\t", "|": "|", "space": r"\s+",
              "whitespace": r"\s+", " ": r"\s+"}
_HEAD_BYTES = 1 << 16
#: a log read whole (standard input, compressed) keeps its bytes for messages up to this size
_KEEP_BYTES = 1 << 23
_MAGIC = ((b"\x1f\x8b", "gzip"), (b"BZh", "bz2"), (b"\xfd7zXZ\x00", "xz"), (b"PK\x03\x04", "zip"))


def parse_sep(sep: str | None) -> str | None:
    """The pandas delimiter of a ``--sep`` value (``,`` ``;`` ``tab`` ``|`` ``space``).

    Parameters
    ----------
    sep : str or None
        The ``--sep`` value; None: not given (sniffed from the file).

    Returns
    -------
    str or None
        The delimiter for pandas (a tab character for tab, the regex of blanks for space), or None.

    Raises
    ------
    OptionError
        For any other value.
    """
    if sep is None:
        return None
    if sep in SEPARATORS:
        return SEPARATORS[sep]
    raise OptionError(f"--sep {sep!r}: use one of ',', ';', 'tab', '|' or 'space'")


@dataclass
class Lines:
    """Where data row ``i`` of the frame is in the file: ``where(i)`` -> ``'line 12'``.

    ``data`` holds the bytes as parsed, or ``load`` reads them again (a file on disk: not
    kept in memory for a message that is rarely needed); neither for Parquet (rows).
    """

    data: bytes | None = None           # the CSV bytes as parsed
    encoding: str = "utf-8"
    skipped: frozenset = frozenset()    # 0-based physical lines pandas was told to skip
    header: bool = True                 # the first content line is a header, not data
    load: Callable[[], bytes] | None = None
    _data: list | None = None

    @property
    def parquet(self) -> bool:
        return self.data is None and self.load is None

    def number(self, i: int) -> int:
        """1-based line of data row ``i`` (for Parquet: the 1-based row)."""
        if self.parquet:
            return int(i) + 1
        if self._data is None:            # decoded on the first message only: logs can be long
            data, header_seen = [], not self.header
            raw = self.data if self.data is not None else self.load()
            text = raw.decode(self.encoding, errors="replace")
            for k, line in enumerate(text.split("\n")):
                if k in self.skipped or line.startswith("#") or not line.strip():
                    continue
                if not header_seen:
                    header_seen = True
                    continue
                data.append(k + 1)
            self._data = data
        return self._data[i] if 0 <= i < len(self._data) else int(i) + 2

    def where(self, i: int) -> str:
        return f"{'row' if self.parquet else 'line'} {self.number(i)}"


@dataclass
class Frame:
    """A read table: the frame, its name, the SHA-256 of the bytes, the row locator and notes."""

    frame: object
    name: str
    sha256: str
    lines: Lines
    notes: list = field(default_factory=list)
    units: dict = field(default_factory=dict)       # column -> its cell of a units row (when there is one)


class _HashingStream:
    """A binary file read by pandas in chunks: each chunk is hashed, and full-line ``#``
    comments are cut out on the way (pandas' own ``comment=`` would also cut a ``#N/A``
    cell). A chunk without ``#`` passes through untouched (one memchr). A readable,
    unseekable file."""

    def __init__(self, fh):
        self.fh = fh
        self.sha = hashlib.sha256()
        self.line_start = True          # the next chunk begins a line
        self.skipping = False           # inside a comment line that began in an earlier chunk

    def read(self, n: int = -1) -> bytes:
        while True:
            chunk = self.fh.read(n if n and n > 0 else 1 << 20)
            if not chunk:
                return b""
            self.sha.update(chunk)
            out = self._filter(chunk)
            if out:
                return out

    @property
    def closed(self) -> bool:
        return self.fh.closed

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def finish(self) -> str:
        """Hash what the parser did not read (nothing, normally) and return the digest."""
        while True:
            chunk = self.fh.read(1 << 20)
            if not chunk:
                return self.sha.hexdigest()
            self.sha.update(chunk)

    def _filter(self, chunk: bytes) -> bytes:
        if not self.skipping and b"#" not in chunk:
            self.line_start = chunk.endswith(b"\n")
            return chunk
        parts, pos, line_start = [], 0, self.line_start
        if self.skipping:
            nl = chunk.find(b"\n")
            if nl < 0:
                return b""
            pos, line_start, self.skipping = nl + 1, True, False
        while pos < len(chunk):
            if line_start and chunk.startswith(b"#", pos):
                c = pos
            else:
                k = chunk.find(b"\n#", pos)
                if k < 0:
                    parts.append(chunk[pos:])
                    break
                c = k + 1
            parts.append(chunk[pos:c])
            nl = chunk.find(b"\n", c)
            if nl < 0:
                self.skipping = True
                break
            pos, line_start = nl + 1, True
        self.line_start = chunk.endswith(b"\n")
        return b"".join(parts)


def _checked_path(source: str) -> Path:
    path = Path(source)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, expected a CSV log")
    return path


def _read_bytes(path: Path, limit: int = -1) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(limit)
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({exc.strerror})") from exc


def _decompress(raw: bytes, name: str) -> tuple[bytes, str | None]:
    kind = next((k for magic, k in _MAGIC if raw.startswith(magic)), None)
    if kind is None:
        return raw, None
    try:
        if kind == "gzip":
            return gzip.decompress(raw), kind
        if kind == "bz2":
            return bz2.decompress(raw), kind
        if kind == "xz":
            return lzma.decompress(raw), kind
        with zipfile.ZipFile(io.BytesIO(raw)) as archive:
            members = [m for m in archive.infolist() if not m.is_dir()]
            if len(members) != 1:
                listed = ", ".join(m.filename for m in members[:5]) or "none"
                raise DataError(f"{name}: the zip archive holds {len(members)} files ({listed}); "
                                f"a log archive must hold exactly one: extract the log and pass it")
            return archive.read(members[0]), f"zip (member {members[0].filename})"
    except (OSError, EOFError, lzma.LZMAError, zipfile.BadZipFile, ValueError,
            NotImplementedError, RuntimeError) as exc:
        raise DataError(f"{name}: looks {kind}-compressed but cannot be decompressed ({exc}); "
                        f"check that the file is complete") from exc


def _encoding(raw: bytes, complete: bool = True, name: str = "<log>") -> tuple[bytes, str]:
    """``(bytes for pandas, encoding)``: UTF-16 is re-encoded as UTF-8. ``raw`` may be the
    head of a longer file (``complete`` False): its last, possibly cut, line is not judged."""
    if raw.startswith(b"\xef\xbb\xbf"):
        return raw, "utf-8-sig"
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        return _utf16(raw, name).encode("utf-8"), "utf-16"
    head = raw[:_HEAD_BYTES]
    cut = head.rfind(b"\n") if (len(raw) > _HEAD_BYTES or not complete) else len(head)
    for enc in ("utf-8", "cp1252"):
        try:
            head[:max(cut, 0)].decode(enc)
            return raw, enc
        except UnicodeDecodeError:
            continue
    return raw, "latin-1"


def _utf16(raw: bytes, name: str) -> str:
    """The text of a log with a UTF-16 byte-order mark, or a :class:`DataError` naming where
    it is not UTF-16: an odd number of bytes (a file cut short), or a broken character (a
    lone surrogate) at a line."""
    if len(raw) % 2:
        raise DataError(f"{name}: starts with a UTF-16 byte-order mark but has an odd number of bytes "
                        f"({len(raw)}): the file is cut short or is not UTF-16; export the log again "
                        f"(as UTF-8 if the program can)")
    try:
        return raw.decode("utf-16")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start - exc.start % 2].decode("utf-16", errors="replace").count("\n") + 1
        raise DataError(f"{name}: starts with a UTF-16 byte-order mark but bytes {exc.start}-{exc.end - 1} "
                        f"(line {line}) are not UTF-16 ({exc.reason}): export the log again (as UTF-8 "
                        f"if the program can)") from None


def read_frame(source: str, sep: str | None = None, decimal: str | None = None,
               header: bool = True, names=None) -> Frame:
    """Read the log ``source`` (a path, or ``-`` for standard input) into a pandas frame.

    Parameters
    ----------
    source : str
        CSV (plain or compressed) or Parquet file, or ``-``.
    sep : str, optional
        Force the delimiter (a value of :data:`SEPARATORS`); detected otherwise.
    decimal : {'.', ','}, optional
        Force the decimal mark; a comma is detected when the delimiter is not one.
    header : bool
        The first line names the columns (default). False: every line is data, and the
        columns are ``1, 2, ...`` or ``names``.
    names : list of str or str, optional
        Column names (``"t,u,y"``), replacing the header's when there is one.

    Returns
    -------
    Frame
    """
    import pandas as pd

    sep = parse_sep(sep)
    names = column_names(names)
    if decimal is not None and decimal not in (".", ","):
        raise OptionError(f"--decimal {decimal!r}: use '.' or ','")
    if sep is not None and decimal is not None and sep == decimal:
        raise OptionError(f"--sep and --decimal are both {sep!r}: a decimal comma needs another "
                          f"delimiter (e.g. --sep ';' --decimal ',')")
    if source == "-":
        path, name, given = None, "<stdin>", _stdin_bytes()
    else:
        path = _checked_path(source)
        name = str(path)
        given = _read_bytes(path, _HEAD_BYTES + 1)
    if not given or given.isspace():    # no copy of a long log, unlike strip()
        raise DataError(f"{name}: the file is empty; expected a CSV log with a header row (t,u,y)")
    plain = not (any(given.startswith(m) for m, _ in _MAGIC) or given.startswith(b"PAR1")
                 or name.lower().endswith(".parquet") or given.startswith((b"\xff\xfe", b"\xfe\xff")))
    if path is not None and plain and len(given) > _HEAD_BYTES:
        return _streamed(pd, path, given, sep, decimal, header, names)
    if path is not None and len(given) > _HEAD_BYTES:
        given = _read_bytes(path)
    return _in_memory(pd, given, name, path, sep, decimal, header, names)


def _stdin_bytes() -> bytes:
    """Standard input's bytes; an :class:`InputError` when it is closed (``<&-``)."""
    stream = getattr(sys.stdin, "buffer", None)
    if stream is None:
        raise InputError("standard input is closed: pipe a log in (pidtune identify - < log.csv) or "
                         "give the log's path")
    try:
        return stream.read()
    except (OSError, ValueError) as exc:
        raise InputError(f"standard input cannot be read ({exc}): pipe a log in or give its path") from exc


def _decoded(given: bytes, name: str) -> tuple[bytes, str | None]:
    raw, compression = _decompress(given, name)
    if raw.startswith(b"PAR1") or name.lower().endswith(".parquet"):
        return raw, compression
    if not raw or raw.isspace():
        raise DataError(f"{name}: the log is empty after decompression")
    if b"\x00" in raw[:_HEAD_BYTES] and not raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise DataError(f"{name}: is a binary file, not a CSV log (NUL bytes at the start)")
    return raw, compression


def _in_memory(pd, given, name, path, sep, decimal, header, names) -> Frame:
    """Standard input, compressed logs, Parquet, UTF-16 and short files: parsed from bytes."""
    sha = hashlib.sha256(given).hexdigest()
    raw, compression = _decoded(given, name)
    notes = [f"read {compression}-compressed" if not compression.startswith("zip") else
             f"read from a {compression} archive"] if compression else []
    if raw.startswith(b"PAR1") or name.lower().endswith(".parquet"):
        frame = _read_parquet(raw, name)
        if names is not None:
            if len(names) != frame.shape[1]:
                raise OptionError(f"--names gives {len(names)} names but {name} has "
                                  f"{frame.shape[1]} columns")
            frame.columns = names
        return Frame(frame, name, sha, Lines(), notes)
    data, encoding = _encoding(raw, name=name)
    del raw
    if encoding not in ("utf-8", "utf-8-sig"):
        notes.append(f"read as {encoding} (the file is not UTF-8)")
    enc = "utf-8" if encoding == "utf-16" else encoding
    head = data[:_HEAD_BYTES].decode(enc, errors="replace")
    if len(data) > _HEAD_BYTES:
        head = head[:head.rfind("\n")] if "\n" in head else head
    d = dialect(head, name, comment_lines(data), sep, decimal, header, names)
    notes += d.notes
    frame = None
    for e in _encodings(enc):
        frame = _parse(pd, io.BytesIO(data), name, d, sorted(d.skipped), e, header, names)
        if frame is not None:
            if e != enc:                # not UTF-8 after the first 64 KiB: cp1252, then latin-1
                notes.append(f"read as {e} (the file is not UTF-8)")
            enc = e
            break
    keep = path is None or len(data) <= _KEEP_BYTES
    lines = Lines(data if keep else None, enc, frozenset(d.skipped), header,
                  None if keep else (lambda: _encoding(_decoded(_read_bytes(path), name)[0], name=name)[0]))
    return Frame(frame, name, sha, lines, notes, _unit_cells(frame, d))


def _unit_cells(frame, d: Dialect) -> dict:
    """Each column's cell of the units row (none without one): the units the log names."""
    return {str(c): u for c, u in zip(frame.columns, d.unit_cells) if u}


def _streamed(pd, path: Path, head_bytes: bytes, sep, decimal, header, names) -> Frame:
    """A plain CSV file: sniffed from its head, then parsed from its path (:func:`_path_frame`),
    or streamed to the parser when it has comment lines (:func:`_c_frame`)."""
    name = str(path)
    if b"\x00" in head_bytes:
        raise DataError(f"{name}: is a binary file, not a CSV log (NUL bytes at the start)")
    _, encoding = _encoding(head_bytes, complete=False)
    notes = [f"read as {encoding} (the file is not UTF-8)"] if encoding not in ("utf-8", "utf-8-sig") else []
    text = head_bytes[:head_bytes.rfind(b"\n") + 1].decode(encoding, errors="replace")
    comments = comment_lines(head_bytes)
    d = dialect(text, name, comments, sep, decimal, header, names)
    notes += d.notes
    # comment lines are cut out by the stream, so pandas counts lines without them
    skip = [] if d.units is None else [d.units - sum(1 for c in comments if c < d.units)]
    read = None if comments else _path_frame(pd, path, d, skip, encoding, header, names, notes)
    frame, sha, encoding = read or _c_frame(pd, path, d, skip, encoding, header, names, notes)
    lines = Lines(None, encoding, frozenset(d.skipped), header, lambda: _read_bytes(path))
    return Frame(frame, name, sha, lines, notes, _unit_cells(frame, d))


class _FileHash:
    """The SHA-256 of a file computed on a thread, and whether a line of it starts with ``#``
    (a full-line comment, which the C parser reading the path would take for data)."""

    def __init__(self, path: Path):
        import threading

        self.path, self.digest, self.comment, self.error = path, "", False, None
        self.thread = threading.Thread(target=self._run, name="pidtune-hash", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        sha, line_start = hashlib.sha256(), True
        try:
            with open(self.path, "rb") as fh:
                while chunk := fh.read(1 << 22):
                    sha.update(chunk)          # hashlib lets go of the GIL for long buffers
                    if not self.comment and (line_start and chunk.startswith(b"#") or b"\n#" in chunk):
                        self.comment = True
                    line_start = chunk.endswith(b"\n")
        except OSError as exc:
            self.error = exc
        self.digest = sha.hexdigest()

    def result(self) -> str:
        self.thread.join()
        if self.error is not None:
            raise InputError(f"{self.path}: cannot be read ({self.error.strerror})") from self.error
        return self.digest


def _path_frame(pd, path: Path, d: Dialect, skip, encoding: str, header: bool, names, notes: list):
    """``(frame, sha256, encoding)`` of a plain CSV file parsed by the C parser from its path
    while :class:`_FileHash` hashes it; None when a line of it is a comment (the caller streams
    it). A file whose size or modification time changed during the read is refused: the hash
    would not be that of the bytes parsed."""
    try:
        before = path.stat()
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({exc.strerror})") from exc
    hashing = _FileHash(path)
    frame, used, failure = None, encoding, None
    # a comment line parsed as data warns of mixed types: kept until the hash says whether
    # the file has one (then the stream reads it and the warning is not the user's)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            for e in _encodings(encoding):
                frame = _parse(pd, str(path), str(path), d, skip, e, header, names)
                if frame is not None:
                    used = e
                    break
        except DataError as exc:            # a comment line may be what the parser refused
            failure = exc
        except OSError as exc:
            failure = InputError(f"{path}: cannot be read ({exc.strerror})")
    sha = hashing.result()
    if hashing.comment:
        return None
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if failure is not None:
        raise failure
    if used != encoding:
        notes.append(f"read as {used} (the file is not UTF-8)")
    try:
        after = path.stat()
    except OSError:                     # removed or renamed meanwhile
        after = None
    if after is None or (after.st_size, after.st_mtime_ns) != (before.st_size, before.st_mtime_ns):
        raise InputError(f"{path}: changed while it was read (size or modification time): read it again "
                         f"once the program writing it has finished")
    return frame, sha, used


def _c_frame(pd, path: Path, d: Dialect, skip, encoding: str, header: bool, names, notes: list) -> tuple:
    """``(frame, sha256, encoding)`` of a plain CSV file by the C parser, streamed and hashed:
    in ``encoding``, then cp1252 and latin-1 when it does not decode (named in ``notes``)."""
    frame, sha = None, ""
    for e in _encodings(encoding):
        try:
            with open(path, "rb") as fh:
                stream = _HashingStream(fh)
                frame = _parse(pd, stream, str(path), d, skip, e, header, names)
                sha = stream.finish()
        except OSError as exc:
            raise InputError(f"{path}: cannot be read ({exc.strerror})") from exc
        if frame is not None:
            if e != encoding:
                notes.append(f"read as {e} (the file is not UTF-8)")
            return frame, sha, e
    return frame, sha, encoding


def _encodings(first: str) -> tuple[str, ...]:
    """``first``, then cp1252 and latin-1, each once: the encodings a CSV is parsed in until one
    decodes it (a ``°C`` written by Excel on Windows is cp1252)."""
    return tuple(dict.fromkeys((first, "cp1252", "latin-1")))


def _parse(pd, data, name, d: Dialect, skiprows, encoding, header: bool, names):
    """The frame, or None when ``encoding`` does not decode the file."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", pd.errors.ParserWarning)
        try:
            # index_col=False: a delimiter at the end of each data row is an empty last
            # field, not a shift of every column onto the next name.
            frame = pd.read_csv(data, sep=d.sep, decimal=d.decimal, engine="c",
                                skiprows=skiprows or None, skipinitialspace=d.spaced,
                                index_col=False, encoding=encoding,
                                header=0 if header else None, names=names)
        except UnicodeDecodeError:
            return None
        except pd.errors.ParserWarning as exc:
            raise DataError(f"{name}: some data rows have more fields than the header; "
                            f"fix those rows or name every column in the header") from exc
        except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError, OverflowError) as exc:
            msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else "no columns"
            raise DataError(f"{name}: not a readable CSV file ({msg})") from exc
    if not header and names is None:
        frame.columns = [str(k + 1) for k in range(frame.shape[1])]
    return frame


def _read_parquet(raw: bytes, name: str):
    import pandas as pd

    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise InputError(f"{name}: reading Parquet needs pyarrow: pip install 'pidtune[parquet]' "
                         f"(or export the log as CSV)") from None
    try:
        return pd.read_parquet(io.BytesIO(raw))
    except Exception as exc:  # pyarrow's errors have no common base beyond Exception
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataError(f"{name}: not a readable Parquet file ({first})") from exc
