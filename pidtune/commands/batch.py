"""``pidtune batch``: identify, tune and report every loop of a manifest (or of a glob of logs)."""
from __future__ import annotations

import signal
import sys
from pathlib import Path

import click

__all__ = ["batch"]


def _overrides(model, kind, time_col, input_col, output_col, time_unit, delay, method, controller,
               sets, ts, horizon, gates, identify_flags: dict | None = None) -> dict:
    """The command line's identify, tune and report options, in the manifest's vocabulary.

    ``identify_flags``: the further identify options (``u_before``, ``window``, ``exclude``,
    ``outliers``, ``min_fit``, ...), None where not given.
    """
    from ..tuning.registry import parse_set

    columns = {k: v for k, v in (("time", time_col), ("input", input_col), ("output", output_col)) if v}
    identify = {k: v for k, v in (("model", model), ("kind", kind), ("delay", delay)) if v is not None}
    identify.update({k: v for k, v in (identify_flags or {}).items() if v not in (None, (), [])})
    if "exclude" in identify:
        identify["exclude"] = list(identify["exclude"])
    tune = {k: v for k, v in (("method", method), ("controller", controller), ("ts", ts)) if v is not None}
    options = parse_set(sets)
    if options:
        tune["options"] = options
    report = {k: v for k, v in (("horizon", horizon), ("fail_if", list(gates) or None)) if v is not None}
    out = {"columns": columns, "identify": identify, "tune": tune, "report": report}
    if time_unit is not None:
        out["time_unit"] = time_unit
    return {k: v for k, v in out.items() if v not in ({}, None)}


def _is_manifest(sources: tuple[str, ...]) -> bool:
    return len(sources) == 1 and Path(sources[0]).suffix.lower() in (".yaml", ".yml")


def _terminate(signum, frame):
    raise SystemExit(128 + signum)


@click.command()
@click.argument("sources", nargs=-1, required=True, metavar="MANIFEST|GLOB...")
@click.option("-o", "--out", "out", type=click.Path(file_okay=False), default=None,
              help="Output folder: one document per loop, summary.csv, summary.md, summary.html "
                   "(default: the manifest's output key).")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=None,
              help="Local worker processes (default: every core).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run on the dask.distributed scheduler at ADDRESS (e.g. tcp://127.0.0.1:8786) "
                   "instead of local processes; needs pip install 'pidtune[distributed]'.")
@click.option("--scheduler-timeout", type=click.FloatRange(min=0, min_open=True), default=10.0,
              show_default=True, help="Seconds to wait for the scheduler to answer.")
@click.option("--resume", is_flag=True,
              help="Skip loops whose document is newer than their log and was made from the same "
                   "manifest entry.")
@click.option("--format", "fmt", type=click.Choice(["yaml", "json"]), default="yaml", show_default=True,
              help="Format of the loop documents.")
@click.option("--no-plots", is_flag=True, help="No response thumbnails in summary.html.")
@click.option("--chunk-size", type=click.IntRange(min=1), default=None,
              help="Loops per task (default: about eight tasks per worker).")
@click.option("--model", "-m", default=None, help="Model structure for every loop (identify --model).")
@click.option("--kind", type=click.Choice(["auto", "step", "relay"]), default=None,
              help="Experiment kind (identify --kind).")
@click.option("--time", "time_col", default=None, help="Time column of every log.")
@click.option("--input", "input_col", default=None, help="Input column of every log.")
@click.option("--output", "output_col", default=None, help="Output column of every log.")
@click.option("--time-unit", type=click.Choice(["s", "min", "h"]), default=None,
              help="Unit of a numeric time column.")
@click.option("--delay/--no-delay", default=None, help="Estimate the delay L, or fix L = 0.")
@click.option("--u-before", "u_before", type=float, default=None, metavar="U",
              help="Input level before each log (identify --u-before).")
@click.option("--y-before", "y_before", type=float, default=None, metavar="Y",
              help="Output level before each log (identify --y-before).")
@click.option("--step-time", "step_time", type=float, default=None, metavar="T",
              help="Time of a step before each log's first row (identify --step-time).")
@click.option("--initial", type=click.Choice(["zero", "estimate"]), default=None,
              help="Initial state: zero or estimate (identify --initial).")
@click.option("--window", default=None, metavar="T0:T1", help="Fit window in log time (identify --window).")
@click.option("--exclude", multiple=True, metavar="T0:T1",
              help="Interval of log time left out of each fit (identify --exclude, repeatable).")
@click.option("--outliers", is_flag=True, default=None, help="Exclude output spikes (identify --outliers).")
@click.option("--loss", type=click.Choice(["l2", "huber"]), default=None, help="Fit loss (identify --loss).")
@click.option("--min-fit", "min_fit", type=float, default=None, metavar="PERCENT",
              help="Least fit percent of a model (identify --min-fit).")
@click.option("--exclude-clipped", "exclude_clipped", is_flag=True, default=None,
              help="Fit without a clipped output's samples (identify --exclude-clipped).")
@click.option("--sep", default=None, metavar="SEP", help="CSV delimiter of every log (identify --sep).")
@click.option("--decimal", type=click.Choice([".", ","]), default=None,
              help="Decimal mark of every log (identify --decimal).")
@click.option("--method", default=None, help="Tuning method for every loop (see pidtune methods).")
@click.option("--controller", default=None, help="Controller type: p, pi, pd, pid or pidf.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Method option (repeatable).")
@click.option("--ts", type=float, default=None, help="Sample time, s: adds the discrete controller.")
@click.option("--horizon", type=float, default=None, help="Report horizon, s.")
@click.option("--fail-if", "gates", multiple=True, metavar="EXPR",
              help="Gate on every loop's report, e.g. 'margins.ms > 1.6' (repeatable).")
def batch(sources, out, jobs, scheduler, scheduler_timeout, resume, fmt, no_plots, chunk_size,
          model, kind, time_col, input_col, output_col, time_unit, delay, method, controller, sets,
          ts, horizon, gates, **identify_flags):
    """Identify, tune and report many loops: those of the manifest MANIFEST (a .yaml file),
    or one per log that GLOB matches.

    Each loop runs as `pidtune run` would run it as a spec, one loop per worker process at
    a time; a loop that fails (bad log, failed fit, infeasible design) gets its error in
    its row and the others finish. With a manifest, the options below override every
    loop's; with a glob they are the loops' settings (--method is then needed).

    Writes LOOP.yaml per loop and summary.csv, summary.md and summary.html (sortable, with
    a response plot per loop; failed loops first, then failed gates, then the loops whose
    load IAE the new tune cuts most against their current controller). Standard output
    gets the path of summary.csv; progress goes to standard error.

    Exit codes: 0 every loop finished, 3 some loops failed (the rest finished), 1 a gate
    failed (and no loop failed), 2 the manifest or an option is invalid (no loop ran).

    \b
    Example:
      pidtune batch loops.yaml -o results/
      pidtune batch 'logs/*.csv' --method simc -o results/ --jobs 2
      pidtune batch loops.yaml -o results/ --scheduler tcp://127.0.0.1:8786
      pidtune batch loops.yaml -o results/ --resume
      pidtune batch 'logs/*.csv' --method amigo --controller pid --fail-if 'margins.ms > 1.6' -o out/
      pidtune batch 'warm/*.csv' --method simc --u-before 0 --outliers --window 60: -o out/
    """
    from ..errors import OptionError
    from ..batch import glob_manifest, load_manifest, run_batch
    from ..batch.progress import Progress, duration

    overrides = _overrides(model, kind, time_col, input_col, output_col, time_unit, delay, method,
                           controller, sets, ts, horizon, gates, identify_flags)
    if _is_manifest(sources):
        manifest = load_manifest(sources[0], overrides)
    else:
        if not method:
            raise OptionError("--method is required with a glob of logs (or list the loops in a "
                              "manifest, loops.yaml)")
        manifest = glob_manifest(list(sources), overrides)
    out = out or manifest.output
    if not out:
        raise OptionError("-o FOLDER is required (or give output: in the manifest)")
    progress = Progress(len(manifest.loops))
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        result = run_batch(manifest, out, jobs=jobs, scheduler=scheduler, timeout=scheduler_timeout,
                           resume=resume, fmt=fmt, plots=not no_plots, chunksize=chunk_size,
                           progress=progress)
    except (KeyboardInterrupt, SystemExit):
        progress.close()
        sys.stderr.write(f"pidtune: batch interrupted after {progress.done} of {progress.total} loops; "
                         f"their documents are in {out}; rerun with --resume to finish the rest\n")
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    kept = f", {len(result.resumed)} kept from an earlier run (--resume)" if result.resumed else ""
    sys.stderr.write(f"pidtune batch: {len(result.rows)} loops: {len(result.rows) - result.failed} "
                     f"finished, {result.failed} failed, {result.gates_failed} failed a gate{kept}; "
                     f"{duration(sum(result.seconds.values()))}; summary in {result.out_dir}/summary.html\n")
    sys.stdout.write(f"{result.summary['summary.csv']}\n")
    sys.stdout.flush()
    return result.exit_code
