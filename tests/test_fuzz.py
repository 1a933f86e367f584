"""Fuzzing the CLI in-process (issue 10, item 6): every input ends in exit 0 or 2.

Two generators: random CSV-like text (delimiters, digits, letters, comments, quotes,
blank lines, odd bytes), and plausible step and relay logs with damage -- cells replaced
by strings, NaN, inf or huge values, rows cut, steps at the edges, duplicate and backward
time stamps, random delimiters and decimal commas, a units row, comments, compression.
Each example runs ``pidtune.cli.main`` with argv and checks the exit code and that
standard error has no traceback and no "internal error". The default run keeps a
modest count; ``-m slow`` runs 3,000 examples.
"""
import bz2
import gzip

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from helpers import run_in_process

FAST = settings(max_examples=100, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
SLOW = settings(max_examples=1500, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def check(path, argv, capsys):
    r = run_in_process(capsys, "identify", path, *argv)
    code, out, err = r.returncode, r.stdout, r.stderr
    event(f"exit {code}")
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 0:
        doc = yaml.safe_load(out)
        assert doc["model"]["fit_percent"] >= 50
    else:
        errors = [ln for ln in err.splitlines() if ln.startswith("pidtune: error:")]
        assert len(errors) == 1, err


# -- random text -----------------------------------------------------------------------------

ALPHABET = st.sampled_from(list("0123456789" * 4 + ",,,;;\t |.-+eE#\n\n\n\"' tuyTUY°µ") +
                           ["nan", "inf", "1e308", "-1e400", "NaN", "2026-01-05T10:00:00", "\r\n",
                            "t,u,y\n", "time;u;y\n", "\x00", "\ufeff"])
RANDOM_TEXT = st.lists(ALPHABET, max_size=400).map("".join)


def _random_csv(tmp, text, capsys):
    path = tmp / "random.csv"
    path.write_bytes(text.encode("utf-8", errors="replace"))
    check(path, [], capsys)


@FAST
@given(text=RANDOM_TEXT)
def test_random_text(fuzz_dir, capsys, text):
    _random_csv(fuzz_dir, text, capsys)


@pytest.mark.slow
@SLOW
@given(text=RANDOM_TEXT)
def test_random_text_slow(fuzz_dir, capsys, text):
    _random_csv(fuzz_dir, text, capsys)


# -- plausible logs with damage ------------------------------------------------------------------

DAMAGE = st.sampled_from(["cell-string", "cell-nan", "cell-inf", "cell-huge", "cell-tiny", "cut-row",
                          "duplicate-time", "backward-time", "blank-line", "comment", "extra-field",
                          "drop-header", "units-row", "trailing-comma", "quote", "empty-cell"])


@st.composite
def damaged_logs(draw):
    n = draw(st.one_of(st.integers(30, 150), st.integers(30, 150), st.integers(1, 30)))
    kind = draw(st.sampled_from(["step"] * 6 + ["relay", "relay", "ramp", "noise"]))
    dt = draw(st.sampled_from([0.1, 0.5, 1.0, 60.0]))
    t = np.arange(n) * dt + draw(st.sampled_from([0.0, 0.0, 1e9, 1.7e12]))
    k = draw(st.one_of(st.integers(n // 10, n // 3), st.integers(0, n)))   # the step, edges included
    amp = draw(st.sampled_from([1.0] * 6 + [-3.0, 1e-9, 1e6, 1e120, 1e-120]))
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    if kind == "relay":
        u = amp * np.sign(np.sin(np.arange(n) * draw(st.floats(0.05, 1.5))) + 1e-9)
    elif kind == "ramp":
        u = amp * np.arange(n) / n
    elif kind == "noise":
        u = rng.normal(0, 1, n)
    else:
        u = np.where(np.arange(n) >= k, amp, 0.0)
    gain = draw(st.sampled_from([2.0, 2.0, 2.0, 0.0, -1.0, 1e-6]))
    tau = draw(st.sampled_from([0.5, 5.0, 50.0])) * dt
    y = np.zeros(n)
    for i in range(1, n):
        y[i] = y[i - 1] + (gain * u[i - 1] - y[i - 1]) * (1 - np.exp(-dt / tau))
    y = draw(st.sampled_from([0.0, 20.0, 1e5])) + y + rng.normal(0, draw(st.sampled_from([0.0, 0.01, 0.01, 1.0])), n)
    if draw(st.integers(0, 4)) == 0:
        y = np.minimum(y, np.quantile(y, 0.8))                # a clipped sensor
    rows = [[f"{a:.17g}", f"{b:.17g}", f"{c:.17g}"] for a, b, c in zip(t, u, y)]
    header = ["t", "u", "y"]
    extra_lines = []
    for damage in draw(st.one_of(st.just([]), st.lists(DAMAGE, max_size=1), st.lists(DAMAGE, max_size=4))):
        i = draw(st.integers(0, max(n - 1, 0)))
        j = min(draw(st.integers(0, 2)), len(rows[i]) - 1)
        if damage.startswith(("cell-", "quote", "empty-cell")) and j < 0:
            continue                                          # a row cut to nothing
        if damage.startswith("cell-"):
            rows[i][j] = {"cell-string": "abc", "cell-nan": "nan", "cell-inf": "-inf",
                          "cell-huge": "1e300", "cell-tiny": "1e-320"}[damage]
        elif damage == "cut-row":
            rows[i] = rows[i][:draw(st.integers(0, 2))]
        elif damage == "duplicate-time" and i > 0 and rows[i] and rows[i - 1]:
            rows[i][0] = rows[i - 1][0]
        elif damage == "backward-time" and i > 0 and rows[i] and rows[i - 1]:
            rows[i][0] = f"{float(t[i - 1]) - dt:.17g}"
        elif damage == "blank-line":
            extra_lines.append((i, ""))
        elif damage == "comment":
            extra_lines.append((i, "# note"))
        elif damage == "extra-field":
            rows[i] = rows[i] + ["7"]
        elif damage == "drop-header":
            header = None
        elif damage == "units-row":
            extra_lines.append((-1, "s,%,degC"))
        elif damage == "trailing-comma":
            rows = [r + [""] for r in rows]
        elif damage == "quote":
            rows[i][j] = '"' + rows[i][j]
        elif damage == "empty-cell":
            rows[i][j] = ""
    sep = draw(st.sampled_from([",", ",", ";", "\t", " ", "|"]))
    comma = sep in (";", "\t") and draw(st.booleans())
    lines = [sep.join(c.replace(".", ",") if comma else c for c in r) for r in rows]
    for i, text in sorted(extra_lines, reverse=True):
        lines.insert(i + 1 if i >= 0 else 0, text)
    if header is not None:
        lines.insert(0, sep.join(header))
    body = ("\n".join(lines) + "\n").encode()
    pack = draw(st.sampled_from([None, None, None, "gz", "bz2"]))
    if pack == "gz":
        body = gzip.compress(body)
    elif pack == "bz2":
        body = bz2.compress(body)
    model = draw(st.sampled_from(["fopdt", "fopdt", "ipdt", "sopdt", "tf:1,0"]))
    argv = ["--model", model] + (["--exclude-clipped"] if draw(st.booleans()) else [])
    return body, argv


def _damaged(tmp, case, capsys):
    body, argv = case
    path = tmp / "damaged.csv"
    path.write_bytes(body)
    check(path, argv, capsys)


@FAST
@given(case=damaged_logs())
def test_damaged_logs(fuzz_dir, capsys, case):
    _damaged(fuzz_dir, case, capsys)


@pytest.mark.slow
@SLOW
@given(case=damaged_logs())
def test_damaged_logs_slow(fuzz_dir, capsys, case):
    _damaged(fuzz_dir, case, capsys)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


# -- model documents for tune -------------------------------------------------------------------

VALUES = st.sampled_from([0, 1, -1, 2.5, 5.0, 0.5, -3, 1e300, 1e-300, float("nan"), float("inf"),
                          "abc", None, [1, 2], True])
NUMBERS = st.sampled_from([1.0, 2.0, 5.0, 0.5, 0.1])
STRUCTURE_PARAMS = {"fopdt": "K T L", "sopdt": "K T1 T2 L", "ipdt": "K L", "fopdt-i": "K T L",
                    "sopdt-u": "K Tw zeta L", "sopdt-z": "K Tz T1 T2 L"}


@st.composite
def model_sections(draw):
    structure = draw(st.sampled_from(list(STRUCTURE_PARAMS) + ["tf", "ss"]))
    pick = st.one_of(NUMBERS, NUMBERS, VALUES)
    if structure == "tf":
        return {"structure": "tf", "tf": {"num": draw(st.lists(pick, max_size=3)),
                                          "den": draw(st.lists(pick, max_size=4)), "delay": draw(pick)}}
    if structure == "ss":
        n = draw(st.integers(0, 3))
        row = st.lists(pick, min_size=n, max_size=n)
        return {"structure": "ss", "ss": {"A": draw(st.lists(row, min_size=n, max_size=n)),
                                          "B": [[draw(pick)] for _ in range(n)], "C": [draw(row)]}}
    return {"structure": structure, "params": {k: draw(pick) for k in STRUCTURE_PARAMS[structure].split()}}


METHODS = st.sampled_from(["simc", "imc", "amigo", "zn-step", "lambda", "margin", "pole-placement",
                           "lqr", "cohen-coon", "chr", "itae", "amigo-frequency"])


def _tune(tmp, section, method, ts, capsys):
    path = tmp / "model.yaml"
    path.write_text(yaml.safe_dump({"model": section}))
    r = run_in_process(capsys, "tune", path, "--method", method, *(["--ts", "0.1"] if ts else []))
    event(f"exit {r.returncode}")
    assert r.returncode in (0, 2), (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr


@settings(FAST, max_examples=40)
@given(section=model_sections(), method=METHODS, ts=st.booleans())
def test_model_documents(fuzz_dir, capsys, section, method, ts):
    _tune(fuzz_dir, section, method, ts, capsys)


@pytest.mark.slow
@settings(SLOW, max_examples=500)
@given(section=model_sections(), method=METHODS, ts=st.booleans())
def test_model_documents_slow(fuzz_dir, capsys, section, method, ts):
    _tune(fuzz_dir, section, method, ts, capsys)
