"""Identification speed: pidtune identify against a bare CSV read, the naive fit, and
irregular sampling against the same log on a uniform grid.

    python benchmarks/bench_identify.py [--repeat 3] [--only cli,naive,irregular,big]
    python benchmarks/bench_identify.py --only big --repeat 3     # the 1e7-row target

Writes seeded logs to benchmarks/out/ and reports, each section's figures measured in one
run (alternating the two sides, best of ``--repeat``):

1. ``cli``: the wall time of the whole ``pidtune identify`` process on a 1,000,000-sample
   log beside a process that only imports pandas and reads the same CSV (target <= 4x);
2. ``naive``: on a 100,000-sample log, pidtune's fit against ``../shared/bench/naive_fit.py``
   (scipy least_squares over python-control simulations), seconds and delay error
   (target: >= 50x faster with a smaller delay error), and the own bounded GN/LM
   iteration against ``scipy.optimize.least_squares`` from one start;
3. ``irregular``: fopdt and sopdt fits of a 75,000-row log with jittered time stamps
   against the same log resampled to a uniform grid of as many rows (target: each <= 3x);
4. ``big``: a 10,000,000-row regular log: a bare ``pandas.read_csv`` against
   ``load_experiment`` and the whole ``pidtune identify``, with pyarrow installed (pandas
   imports it) and with it hidden (the log is the C parser's from its path either way),
   time and peak memory (RSS) of each in its own process (alternating, medians of
   ``--repeat``), and where the time goes inside
   identify: loading, each fit stage, the number of passes over the record, the section
   (target: 3x the time, 1.6x the memory of the bare read, with and without pyarrow).

Run it by hand on a quiet machine; the figures go into the issue note.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "out"
# the shared tree sits beside the main checkout (and two levels up from a worktree)
NAIVE = next((p / "shared" / "bench" / "naive_fit.py" for p in (ROOT.parent, ROOT.parent.parent)
              if (p / "shared" / "bench" / "naive_fit.py").exists()),
             ROOT.parent / "shared" / "bench" / "naive_fit.py")
TRUE = {"K": 2.0, "T": 5.0, "L": 1.37}


def _steps(t, rng, n_steps=10):
    import numpy as np
    u = np.zeros(t.size)
    for k in range(1, n_steps + 1):
        u[t >= t[0] + k * (t[-1] - t[0]) / (n_steps + 1)] = rng.choice([-1.0, 1.0]) + (k % 2)
    return u


def write_log(path: Path, n: int, Ts: float, seed: int, chunk: int = 2_000_000) -> None:
    """A seeded fopdt log (fractional delay, ten steps, white noise), written in chunks."""
    import numpy as np
    import pandas as pd
    from pidtune.lti.models import Model
    from pidtune.lti.zoh import simulate

    t = np.arange(n) * Ts
    rng = np.random.default_rng(seed)
    u = _steps(t, rng)
    y = 4.0 + simulate(Model("fopdt", TRUE), t, u) + 0.02 * rng.standard_normal(n)
    with open(path, "w") as fh:
        for a in range(0, n, chunk):
            pd.DataFrame({"t": t[a:a + chunk], "u": u[a:a + chunk], "y": y[a:a + chunk]}).to_csv(
                fh, index=False, header=a == 0, float_format="%.8g")


#: The process settings ``pidtune`` makes for itself (pidtune/cli.py) unless they are set.
CLI_ENV = {"NUMPY_MADVISE_HUGEPAGE": "0", "OPENBLAS_NUM_THREADS": "1"}


def child_env(extra: dict | None = None) -> dict:
    """The environment of a timed child: this one's, with bytecode written (to
    benchmarks/out/pycache, so the tree stays clean), as an installed package runs: with
    PYTHONDONTWRITEBYTECODE every process would compile pidtune's sources again while the
    baselines' libraries load theirs compiled."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPYCACHEPREFIX": str(OUT / "pycache"), **(extra or {})}


def wall(cmd: list[str], env: dict | None = None) -> tuple[float, float]:
    """``(seconds, peak RSS in MB)`` of a child process (GNU time's maximum resident set)."""
    t0 = time.perf_counter()
    proc = subprocess.run(["/usr/bin/time", "-f", "%M"] + cmd, check=True,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          env=child_env(env))
    dt = time.perf_counter() - t0
    kb = int(proc.stderr.strip().splitlines()[-1])
    return dt, kb / 1024.0


def bench_cli(args) -> None:
    big = OUT / "fopdt_1e6.csv"
    if not big.exists():
        write_log(big, 1_000_000, 0.001, 1)
    py = sys.executable
    bare = [py, "-c", f"import pandas; pandas.read_csv({str(big)!r})"]
    ident = [py, "-m", "pidtune", "identify", str(big), "-o", str(OUT / "model_1e6.yaml")]
    t_bare, t_ident = [], []
    for _ in range(args.repeat):
        t_bare.append(wall(bare)[0])
        t_ident.append(wall(ident)[0])
    import yaml
    p = yaml.safe_load((OUT / "model_1e6.yaml").read_text())["model"]["params"]
    print(f"1e6 samples: bare pandas read {min(t_bare):.2f} s, pidtune identify {min(t_ident):.2f} s, "
          f"ratio {min(t_ident) / min(t_bare):.2f} (target <= 4); L = {p['L']:.5f} (true 1.37)")


def bench_naive(args) -> None:
    import numpy as np
    import pandas as pd
    from scipy.optimize import least_squares
    from pidtune.identify import fit_model
    from pidtune.identify.gauss_newton import gauss_newton, numerical_jacobian
    from pidtune.identify.problem import Problem
    from pidtune.identify.record import Record, prepare
    from pidtune.lti.models import Model

    mid = OUT / "fopdt_1e5.csv"
    if not mid.exists():
        write_log(mid, 100_000, 0.01, 2)
    df = pd.read_csv(mid)
    t, u, y = df.t.to_numpy(), df.u.to_numpy(), df.y.to_numpy()
    best = None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        res = fit_model(t, u, y, "fopdt")
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    L_ours = res.model.params["L"]
    proc = subprocess.run([sys.executable, str(NAIVE), str(mid)], capture_output=True, text=True,
                          check=True, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    words = proc.stdout.split()
    naive_s = float(words[words.index("seconds") + 1])
    nums = [float(v) for v in re.findall(r"[-+]?\d*\.\d+(?:[eE][-+]?\d+)?|\d+(?:[eE][-+]?\d+)?",
                                          proc.stdout[proc.stdout.index("[") + 1:proc.stdout.index("]")])]
    L_naive = nums[2]
    # Own bounded GN/LM iteration against scipy's least_squares driven by the same
    # residual and Jacobian, from the same start, on the same record.
    prob = Problem("fopdt", [prepare(Record(t, u, y, u_before=0.0))], True, [0.0])
    x0 = prob.pack(Model("fopdt", {"K": 1.5, "T": 4.0, "L": 1.0}), [(4.0, 0.0)])
    scale = np.array([1.5, 4.0, 1.0, 1.0])
    lin = prob.linear_columns()
    jac = lambda x: numerical_jacobian(prob.residual, x, prob.residual(x), prob.lower, prob.upper, scale, lin)
    t0 = time.perf_counter()
    own = gauss_newton(prob.residual, x0, prob.lower, prob.upper, scale=scale, linear=lin)
    t_own = time.perf_counter() - t0
    t0 = time.perf_counter()
    ls = least_squares(prob.residual, x0, jac=jac, bounds=(prob.lower, prob.upper), method="trf",
                       x_scale=scale, ftol=1e-14, xtol=1e-12, gtol=1e-14)
    t_ls = time.perf_counter() - t0
    print(f"estimator from one start: own bounded GN/LM {t_own:.3f} s ({own.iterations} iterations, "
          f"cost {own.cost:.6g}, converged {own.converged}); least_squares(trf, same Jacobian) "
          f"{t_ls:.3f} s ({ls.njev} Jacobians, {ls.nfev} evaluations, cost {ls.cost:.6g})")
    print(f"1e5 samples: pidtune fit {best:.3f} s (L error {abs(L_ours - 1.37):.2e} s), "
          f"naive fit {naive_s:.2f} s (L error {abs(L_naive - 1.37):.2e} s), "
          f"speed-up {naive_s / best:.0f}x (target >= 50)")


def irregular_logs(n: int = 75_000, seed: int = 3):
    """A 75k-row log with time stamps jittered by +-50% of 1 s, and the same log resampled
    on a uniform grid of n rows (input held as logged, output interpolated)."""
    import numpy as np
    from pidtune.lti.models import Model
    from pidtune.lti.zoh import simulate

    rng = np.random.default_rng(seed)
    tj = np.cumsum(rng.uniform(0.5, 1.5, n))
    tj -= tj[0]
    tu = np.linspace(0.0, tj[-1], n)
    u = _steps(tj, rng)
    out = {}
    for s, p in (("fopdt", {"K": 2.0, "T": 50.0, "L": 13.7}),
                 ("sopdt", {"K": 2.0, "T1": 50.0, "T2": 12.0, "L": 13.7})):
        yj = 4.0 + simulate(Model(s, p), tj, u) + 0.02 * rng.standard_normal(n)
        k = np.clip(np.searchsorted(tj, tu, side="right") - 1, 0, n - 1)
        out[s] = (p, (tj, u, yj), (tu, u[k], np.interp(tu, tj, yj)))
    return out


def bench_irregular(args) -> None:
    from pidtune.identify import fit_model
    for s, (p, jit, uni) in irregular_logs().items():
        best = {"jittered": None, "uniform": None}
        fits = {}
        for _ in range(args.repeat):
            for name, (t, u, y) in (("uniform", uni), ("jittered", jit)):
                t0 = time.perf_counter()
                fits[name] = fit_model(t, u, y, s)
                dt = time.perf_counter() - t0
                best[name] = dt if best[name] is None else min(best[name], dt)
        r = fits["jittered"]
        err = {k: round(abs(r.model.params[k] - v) / r.stderr[k], 2) for k, v in p.items()}
        print(f"75k rows {s}: jittered {best['jittered']:.2f} s, uniform {best['uniform']:.2f} s, "
              f"ratio {best['jittered'] / best['uniform']:.2f} (target <= 3); jittered fit "
              f"converged {r.converged}, |error|/stderr {err}")


_PROFILE = """
import sys, time
t0 = time.perf_counter()
path = sys.argv[1]
from pidtune.io.experiment import load_experiment
from pidtune.identify import fit_model
from pidtune.io.document import dumps
import pidtune.identify.problem as problem
t1 = time.perf_counter()
exp = load_experiment(path); t2 = time.perf_counter()
sims = {"n": 0, "passes": 0}
filters = {"linear_filter": problem.linear_filter, "filter_blocks": problem.filter_blocks}
def counting(name):
    def run(num, den, x, *a, **k):
        if x.size == exp.t.size:
            sims["n"] += 1
            sims["passes"] += name == "linear_filter"
        return filters[name](num, den, x, *a, **k)
    return run
for name in filters:
    setattr(problem, name, counting(name))
gram = problem.Problem.gram
def one_pass(self, *a, **k):
    sims["passes"] += 1
    return gram(self, *a, **k)
problem.Problem.gram = one_pass
stages = {}
def seen(info):
    stages.setdefault(info["stage"], [info["elapsed"], 0])[1] = info["elapsed"]
fit = fit_model(exp.t, exp.u, exp.y, 'fopdt', progress=seen); t3 = time.perf_counter()
text = dumps({"model": fit.to_section()}, "yaml"); t4 = time.perf_counter()
ends = ", ".join(f"{k} to {v[1]:.2f} s" for k, v in stages.items())
print(f'imports {t1 - t0:.2f} s, load_experiment {t2 - t1:.2f} s, fit {t3 - t2:.2f} s ({ends}; '
      f'{sims["n"]} full-length simulations in {sims["passes"]} passes over the record), '
      f'section and YAML {t4 - t3:.2f} s')
"""


#: ``python -c`` code running pidtune's command line with pyarrow hidden (pandas does not import it).
NO_PYARROW = "import sys; sys.modules['pyarrow'] = None; from pidtune.cli import main; main(sys.argv[1:])"


def alternate(runs: dict, repeat: int) -> dict:
    """``{name: [(seconds, MB), ...]}``: each command in its own process, all of them in turn
    (A B C A B C ...), ``repeat`` times; CLI_ENV for the names starting 'bare, CLI'."""
    out = {name: [] for name in runs}
    for _ in range(repeat):
        for name, cmd in runs.items():
            out[name].append(wall(cmd, CLI_ENV if name.startswith("bare, CLI") else None))
    return out


def medians(samples: list) -> tuple[float, float]:
    import statistics
    return statistics.median(s for s, _ in samples), statistics.median(m for _, m in samples)


def bench_big(args) -> None:
    big = OUT / "fopdt_1e7.csv"
    if not big.exists():
        write_log(big, 10_000_000, 0.001, 4)
    py = sys.executable
    size = big.stat().st_size / 2 ** 20
    bare = [py, "-c", f"import pandas; pandas.read_csv({str(big)!r})"]
    ident = ["identify", str(big), "-o", str(OUT / "model_1e7.yaml")]
    runs = {
        "bare read_csv": bare,
        "bare, CLI settings": bare,
        "load_experiment": [py, "-c", "import sys; from pidtune.io.experiment import load_experiment; "
                                      f"load_experiment({str(big)!r})"],
        "pidtune identify": [py, "-m", "pidtune", *ident],
        "identify, no pyarrow": [py, "-c", NO_PYARROW, *ident],
    }
    med = {name: medians(v) for name, v in alternate(runs, args.repeat).items()}
    b_t, b_m = med["bare read_csv"]
    print(f"1e7 rows ({size:.0f} MB file), medians of {args.repeat} alternating runs, each in its own process:")
    for name, (dt, mb) in med.items():
        print(f"  {name:22s} {dt:6.2f} s ({dt / b_t:4.2f}x)  peak RSS {mb:7.0f} MB ({mb / b_m:4.2f}x)")
    for name in ("pidtune identify", "identify, no pyarrow"):
        i_t, i_m = med[name]
        print(f"  target, {name}: within 3x the time ({i_t / b_t:.2f}x: {'met' if i_t <= 3 * b_t else 'NOT met'}) "
              f"and 1.6x the peak memory ({i_m / b_m:.2f}x: {'met' if i_m <= 1.6 * b_m else 'NOT met'}) "
              f"of the bare read")
    s_t = med["bare, CLI settings"][0]
    print(f"  (against the bare read with pidtune's process settings {CLI_ENV}: "
          f"{med['pidtune identify'][0] / s_t:.2f}x the time)")
    import yaml
    p = yaml.safe_load((OUT / "model_1e7.yaml").read_text())["model"]
    print(f"  fit: {p['params']} (true {TRUE}), converged {p['converged']}, {p['iterations']} iterations")
    proc = subprocess.run([py, "-c", _PROFILE, str(big)], capture_output=True, text=True,
                          check=True, cwd=ROOT, env={**CLI_ENV, **os.environ})
    print("  inside identify: " + proc.stdout.strip())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default="cli,naive,irregular",
                    help="comma-separated sections: cli, naive, irregular, big")
    args = ap.parse_args()
    OUT.mkdir(exist_ok=True)
    sys.path.insert(0, str(ROOT))
    os.chdir(ROOT)
    for section in args.only.split(","):
        {"cli": bench_cli, "naive": bench_naive, "irregular": bench_irregular,
         "big": bench_big}[section.strip()](args)


if __name__ == "__main__":
    main()
