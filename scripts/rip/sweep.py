"""Sweeps of the closed loop on Dask: many runs, one table row per run.

    from rip.sweep import sweep
    points = [{"design": "dlqr", "controller.q1": q1, "stop_time": 5.0} for q1 in (1, 10, 100)]
    table = sweep(points)                         # a LocalCluster with 2 workers on this machine
    table = sweep(points, scheduler="tcp://host:8786")   # an existing Dask cluster

A point is a flat dict:
- "plant.NAME", "controller.NAME": any parameter (or input start value) of either FMU,
  e.g. "plant.m2", "plant.theta2_0" (the initial pendulum angle), "controller.u_max";
- "design", "stop_time", "step", "ordering": the run options of rip.simulate;
- "meta.NAME": anything to carry into the table unchanged (a label, grid coordinates).

Each run becomes one row: every key of its point, the engine, K1..K4 in use, "status"
("ok", or the error that stopped the run) and every metric of rip.metrics.compute. The
points are sent to the workers as batches (one Dask task runs a batch of runs one after
the other in the worker's process, so each worker unpacks the FMUs once), and the rows
come back in the order of the points.
"""

import math
import os
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from . import metrics
from .engine import grid_steps, whole
from .master import SimulationError, simulate

RUN_OPTIONS = ("design", "stop_time", "step", "ordering")
FMU_PREFIXES = ("plant.", "controller.")
META_PREFIX = "meta."
DEFAULT_WORKERS = 2
ENGINES = ("fmpy", "native")


def default_engine():
    """'native' where rip.simulate has it and the Rust master's extension is installed, else 'fmpy'."""
    import importlib.util
    import inspect

    if "engine" not in inspect.signature(simulate).parameters or importlib.util.find_spec("rip_cosim") is None:
        return "fmpy"
    return "native"


def check_point(point):
    """Refuse a point with a key that is neither a run option, an FMU parameter nor meta."""
    for key in point:
        if not (key in RUN_OPTIONS or key.startswith(FMU_PREFIXES + (META_PREFIX,))):
            raise ValueError(f"sweep point key {key!r}: expected one of {RUN_OPTIONS}, "
                             f"'plant.NAME', 'controller.NAME' or 'meta.NAME'")


def simulate_kwargs(point):
    """The rip.simulate() arguments of a point."""
    check_point(point)
    kw = {k: point[k] for k in RUN_OPTIONS if k in point}
    kw["plant_parameters"] = {k[len("plant."):]: v for k, v in point.items() if k.startswith("plant.")}
    kw["controller_parameters"] = {k[len("controller."):]: v for k, v in point.items() if k.startswith("controller.")}
    return kw


def _row(point, engine, result=None, error=None):
    """A table row: the point, the engine, and K, status and the metrics of the run (or its error)."""
    row = dict(point)
    row["engine"] = engine
    if error is not None:
        text = str(error).strip()
        row["status"] = text.splitlines()[0] if text else type(error).__name__
        return row
    row.update({f"K{i}": float(k) for i, k in enumerate(result.gains, start=1)})
    row["status"] = "ok"
    row.update(metrics.compute(result))
    return row


def run_point(point, engine="fmpy"):
    """One run of a point: its table row (the point, K, status and every metric)."""
    if engine not in ENGINES:
        raise ValueError(f"engine {engine!r}: must be one of {ENGINES}")
    try:
        kw = simulate_kwargs(point)
        result = simulate(**kw) if engine == "fmpy" else simulate(**kw, engine=engine)
    except (SimulationError, ValueError, KeyError) as e:
        return _row(point, engine, error=e)
    return _row(point, engine, result)


def _native_rows(points, threads=1):
    """The rows of a batch through the native master: one native call per group of points that
    share the time grid and ordering, on `threads` threads, the metrics computed in the call
    (cosim's metrics module, rip.metrics' definitions): no trajectory moves through Python."""
    from .native import Loop

    loop = Loop.cached()
    rows = [None] * len(points)
    groups = {}
    for i, point in enumerate(points):
        kw = simulate_kwargs(point)
        grid = tuple(kw.pop(k, default) for k, default in (("stop_time", 10.0), ("step", 1e-3),
                                                             ("ordering", "gauss-seidel")))
        groups.setdefault(grid, []).append((i, kw))
    for (stop_time, step, ordering), members in groups.items():
        try:
            outcomes = loop.run_batch_metrics([kw for _, kw in members], stop_time=stop_time, step=step,
                                              ordering=ordering, threads=threads)
        except (SimulationError, ValueError, KeyError) as e:  # the whole group refused: one row each
            outcomes = [{"error": e}] * len(members)
        for (i, _), outcome in zip(members, outcomes, strict=True):
            if outcome["error"] is not None:
                rows[i] = _row(points[i], "native", error=outcome["error"])
                continue
            row = dict(points[i], engine="native")
            row.update({f"K{k}": float(g) for k, g in enumerate(outcome["gains"], start=1)})
            row["status"] = "ok"
            row.update(outcome["metrics"])
            rows[i] = row
    return rows


def run_batch(points, engine="fmpy", threads=1):
    """One Dask task: the rows of a batch of points (native: on `threads` threads)."""
    if engine == "native":
        return _native_rows(points, threads)
    return [run_point(p, engine) for p in points]


def batches(points, batch_size):
    return [points[i:i + batch_size] for i in range(0, len(points), batch_size)]


def default_batch_size(n_points, n_workers):
    """About 16 tasks per worker (an even load and a progress bar that moves), at most 100 runs each."""
    return max(1, min(100, math.ceil(n_points / (16 * max(1, n_workers)))))


def whole_number(text, why):
    """`text` as a whole number >= 1, for argparse; `why` says what a smaller one would mean."""
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: {why}")
    return value


def output_folder(parser, option, path, file=False):
    """Makes the folder of an output option (`path` itself, or its parent if it names a `file`)
    before anything runs; a parser error naming `option` if it cannot be made (a file in its way,
    a place that cannot be written)."""
    folder = Path(path).parent if file else Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        parser.error(f"{option} {path}: the folder {folder} cannot be made ({e.strerror})")


def worker_count(text):
    """argparse type of --workers (a LocalCluster of 0 workers waits for ever)."""
    return whole_number(text, "a LocalCluster needs at least 1 worker")


def thread_count(text):
    """argparse type of --threads."""
    return whole_number(text, "a task runs on at least 1 thread")


def cores():
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


# What a LocalCluster's servers (its scheduler here, its nannies and workers) do besides the runs,
# done less often or not at all: a task is one native call that lets go of the GIL, so the event
# loops stay responsive and Dask's profiler would see nothing of it. Its sampling every 10 ms took
# 2 to 7 % of the workers' CPU time in a sweep; the loops' responsiveness tick (every 20 ms by
# default) and the system monitor of CPU, memory and network for the dashboard (every 0.5 s) took,
# idle, 5 to 8 % of a core in this process and 2.4 to 3.0 % in each worker, against 2.0 to 2.6 %
# and 1.0 % with these settings.
QUIET_SERVERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


def local_cluster(n_workers=DEFAULT_WORKERS):
    """A LocalCluster of single-threaded worker processes (the FMUs' runs are CPU bound) whose
    servers keep their own work out of the runs' way (QUIET_SERVERS)."""
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set(QUIET_SERVERS):  # the scheduler and the workers take it from here
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address=":0")  # any free port: several clusters may run at once


@contextmanager
def dask_client(scheduler=None, n_workers=DEFAULT_WORKERS):
    """A Client of the scheduler at `scheduler` ('tcp://host:8786'), or of a new LocalCluster
    with n_workers processes; closed (with the LocalCluster) on leaving."""
    from dask.distributed import Client

    cluster = local_cluster(n_workers) if scheduler is None else None
    try:
        client = Client(cluster if cluster is not None else scheduler)
    except OSError as e:  # TimeoutError among them
        if cluster is not None:
            cluster.close()
        raise ConnectionError(f"scheduler {scheduler!r}: cannot connect: {e}") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def sweep(points, engine=None, scheduler=None, client=None, n_workers=DEFAULT_WORKERS, batch_size=None,
          progress=True, threads=None):
    """Run every point on Dask and return a pandas DataFrame, one row per point, in order.

    engine: 'native' or 'fmpy' (None: default_engine()).
    scheduler: address of an existing Dask scheduler ('tcp://host:8786'); its workers need
      this repository's scripts/ on their PYTHONPATH and the built dist/ at the same path.
    client: an open dask.distributed.Client to use (instead of scheduler), e.g. from
      dask_client() to share one cluster between sweeps.
    Neither: a LocalCluster with n_workers single-threaded processes, closed at the end.
    progress: show dask.distributed's progress bar while the tasks run, when standard output is
      a terminal (in a log file its redrawing would be thousands of lines).
    threads: native runs at once in each task (None: the cores of this machine shared among the
      workers of a LocalCluster here, 1 on a scheduler's); the rows are the same bits. The fmpy
      engine runs a task's points one after the other: more than 1 is refused.
    """
    points = [dict(p) for p in points]
    for p in points:
        check_point(p)
    engine = engine or default_engine()
    if engine not in ENGINES:
        raise ValueError(f"engine {engine!r}: must be one of {ENGINES}")
    if scheduler is not None and client is not None:
        raise ValueError("give scheduler or client, not both")
    threads = whole("threads", threads, none="the cores shared among the workers")
    batch_size = whole("batch_size", batch_size, none="about 16 batches per worker")
    n_workers = whole("n_workers", n_workers)
    if engine == "fmpy" and threads not in (None, 1):
        raise ValueError(f"threads {threads}: the fmpy engine runs a task's points one after the other "
                         "(threads are the native engine's)")
    if client is None:
        if threads is None and scheduler is None and engine == "native":
            threads = max(1, cores() // n_workers)
        with dask_client(scheduler, n_workers) as own:
            return sweep(points, engine=engine, client=own, batch_size=batch_size, progress=progress,
                         threads=threads)

    import pandas as pd
    from dask.distributed import as_completed
    from dask.distributed import progress as progress_bar

    workers = max(1, len(client.scheduler_info(n_workers=-1)["workers"]))
    size = batch_size or default_batch_size(len(points), workers)
    # pure=False: a run is a computation to do, never a cached result of another task
    futures = client.map(run_batch, batches(points, size), engine=engine, threads=threads or 1, pure=False)
    if progress and sys.stdout.isatty():
        progress_bar(futures)
        print()
    # Each batch's rows are fetched as soon as it is done, while the others run: a gather of all
    # would wait for the last and then fetch every batch (60 to 100 ms per 2,000 runs here).
    position = {future.key: i for i, future in enumerate(futures)}
    done = [None] * len(futures)
    for future, batch in as_completed(futures, with_results=True):
        done[position[future.key]] = batch
    rows = [row for batch in done for row in batch]
    table = pd.DataFrame(rows)
    table.insert(0, "run", np.arange(len(table)))
    return table


def write_table(table, path_stem):
    """The table as PATH_STEM.csv and, where pyarrow is installed, PATH_STEM.parquet."""
    path_stem = Path(path_stem)
    path_stem.parent.mkdir(parents=True, exist_ok=True)
    written = [path_stem.with_suffix(".csv")]
    table.to_csv(written[0], index=False, float_format="%.17g")
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return written
    written.append(path_stem.with_suffix(".parquet"))
    table.to_parquet(written[-1], index=False)
    return written


def pareto_front(x, y):
    """Mask of the points (x_i, y_i) that no other point dominates, both to be minimized.

    j dominates i when x_j <= x_i and y_j <= y_i with one of them strictly smaller; equal
    points do not dominate each other. Points with a nan (a run that did not settle) are
    never on the front and dominate nothing. A sweep in lexicographic order: O(n log n).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"pareto_front: x and y must be 1-D of one length, got {x.shape} and {y.shape}")
    front = np.zeros(len(x), dtype=bool)
    valid = np.flatnonzero(~(np.isnan(x) | np.isnan(y)))
    order = valid[np.lexsort((y[valid], x[valid]))]
    best_y, best_x = np.inf, np.inf  # lowest y so far, and the lowest x that has it
    for i in order:
        if y[i] < best_y:
            front[i] = True
            best_y, best_x = y[i], x[i]
        elif y[i] == best_y and x[i] == best_x:
            front[i] = True  # an equal copy of a front point
    return front


def benchmark_points(n_runs, stop_time=10.0):
    """n_runs of the paper's loop (LQR Q3, 1 ms steps), each with its own pendulum mass (so no
    two runs are the same)."""
    masses = np.linspace(0.9, 1.1, n_runs) * 0.022
    return [{"design": "dlqr", "stop_time": stop_time, "plant.m2": m} for m in masses]


# The sweep benchmark runs in rounds of at most this many runs, its bound measured between them:
# this machine's speed moves by tens of percent within a minute, and a bound measured only before
# and after a 30 s sweep follows it less closely.
ROUND_RUNS = 2000


def benchmark(n_runs, engine=None, scheduler=None, n_workers=DEFAULT_WORKERS, stop_time=10.0, threads=None,
              measure=None):
    """n_runs of benchmark_points through sweep() on one client, in rounds of at most ROUND_RUNS;
    returns ((runs, wall time) of each round, the table, the measurements). `measure(points)`,
    when given, is called before the first round and after each round, outside the timed sweeps."""
    import time

    import pandas as pd

    rounds = batches(benchmark_points(n_runs, stop_time), ROUND_RUNS)
    engine = engine or default_engine()
    if threads is None and scheduler is None and engine == "native":
        threads = max(1, cores() // n_workers)
    timed, tables, measured = [], [], []
    with dask_client(scheduler, n_workers) as client:
        if measure is not None:
            measured.append(measure(rounds[0]))
        for points in rounds:
            start = time.perf_counter()
            tables.append(sweep(points, engine=engine, client=client, threads=threads))
            timed.append((len(points), time.perf_counter() - start))
            if measure is not None:
                measured.append(measure(points))
    table = pd.concat(tables, ignore_index=True)
    table["run"] = np.arange(len(table))
    return timed, table, measured


def fmus_alone_per_run(points, sample=120, threads=None):
    """CPU seconds per run of the FMUs alone (each instantiated and initialized, then stepped
    through the run with its inputs replayed, nothing read: the floor of any master), the mean
    over `sample` of the points, measured on `threads` threads at once (None: one per core), so
    that every core is as busy as in the sweep: on a machine whose cores slow each other down
    (shared caches, a host's other guests), one core alone would set a bound the sweep's cores
    cannot reach."""
    from concurrent.futures import ThreadPoolExecutor

    from .native import Loop, _parameters
    from .master import scenario

    loop = Loop.cached()
    chosen = points[:: max(1, len(points) // sample)][:sample]

    def seconds(point):  # the native call lets go of the GIL: the threads step at once
        kw = simulate_kwargs(point)
        stop_time, step = kw.pop("stop_time", 10.0), kw.pop("step", 1e-3)
        kw.pop("ordering", None)
        parameters = _parameters(*scenario(**kw))
        alone = loop.system.fmus_alone(stop_time, step, parameters=parameters,
                                       record=[n for n in metrics.NEEDS if n not in metrics.AT_END])
        return sum(steps + init for _, steps, init in alone)

    with ThreadPoolExecutor(max_workers=threads or cores()) as pool:
        return sum(pool.map(seconds, chosen)) / len(chosen)


def main(argv=None):
    """python -m rip.sweep --runs 10000: the measured wall time of a sweep, beside the bound the
    FMUs alone set on this machine's cores."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m rip.sweep", description=main.__doc__)
    p.add_argument("--runs", type=lambda text: whole_number(text, "a sweep has at least 1 run"), default=1000,
                   help="number of runs (default 1000)")
    p.add_argument("--stop-time", type=float, default=10.0, help="length of each run in s (default 10)")
    p.add_argument("--engine", choices=ENGINES, help="default: native where built, else fmpy")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (default: a LocalCluster)")
    p.add_argument("--workers", type=worker_count, default=DEFAULT_WORKERS, help="LocalCluster worker processes (default 2)")
    p.add_argument("--threads", type=thread_count,
                   help="native runs at once per task (default: the cores shared among the workers)")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = p.parse_args(argv)
    try:
        grid_steps("gauss-seidel", args.stop_time, 1e-3, 0.0)  # the runs' grid: 1 ms steps from 0
    except ValueError as e:
        p.error(f"--stop-time {args.stop_time:g}: {e}")
    if args.scheduler and any(a.split("=", 1)[0] == "--workers" for a in argv):
        p.error("--workers sizes the LocalCluster made here; with --scheduler its own workers run")
    engine = args.engine or default_engine()
    if engine == "fmpy" and args.threads not in (None, 1):
        p.error(f"--threads {args.threads}: the fmpy engine runs a task's points one after the other "
                "(threads are the native engine's)")
    threads = args.threads or (1 if args.scheduler or engine == "fmpy" else max(1, cores() // args.workers))
    # The bound is measured here, on this machine's cores, before the first round and after each:
    # a machine whose speed changes meanwhile shows it as the difference of two measurements.
    bounded = engine == "native" and not args.scheduler
    n = cores()
    try:
        rounds, table, measured = benchmark(args.runs, engine, args.scheduler, args.workers, args.stop_time,
                                             threads, measure=fmus_alone_per_run if bounded else None)
    except ConnectionError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    ok = int((table["status"] == "ok").sum())
    engine = table["engine"].iloc[0]  # the engine the runs report
    where = args.scheduler or f"a LocalCluster of {args.workers} workers x {threads} threads"
    sizes, seconds = zip(*rounds)
    in_rounds = f" in {len(rounds)} rounds of up to {ROUND_RUNS} runs" if len(rounds) > 1 else ""
    total = sum(seconds)
    print(f"{args.runs} runs of {args.stop_time:g} s (LQR Q3, 1 ms steps, {engine} engine, metrics included) on "
          f"{where}{in_rounds}: {total:.1f} s wall time, {1e3 * total / args.runs:.2f} ms per run, {ok} ok")
    if bounded:
        # each round's bound: the mean of the measurements just before and just after it
        bounds = [(a + b) / 2 * size / n for a, b, size in zip(measured, measured[1:], sizes)]
        bound = sum(bounds)
        if len(sizes) == 1:
            when = (f"{1e3 * measured[0]:.2f} ms of CPU per run before the sweep and {1e3 * measured[1]:.2f} after "
                    "(means of a sample of the same runs)")
        else:
            when = (f"{1e3 * min(measured):.2f} to {1e3 * max(measured):.2f} ms of CPU per run, measured before the "
                    "first round and after each (means of a sample of its runs)")
        share = "" if len(sizes) == 1 else (
            " (rounds: " + ", ".join(f"{100 * b / t:.0f}" for b, t in zip(bounds, seconds)) + " %)")
        print(f"the FMUs alone (instantiated, initialized and stepped, on the {n} cores at once): {when}, so "
              f"{bound:.1f} s on {n} cores: the sweep runs at {100 * bound / total:.0f} % of that bound{share} "
              "(target >= 75 %; >= 10^4 runs in <= 60 s)")
        changes = [b / a - 1 for a, b in zip(measured, measured[1:])]
        change = max(changes, key=abs)
        if abs(change) > 0.1:
            moved = f"{100 * abs(change):.0f} % {'slower' if change > 0 else 'faster'}"
            between = "after the sweep than before it" if len(sizes) == 1 else "after one round than before it"
            print(f"warning: the FMUs alone ran {moved} {between}: this machine's speed changed while it was "
                  "measured, and the percentage is uncertain by as much")
    else:
        why = ("the runs ran on the scheduler's workers, whose cores this machine cannot measure" if args.scheduler
               else "it is measured with the native engine's FMUs alone, which the fmpy engine does not have")
        print(f"no FMUs-alone bound: {why}")
    return 0

if __name__ == "__main__":
    raise SystemExit(main())
