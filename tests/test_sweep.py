"""rip.sweep: runs on a Dask LocalCluster equal the same runs one by one; the Pareto front;
the table's columns."""

import csv
import itertools
import re

import numpy as np
import pytest

from rip import metrics, simulate
from rip import sweep as rs

STOP = 0.3  # s: short runs, the tests are about the sweep machinery

POINTS = [
    {"design": "dlqr", "controller.q1": 100.0, "controller.q2": 20.0, "controller.q3": 10.0, "stop_time": STOP,
     "meta.label": "Q3"},
    {"design": "dlqr", "controller.r": 0.1, "plant.m2": 0.024, "plant.theta2_0": 0.2, "stop_time": STOP},
    {"design": "pole_placement", "controller.p1_re": -3.0, "controller.p2_re": -3.0, "controller.u_max": 4.0,
     "stop_time": STOP, "step": 2e-3},
    {"design": "lqr", "controller.r": -1.0, "stop_time": STOP},  # refused by the controller: a row with its error
    {"design": "manual", "controller.manual_K1": -2.0, "controller.manual_K2": -60.0, "controller.manual_K3": -1.5,
     "controller.manual_K4": -8.0, "ordering": "jacobi", "stop_time": STOP},
]


def _one_by_one(point):
    """The same run through rip.simulate's own arguments, written out by hand."""
    kw = {"stop_time": point["stop_time"], "step": point.get("step", 1e-3), "ordering": point.get("ordering",
                                                                                              "gauss-seidel")}
    return simulate(design=point["design"], **kw,
                    plant_parameters={k[6:]: v for k, v in point.items() if k.startswith("plant.")},
                    controller_parameters={k[11:]: v for k, v in point.items() if k.startswith("controller.")})


@pytest.fixture(scope="module")
def swept():
    # batches of 2 over 2 worker processes: the rows must still come back in the points' order
    return rs.sweep(POINTS, engine="fmpy", n_workers=2, batch_size=2, progress=False)


def test_local_cluster_sweep_equals_the_runs_one_by_one(swept):
    assert list(swept["run"]) == list(range(len(POINTS)))
    for point, (_, row) in zip(POINTS, swept.iterrows(), strict=True):
        for key, value in point.items():
            assert row[key] == value
        if point.get("controller.r", 1.0) < 0:
            assert row["status"] != "ok" and "r" in row["status"]
            assert np.isnan(row["effort"]) and np.isnan(row["K1"])
            continue
        result = _one_by_one(point)
        expected = metrics.compute(result)
        assert row["status"] == "ok"
        # FMU computations replayed in another process: bit for bit
        assert [row[f"K{i}"] for i in range(1, 5)] == list(result.gains)
        assert row["effort"] == result.controller["effort"][-1]
        assert row["cost"] == result.controller["cost"][-1]
        for name, value in expected.items():
            assert row[name] == value or (np.isnan(row[name]) and np.isnan(value)), name


def test_rows_come_back_in_the_points_order_whatever_order_the_batches_end_in():
    """The first batch is the longest run: the others end before it, and its row stays first."""
    stop_times = [200.0, 0.01, 0.01, 0.01, 0.01]
    points = [{"design": "dlqr", "stop_time": t, "meta.label": f"p{i}"} for i, t in enumerate(stop_times)]
    table = rs.sweep(points, engine="native", n_workers=2, batch_size=1, progress=False, threads=1)
    assert list(table["meta.label"]) == [p["meta.label"] for p in points]
    assert list(table["stop_time"]) == stop_times
    assert (table["status"] == "ok").all()


@pytest.mark.parametrize("kw, message", [
    (dict(batch_size=0), "batch_size = 0: must be a whole number >= 1"),
    (dict(batch_size=-1), "batch_size = -1: must be a whole number >= 1"),  # it ran no point at all
    (dict(batch_size=1.5), "batch_size = 1.5: must be a whole number >= 1"),
    (dict(n_workers=0), "n_workers = 0: must be a whole number >= 1"),
    (dict(threads=True), "threads = True: must be a whole number >= 1"),
])
def test_a_bad_batch_size_worker_count_or_thread_count_is_refused_before_any_cluster(kw, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        rs.sweep(POINTS[:1], engine="native", progress=False, **kw)


def test_threads_are_refused_for_the_fmpy_engine_which_would_not_use_them():
    with pytest.raises(ValueError, match="threads 2: the fmpy engine runs a task's points one after the other"):
        rs.sweep(POINTS[:1], engine="fmpy", threads=2, progress=False)


def test_sweep_rows_differ_where_the_points_differ(swept):
    """Not one run copied into every row: the swept parameters change what was measured."""
    ok = swept[swept["status"] == "ok"]
    assert ok["effort"].nunique() == len(ok)
    assert ok["K2"].nunique() == len(ok)
    # the voltage limit of point 2 is honoured by the run
    assert 0 < ok.loc[2, "peak_voltage"] <= 4.0


def test_table_has_every_parameter_and_metric_as_columns(swept, tmp_path):
    paths = rs.write_table(swept, tmp_path / "sweep")
    assert paths[0].name == "sweep.csv"
    with open(paths[0]) as f:
        reader = csv.DictReader(f)
        header, rows = reader.fieldnames, list(reader)
    point_keys = list(dict.fromkeys(k for p in POINTS for k in p))
    metric_keys = list(metrics.compute(_one_by_one(POINTS[0])))
    assert set(header) == {"run", "engine", "status", "K1", "K2", "K3", "K4", *point_keys, *metric_keys}
    assert len(rows) == len(POINTS)
    assert float(rows[1]["plant.m2"]) == 0.024 and rows[0]["meta.label"] == "Q3"
    # full precision in the CSV: the values read back are the same doubles
    assert [float(r["effort"]) for r in rows if r["status"] == "ok"] == list(swept.loc[swept["status"] == "ok",
                                                                                       "effort"])
    if len(paths) > 1:
        import pandas as pd

        back = pd.read_parquet(paths[1])
        assert list(back.columns) == list(swept.columns)
        assert back["effort"].equals(swept["effort"])


def test_a_point_with_an_unknown_key_is_refused_by_name():
    with pytest.raises(ValueError, match="'m2'"):
        rs.sweep([{"m2": 0.03}], engine="fmpy", progress=False)
    with pytest.raises(ValueError, match="engine 'matlab'"):
        rs.sweep([{"plant.m2": 0.03}], engine="matlab", progress=False)


def _dominated_brute_force(points, i):
    xi, yi = points[i]
    return any(xj <= xi and yj <= yi and (xj < xi or yj < yi) for j, (xj, yj) in enumerate(points)
               if j != i and not (np.isnan(xj) or np.isnan(yj)))


@pytest.mark.parametrize("seed", range(5))
def test_pareto_front_equals_a_brute_force_check(seed):
    rng = np.random.default_rng(seed)
    # small integers: many ties and exact copies; some nan (runs that did not settle)
    xy = rng.integers(0, 12, size=(150, 2)).astype(float)
    xy[rng.random(150) < 0.1, rng.integers(0, 2)] = np.nan
    front = rs.pareto_front(xy[:, 0], xy[:, 1])
    expected = [not (np.isnan(x) or np.isnan(y)) and not _dominated_brute_force(xy, i)
                for i, (x, y) in enumerate(xy)]
    assert list(front) == expected
    assert front.any()


def test_pareto_front_of_a_known_set():
    x = [1.0, 2.0, 3.0, 2.0, 1.0, np.nan, 4.0]
    y = [5.0, 2.0, 1.0, 3.0, 5.0, 0.0, 1.0]
    # (1,5) twice: equal copies both stay; (2,3) dominated by (2,2); (4,1) by (3,1); nan never
    assert list(rs.pareto_front(x, y)) == [True, True, True, False, True, False, False]
    assert not rs.pareto_front([], []).any()
    with pytest.raises(ValueError, match="1-D"):
        rs.pareto_front([1.0, 2.0], [1.0])


def test_batches_cover_every_point_once():
    pts = [{"plant.m2": float(i)} for i in range(23)]
    for size in (1, 5, 23, 50):
        got = list(itertools.chain.from_iterable(rs.batches(pts, size)))
        assert got == pts
        assert all(len(b) <= size for b in rs.batches(pts, size))


def test_design_space_scenario_writes_the_three_analyses(tmp_path, capsys):
    """./scripts/run --scenario design-space at a tiny scale and a short horizon: every table,
    figure and report section, through one LocalCluster."""
    from rip import __main__ as cli

    assert cli.main(["--scenario", "design-space", "--scale", "0.01", "--stop-time", "1", "--engine", "fmpy",
                     "--out", str(tmp_path)]) == 0
    out = tmp_path / "design-space"
    for name in ("energy", "attraction", "robustness"):
        assert (out / f"{name}.csv").stat().st_size > 0
    for png in ("energy_vs_speed.png", "region_of_attraction.png", "robustness.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "report.md").read_text()
    for title in ("Energy against speed", "Region of attraction", "Robustness", "Wall time"):
        assert f"## {title}" in text
    assert "Scale 0.01 of the full grids" in text and "maps of 2 x 2 per design" in text
    import pandas as pd

    robust = pd.read_csv(out / "robustness.csv")
    # the plants differ within +-10 %, the controller's design model stays nominal
    assert robust["plant.m2"].between(0.022 * 0.9, 0.022 * 1.1).all() and robust["plant.m2"].nunique() > 1
    assert "controller.m2" not in robust.columns
    assert set(robust["meta.design"]) == {"FSF", "LQR Q1", "LQR Q2", "LQR Q3"}
    assert "Robustness" in capsys.readouterr().out


@pytest.mark.parametrize("scale", ["0", "-1", "nan", "inf"])
def test_design_space_refuses_design_and_a_bad_scale(tmp_path, capsys, scale):
    from rip import __main__ as cli

    with pytest.raises(SystemExit):
        cli.main(["--scenario", "design-space", "--design", "dlqr"])
    capsys.readouterr()
    assert cli.main(["--scenario", "design-space", "--scale", scale, "--out", str(tmp_path)]) == 1
    assert f"error: --scale {float(scale)}: must be a finite number > 0" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--runs", "0"], "argument --runs: '0': a sweep has at least 1 run"),
    (["--runs", "1.5"], "argument --runs: '1.5' is not a whole number"),
    (["--stop-time", "inf"], "--stop-time inf: stop_time = inf: must be a finite number of seconds"),
    (["--stop-time", "0.0105"], "--stop-time 0.0105: stop_time - start_time = 0.0105 is not a multiple of step"),
    (["--threads", "0"], "argument --threads: '0': a task runs on at least 1 thread"),
    (["--engine", "fmpy", "--threads", "2"], "--threads 2: the fmpy engine runs a task's points one after the other"),
])
def test_the_sweep_benchmark_refuses_bad_options_before_it_runs(capsys, argv, message):
    with pytest.raises(SystemExit) as e:
        rs.main(argv)
    assert e.value.code == 2 and message in capsys.readouterr().err


# Seconds per run large enough that the bound of their mean (4.1 s, 5.0 s for 4 runs on 2 cores)
# differs from the bound of either measurement alone.
@pytest.mark.parametrize("alone, warned", [((2.0, 2.1), None), ((2.0, 3.0), "50 % slower")])
def test_the_sweep_benchmark_measures_its_bound_before_and_after_and_says_if_it_moved(
        monkeypatch, capsys, alone, warned):
    """The bound is the mean of the FMUs alone measured just before and just after the sweep; a
    machine whose speed changed between the two (here the second measurement made 50 % longer)
    is said to have changed, since the percentage is then uncertain by as much."""
    measured = iter(alone)
    monkeypatch.setattr(rs, "fmus_alone_per_run", lambda points: next(measured))
    assert rs.main(["--runs", "4", "--stop-time", "0.3", "--engine", "native"]) == 0
    out = capsys.readouterr().out
    assert "4 runs of 0.3 s" in out and "4 ok" in out, out
    before, after = (f"{1e3 * a:.2f}" for a in alone)
    assert (f"the FMUs alone (instantiated, initialized and stepped, on the {rs.cores()} cores at once): {before} "
            f"ms of CPU per run before the sweep and {after} after") in out, out
    bound = sum(alone) / 2 * 4 / rs.cores()  # the mean of the two, for 4 runs on these cores
    assert f"so {bound:.1f} s on {rs.cores()} cores: the sweep runs at" in out, out
    if warned is None:
        assert "warning" not in out, out
    else:
        assert f"warning: the FMUs alone ran {warned} after the sweep than before it" in out, out


def test_the_sweep_benchmark_on_fmpy_says_it_has_no_bound_and_why(capsys):
    assert rs.main(["--runs", "2", "--stop-time", "0.01", "--engine", "fmpy"]) == 0
    out = capsys.readouterr().out
    assert "fmpy engine" in out and "x 1 threads" in out, out
    assert "no FMUs-alone bound: it is measured with the native engine's FMUs alone" in out, out
    assert "of that bound" not in out, out


def test_a_sweep_in_rounds_bounds_each_round_by_the_measurements_around_it(monkeypatch, capsys):
    """In rounds (here 2 of 2 runs), the bound is measured before the first round and after each,
    each round bounded by the mean of the two around it, so that it follows a machine whose speed
    moves during the sweep; a move between two measurements is said."""
    measured = iter((2.0, 2.0, 3.0))
    monkeypatch.setattr(rs, "fmus_alone_per_run", lambda points: next(measured))
    monkeypatch.setattr(rs, "ROUND_RUNS", 2)
    assert rs.main(["--runs", "4", "--stop-time", "0.3", "--engine", "native"]) == 0
    out = capsys.readouterr().out
    assert "4 runs of 0.3 s" in out and "in 2 rounds of up to 2 runs" in out and "4 ok" in out, out
    assert ("2000.00 to 3000.00 ms of CPU per run, measured before the first round and after each" in out), out
    bound = (2.0 * 2 + 2.5 * 2) / rs.cores()  # round 1 between 2.0 and 2.0, round 2 between 2.0 and 3.0
    assert f"so {bound:.1f} s on {rs.cores()} cores: the sweep runs at" in out, out
    assert "warning: the FMUs alone ran 50 % slower after one round than before it" in out, out
    assert next(measured, None) is None  # three measurements, no more


def test_the_bound_counts_each_fmus_initialization_as_well_as_its_steps(monkeypatch):
    """Every run instantiates and initializes its FMUs whatever the master, so the FMUs-alone
    time per run the bound is made of is their steps plus that, for each FMU."""
    import rip.native

    class System:
        def fmus_alone(self, stop_time, step, parameters, record):
            return [("plant", 2.0, 0.5), ("controller", 1.0, 0.25)]  # (steps, initialization) in s

    class Loop:
        system = System()

    monkeypatch.setattr(rip.native.Loop, "cached", classmethod(lambda cls: Loop()))
    assert rs.fmus_alone_per_run(rs.benchmark_points(3, 0.1)) == 3.75


def test_the_bound_steps_the_fmus_alone_on_every_core_at_once(monkeypatch):
    """The sweep keeps every core busy, so its bound is measured with every core busy too: the
    samples run on one thread per core at once (each waits here until the others have started,
    which would never happen one after the other)."""
    import threading

    import rip.native

    monkeypatch.setattr(rs, "cores", lambda: 3)
    started = threading.Barrier(3, timeout=30)

    class System:
        def fmus_alone(self, stop_time, step, parameters, record):
            started.wait()
            return [("plant", 2.0, 0.5), ("controller", 1.0, 0.25)]

    class Loop:
        system = System()

    monkeypatch.setattr(rip.native.Loop, "cached", classmethod(lambda cls: Loop()))
    assert rs.fmus_alone_per_run(rs.benchmark_points(6, 0.1), sample=6) == 3.75


def test_a_scheduler_that_does_not_answer_is_an_error_naming_it(tmp_path, capsys):
    """No scheduler at the address: the error names it, and the command line says it without a
    traceback."""
    import dask

    from rip import __main__ as cli

    address = "tcp://127.0.0.1:1"  # nothing listens on port 1 of this machine
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        with pytest.raises(ConnectionError, match=f"scheduler '{address}': cannot connect"):
            rs.sweep(POINTS[:1], engine="fmpy", scheduler=address, progress=False)
        status = cli.main(["--scenario", "design-space", "--scheduler", address, "--scale", "0.001",
                           "--out", str(tmp_path)])
    assert status == 1 and f"error: scheduler '{address}': cannot connect" in capsys.readouterr().err


def test_sweep_on_an_existing_cluster_by_its_address(swept):
    """--scheduler ADDRESS: the sweep connects to a running scheduler and leaves it running."""
    with rs.local_cluster(n_workers=1) as cluster:
        table = rs.sweep(POINTS[:2], engine="fmpy", scheduler=cluster.scheduler_address, progress=False)
        assert cluster.scheduler.status.name == "running"
    for col in ("K1", "effort", "theta2_peak", "theta2_settling_time"):
        np.testing.assert_array_equal(table[col], swept[col][:2])  # nan equals nan here


def test_the_local_clusters_servers_keep_their_own_work_out_of_the_runs_way():
    """A task is one native call, which Dask's profiler cannot see into: the LocalCluster's
    workers run without it, and its scheduler and workers tick and monitor the system every 1 s
    and 5 s instead of every 20 ms and 0.5 s (all of it took CPU from the runs), while the rest of
    this process keeps Dask's own settings."""
    import dask
    from dask.distributed import Client

    def periods(dask_worker=None, dask_scheduler=None):  # ms, as the servers run them
        server = dask_worker or dask_scheduler
        return {name: server.periodic_callbacks[name].callback_time for name in ("tick", "monitor")}

    with rs.local_cluster(n_workers=2) as cluster, Client(cluster) as client:
        profiling = client.run(lambda: dask.config.get("distributed.worker.profile.enabled"))
        workers = client.run(periods)
        scheduler = client.run_on_scheduler(periods)
    assert len(profiling) == 2 and not any(profiling.values()), profiling
    assert list(workers.values()) == [{"tick": 1000, "monitor": 5000}] * 2, workers
    assert scheduler == {"tick": 1000, "monitor": 5000}, scheduler
    assert dask.config.get("distributed.worker.profile.enabled")
    assert dask.config.get("distributed.admin.tick.interval") == "20ms"


def test_lqr_q3_has_the_least_q3_cost_of_the_energy_designs():
    """An independent oracle for the energy analysis: on the linearized plant, the discrete LQR
    designed with Q3, R = 1 minimizes Ts * sum(x'Q3x + u^2), which is the controller's cost
    output with those weights, so no other design of the sweep may cost less."""
    from types import SimpleNamespace

    from rip import design_space as ds
    from rip import paper

    args = SimpleNamespace(x0=paper.X0, stop_time=10.0, step=1e-3, ordering="gauss-seidel", scale=0.0005,
                           plant_parameters={"linear": True}, controller_parameters={}, engine="fmpy",
                           client=None, scheduler=None, workers=2)
    _, pp = ds.energy_points(args)
    points = [ds.paper_point("LQR Q3") | ds.Q3_COST | ds._common(args)] + [p | ds.Q3_COST for p in pp]
    # LQR designs with other weights, run with their own gains and the Q3 cost weights
    others = [{"controller.q1": 10.0}, {"controller.q2": 200.0}, {"controller.r": 0.2}, {"controller.q3": 1.0}]
    for change in others:
        design = simulate(design="dlqr", q=(100, 20, 10, 1), r=1.0, stop_time=1e-3,
                          controller_parameters={k.split(".")[1]: v for k, v in change.items()})
        points.append(ds._common(args) | ds.Q3_COST | {"design": "manual"}
                      | {f"controller.manual_K{i}": float(k) for i, k in enumerate(design.gains, start=1)})
    table = rs.sweep(points, engine="fmpy", progress=False)
    assert (table["status"] == "ok").all() and len(table) >= 7
    q3_cost = table["cost"].iloc[0]
    assert (table["cost"].iloc[1:] > q3_cost).all(), table["cost"].to_list()


@pytest.mark.parametrize("threads", [1, 2])
def test_native_engine_sweep_equals_the_fmpy_sweep(swept, threads):
    """The native master's batches (one native call per batch, on one or two threads per task)
    give the fmpy engine's runs: the gains and parameters bit for bit, the metrics (computed in
    the native call) to 1e-12 of rip.metrics on the fmpy runs."""
    pytest.importorskip("rip_cosim", reason="the native engine is built by ./scripts/build")
    native = rs.sweep(POINTS, engine="native", n_workers=1, batch_size=3, progress=False, threads=threads)
    assert list(native["engine"]) == ["native"] * len(POINTS)
    assert list(native["status"] == "ok") == list(swept["status"] == "ok")
    numeric = [c for c in swept.columns if c not in ("engine", "status", "meta.label", "design", "ordering")]
    for col in numeric:
        if col in metrics.KEYS:
            np.testing.assert_allclose(native[col].astype(float), swept[col].astype(float), rtol=1e-12,
                                       atol=1e-12, err_msg=col)
        else:
            np.testing.assert_array_equal(native[col].astype(float), swept[col].astype(float), err_msg=col)


def test_threads_give_the_runs_one_by_one_bit_for_bit():
    """rip_cosim's run_batch on several threads: the trajectories of single runs bit for bit,
    and with metrics=True the native metrics of those trajectories, without them; with the
    effort and cost read at the end instead of recorded, the same metrics and their last values."""
    import rip_cosim

    from rip.native import Loop

    loop = Loop.cached()
    sets = [[("plant", "m2", 0.022 * (1 + 0.03 * i)), ("plant", "theta2_0", 0.05 + 0.01 * i)] for i in range(7)]
    kw = dict(stop_time=1.0, step=1e-3, record=list(metrics.NEEDS))
    single = [loop.system.run(1.0, 1e-3, parameters=s, record=list(metrics.NEEDS)) for s in sets]
    for threads in (1, 2, 3):
        batch = loop.system.run_batch(sets, threads=threads, **kw)
        assert [b["values"] for b in batch] == [r["values"] for r in single]
        measured = loop.system.run_batch(sets, threads=threads, metrics=True, **kw)
        for run, m in zip(single, measured, strict=True):
            assert m["values"] == b""  # no trajectory travels
            table = np.frombuffer(run["values"]).reshape(run["rows"], -1)
            col = {name: [float(x) for x in table[:, run["columns"].index(name)]] for name in metrics.NEEDS}
            time = [float(t) for t in np.frombuffer(run["time"])]
            expected = rip_cosim.metrics(time, *(col[n] for n in metrics.NEEDS))
            assert m["metrics"] == pytest.approx(expected, rel=0, abs=0, nan_ok=True)
        # as a sweep runs them: the effort and cost read once at the end, not recorded
        signals = [n for n in metrics.NEEDS if n not in metrics.AT_END]
        lean = loop.system.run_batch(sets, 1.0, 1e-3, record=signals, at_end=list(metrics.AT_END),
                                     threads=threads, metrics=True)
        for run, m, full in zip(lean, measured, single, strict=True):
            table = np.frombuffer(full["values"]).reshape(full["rows"], -1)
            assert run["at_end"] == [(n, float(table[-1, full["columns"].index(n)])) for n in metrics.AT_END]
            assert run["metrics"] == pytest.approx(m["metrics"], rel=0, abs=0, nan_ok=True)
    with pytest.raises(rip_cosim.CosimError, match="threads 0"):
        loop.system.run_batch(sets, threads=0, **kw)


def test_the_design_space_report_states_its_scale_and_grids():
    """The report says which grids the scale chose, so the region-of-attraction figures can be
    read with their resolution."""
    from types import SimpleNamespace

    from rip import design_space as ds

    args = SimpleNamespace(scale=0.25, analyses=list(ds.ANALYSES))
    text = "\n".join(ds.grid_lines(args))
    g = ds.grid_sizes(0.25)
    assert "Scale 0.25" in text and f"maps of {g['map']} x {g['map']}" in text
    assert f"{g['samples']} plants per design" in text
    assert f"{g['q1'] * g['q2'] * g['r']} LQR designs" in text
    assert g["map"] == 10 and g["samples"] == 250  # the scale's square root per map axis, its share of samples
    full = ds.grid_sizes(1.0)
    assert (full["map"], full["samples"], full["q1"] * full["q2"] * full["r"]) == (20, 1000, 448)
