"""rip.metrics' fast path equals its definition, and the native metrics (cosim's metrics
module, which sweeps compute beside each run) equal rip.metrics.

compute() finds each first crossing by solving the pieces of the Hermite interpolant in time
order until one has a root; compute(exhaustive=True) takes it from every crossing of the run,
as the definitions read. Both must give the same metrics on runs of every kind: settled,
slow, saturated, fallen, a set-point step, a run stopped early. (The metrics themselves are
checked against the exact signal in tests/test_closed_loop.py.)
"""

import numpy as np
import pytest

import rip
from rip import metrics

SCENARIOS = {
    "LQR Q3": dict(design="dlqr", q=(100, 20, 10, 1)),
    "LQR Q1, slow arm": dict(design="dlqr", q=(1, 1, 1, 1)),
    "aggressive LQR": dict(design="dlqr", q=(1000, 1, 1, 1), r=0.01),
    "FSF": dict(design="pole_placement"),
    "saturated, caught": dict(design="pole_placement", x0=(0, 0.3, 0, 0), controller_parameters={"u_max": 4.0}),
    "fell": dict(design="dlqr", x0=(0, 1.2, 0, 0), controller_parameters={"u_max": 2.0}),
    "from rest off the arm": dict(design="dlqr", x0=(0.4, 0.0, 0.0, 0.5)),
}


@pytest.fixture(scope="module")
def runs():
    rip_cosim = pytest.importorskip("rip_cosim", reason="the native engine is built by ./scripts/build")
    del rip_cosim
    from rip.native import Loop

    loop = Loop()
    results = dict(zip(SCENARIOS, loop.run_batch(list(SCENARIOS.values()), stop_time=6.0, record=metrics.NEEDS),
                       strict=True))
    results["set-point step"] = rip.simulate(set_point=(0.3, 1.0), stop_time=6.0)
    results["two steps"] = rip.simulate(stop_time=0.002)
    return results


def test_fast_metrics_equal_the_exhaustive_definition(runs):
    assert np.isfinite(metrics.compute(runs["fell"])["fell_at"])  # the set covers a fall
    assert np.any(runs["set-point step"].set_point != 0)
    for name, result in runs.items():
        fast, definition = metrics.compute(result), metrics.compute(result, exhaustive=True)
        assert list(fast) == list(definition) == list(metrics.KEYS)
        for key in metrics.KEYS:
            np.testing.assert_allclose(fast[key], definition[key], rtol=1e-12, atol=1e-12,
                                       err_msg=f"{name}: {key}")


def test_first_crossing_is_the_first_of_all_crossings(runs):
    """On the runs' own signals, for levels across their range and every start time."""
    for name, result in runs.items():
        if len(result.time) < 3:
            continue
        y = metrics.signal(result, "theta1")
        peak = np.abs(result.plant["theta1"]).max()
        for level in np.linspace(-peak, peak, 9):
            every = y.crossings(level)
            for after in (-np.inf, result.time[0], result.time[len(result.time) // 3], result.time[-1]):
                later = every[every > after]
                expected = later.min() if len(later) else np.nan
                np.testing.assert_allclose(y.first_crossing((level,), after), expected, rtol=1e-13,
                                           err_msg=f"{name}: level {level}, after {after}")


def native_metrics(result):
    import rip_cosim

    p, c = result.plant, result.controller
    return rip_cosim.metrics(*(list(map(float, v)) for v in (result.time, p["theta1"], p["theta2"], p["omega1"],
                                                            p["omega2"], c["u"], c["effort"], c["cost"])),
                             set_point=list(map(float, metrics.set_point_of(result))))


def test_the_native_metrics_equal_rip_metrics(runs):
    """On the nine kinds of run, to 1e-12 (the same operations in the same order, but the
    cubics' roots bisected where rip.metrics takes numpy's companion-matrix eigenvalues)."""
    for name, result in runs.items():
        python, native = metrics.compute(result), native_metrics(result)
        assert list(native) == list(metrics.KEYS)
        for key in metrics.KEYS:
            np.testing.assert_allclose(native[key], python[key], rtol=1e-12, atol=1e-12, err_msg=f"{name}: {key}")
        assert native["settled"] is python["settled"]


def test_the_native_metrics_refuse_signals_of_other_lengths():
    import rip_cosim

    with pytest.raises(rip_cosim.CosimError, match="every signal needs the 3 points of time"):
        rip_cosim.metrics([0, 1, 2], [0] * 3, [0] * 3, [0] * 3, [0] * 3, [0] * 2, [0] * 3, [0] * 3)
