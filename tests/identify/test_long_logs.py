"""Long logs near the read (issue 25): the C parser reads a long log from its path while a thread
hashes it, and the fit's polish keeps only J^T J and J^T r.

* a plain CSV log is parsed from its path, with pyarrow installed or not: the same arrays to
  the bit as the stream that cuts comment lines out gives, and the SHA-256 of the file's bytes;
  a comment line far past the head sends it to that stream; a file that changes while it is
  read is refused; a cell of text far down is one error line naming it, with or without pyarrow;
* the Gram matrix and gradient of :meth:`Problem.gram`, a block of rows at a time, equal those
  of the dense forward-difference Jacobian of :func:`numerical_jacobian` (independent code:
  whole-record simulations, column by column), for several structures, an estimated
  balancing input, cost weights and two records;
* the interpolated first-step rows equal :func:`interpolated_jacobian`'s columns;
* a long log is fitted within three standard errors of the plant that made it.
"""
from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from helpers import ROOT
from pidtune.identify.fit import Fitter, interpolated_jacobian, interpolated_rows
from pidtune.identify.gauss_newton import difference_steps, numerical_jacobian
from pidtune.identify.problem import Problem
from pidtune.identify.record import Record, prepare
from pidtune.io.experiment import load_experiment
from pidtune.lti.models import Model


def _steps(t):
    u = np.zeros(t.size)
    for k, (at, level) in enumerate([(0.1, 1.0), (0.35, -0.5), (0.6, 2.0), (0.8, 0.5)]):
        u[t >= t[0] + at * (t[-1] - t[0])] = level
    return u


def _exact_log(n: int, Ts: float, model: Model, seed: int = 0, noise: float = 0.02):
    """A log of ``model`` simulated exactly by scipy's lsim on its own grid (the delay a whole
    number of fine steps), with white noise."""
    import scipy.signal
    num, den, L = model.tf()
    t = np.arange(n) * Ts
    u = _steps(t)
    shift = int(round(L / Ts))
    ud = np.r_[np.zeros(shift), u[:n - shift]]
    _, y, _ = scipy.signal.lsim((num, den), ud, t, interp=False)
    return t, u, 4.0 + y + noise * np.random.default_rng(seed).standard_normal(n)


@pytest.fixture(scope="module")
def long_csv(tmp_path_factory):
    """A 12 MB plain CSV log (350,000 rows)."""
    path = tmp_path_factory.mktemp("long") / "long.csv"
    t, u, y = _exact_log(350_000, 0.01, Model("fopdt", {"K": 2.0, "T": 5.0, "L": 1.0}))
    rows = "\n".join(f"{a:.10g},{b:.10g},{c:.12g}" for a, b, c in zip(t, u, y))
    path.write_text("t,u,y\n" + rows + "\n")
    assert path.stat().st_size >= 1 << 23
    return path


_LOAD = ("import json, sys\n"
         "{hide}"
         "from pidtune.io.experiment import load_experiment\n"
         "e = load_experiment(sys.argv[1])\n"
         "import numpy as np\n"
         "np.save(sys.argv[2], np.column_stack([e.t, e.u, e.y]))\n"
         "print(json.dumps({{'sha': e.sha256}}))")


def _load_in_process(path, out, hide: bool) -> dict:
    import json
    code = _LOAD.format(hide="sys.modules['pyarrow'] = None\n" if hide else "")
    proc = subprocess.run([sys.executable, "-c", code, str(path), str(out)], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_a_long_log_reads_alike_with_or_without_pyarrow(long_csv, tmp_path):
    with_arrow = _load_in_process(long_csv, tmp_path / "arrow.npy", hide=False)
    plain = _load_in_process(long_csv, tmp_path / "plain.npy", hide=True)
    assert np.array_equal(np.load(tmp_path / "arrow.npy"), np.load(tmp_path / "plain.npy"))
    assert with_arrow["sha"] == plain["sha"] == hashlib.sha256(long_csv.read_bytes()).hexdigest()


def test_a_long_log_is_parsed_from_its_path_unless_a_line_is_a_comment(long_csv, tmp_path, monkeypatch):
    from pidtune.io import logfile

    streamed = []
    real = logfile._c_frame

    def stream(*args, **kwargs):
        streamed.append(args[1])
        return real(*args, **kwargs)

    monkeypatch.setattr(logfile, "_c_frame", stream)
    direct = load_experiment(str(long_csv))
    assert streamed == []                              # parsed from the path
    text = long_csv.read_text().splitlines(keepends=True)
    text.insert(300_000, "# operator note far past the head\n")
    commented = tmp_path / "commented.csv"
    commented.write_text("".join(text))
    cut = load_experiment(str(commented))
    assert streamed == [commented]                     # the hashing thread saw the comment
    for a, b in ((direct.t, cut.t), (direct.u, cut.u), (direct.y, cut.y)):
        assert np.array_equal(a, b)
    assert direct.sha256 == hashlib.sha256(long_csv.read_bytes()).hexdigest()
    assert cut.sha256 == hashlib.sha256(commented.read_bytes()).hexdigest()


def test_a_log_that_changes_while_it_is_read_is_refused(long_csv, tmp_path, monkeypatch):
    from pidtune.errors import InputError
    from pidtune.io import logfile

    growing = tmp_path / "growing.csv"
    growing.write_bytes(long_csv.read_bytes())
    start = logfile._FileHash.__init__

    def append_then_hash(self, path):
        with open(path, "a") as fh:                     # a logger still writing the file
            fh.write("3500.01,0.5,5.0\n")
        start(self, path)

    monkeypatch.setattr(logfile._FileHash, "__init__", append_then_hash)
    with pytest.raises(InputError, match="changed while it was read"):
        logfile.read_frame(str(growing))


_IDENTIFY = "import sys\n{hide}from pidtune.cli import main\nmain(sys.argv[1:])"


def _identify_error(path, hide: bool) -> str:
    """The one error line of ``pidtune identify PATH`` (pyarrow hidden before pandas loads)."""
    code = _IDENTIFY.format(hide="sys.modules['pyarrow'] = None\n" if hide else "")
    proc = subprocess.run([sys.executable, "-c", code, "identify", str(path)], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert proc.returncode == 2, proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("pidtune: error:")]
    assert len(errors) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return errors[0]


def test_a_cell_of_text_far_down_a_long_log_is_one_line_with_or_without_pyarrow(long_csv, tmp_path):
    lines = long_csv.read_text().splitlines()
    lines[200_000] = lines[200_000].replace(",", ",n/a?,", 1).rsplit(",", 1)[0]
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    with_arrow, without = _identify_error(bad, hide=False), _identify_error(bad, hide=True)
    assert with_arrow == without
    assert "line 200001" in without and "'n/a?'" in without


def _problem(structure: str, n: int, weights=False, records: int = 1, u0_free=False):
    model = {"fopdt": Model("fopdt", {"K": 2.0, "T": 5.0, "L": 1.0}),
             "sopdt": Model("sopdt", {"K": 2.0, "T1": 5.0, "T2": 1.5, "L": 0.7}),
             "tf:2,1": Model("tf:2,1", {"num": [0.3, 0.5], "den": [1.0, 0.9, 0.25], "L": 0.4}),
             "ipdt": Model("ipdt", {"K": 0.2, "L": 0.8})}[structure]
    preps = []
    for j in range(records):
        t, u, y = _exact_log(n, 0.01, model, seed=j)
        w = np.where((np.arange(n) // 5000) % 7 == 3, 0.0, 1.0) * (1.0 + 0.5 * np.sin(t)) if weights else None
        preps.append(prepare(Record(t, u, y, u_before=None if u0_free else 0.0, weights=w)))
    prob = Problem(structure, preps, True, [0.0] * records)
    x = prob.pack(model, [(4.0, 0.0)] * records) * (1.0 + 1e-3)
    return prob, x


@pytest.mark.parametrize("structure, weights, records, u0_free", [
    ("fopdt", False, 1, False), ("sopdt", True, 1, False), ("tf:2,1", False, 2, False), ("ipdt", False, 1, True)])
def test_the_streamed_gram_is_the_dense_jacobians(structure, weights, records, u0_free):
    prob, x = _problem(structure, 150_000, weights, records, u0_free)
    assert prob.streams
    scale = np.maximum(np.abs(x), 1e-3)
    hs = difference_steps(x, scale, True)
    steps = np.where(x + hs > prob.upper, -hs, hs)
    skip = np.zeros(x.size, bool)
    r0 = prob.residual(x)
    J = numerical_jacobian(prob.residual, x, r0, prob.lower, prob.upper, scale, prob.linear_columns(), True, skip)
    other = Problem(structure, prob.preps, True, [0.0] * records)        # nothing cached: one pass
    r, G, g = other.gram(x, steps, skip)
    assert np.array_equal(r, r0)
    assert np.allclose(G, J.T @ J, rtol=1e-12, atol=1e-12 * np.abs(J.T @ J).max())
    assert np.allclose(g, J.T @ r0, rtol=1e-12, atol=1e-12 * np.abs(J.T @ r0).max())
    r2, G2, g2 = prob.gram(x, steps, skip)                             # the point's simulation kept
    assert np.array_equal(r2, r0) and np.allclose(G2, G, rtol=1e-13) and np.allclose(g2, g, rtol=1e-13)


def test_the_interpolated_rows_are_the_interpolated_jacobians():
    prob, x = _problem("sopdt", 120_000)
    fitter = Fitter("sopdt", prob.preps, True, coarse=None)
    level = fitter.levels[-1]
    res = fitter.solve(level, level.pack(Model("sopdt", {"K": 2.0, "T1": 5.0, "T2": 1.5, "L": 0.7}), [(4.0, 0.0)]),
                       5)
    whole = interpolated_jacobian(level, res, fitter.fine, x)
    rows = interpolated_rows(level, res, fitter.fine)
    for i in range(prob.n_dyn):
        if i in prob.linear_columns():
            continue
        for k0, k1 in ((0, 65536), (65536, 120_000), (119_990, 120_000)):
            assert np.array_equal(rows(0, i, k0, k1), whole[k0:k1, i])


def test_a_long_log_is_fitted_within_three_stderr_of_its_plant():
    from pidtune.identify import fit_model
    true = {"K": 2.0, "T1": 5.0, "T2": 1.5, "L": 0.7}
    t, u, y = _exact_log(400_000, 0.005, Model("sopdt", true), seed=3)
    res = fit_model(t, u, y, "sopdt")
    assert res.converged
    for k, v in true.items():
        assert abs(res.model.params[k] - v) <= 3 * res.stderr[k], (k, res.model.params[k], res.stderr[k])
