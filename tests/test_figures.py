"""The figures show the run: axes fitted to the data in the window shown (a run that diverges
after it does not flatten the curves), wrapped angles broken at the wrap instead of drawn
across, no data clipped, and an animation that names its links and its window."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from rip import hardware, plots, simulate
from rip.scene import Scene


@pytest.fixture
def saved_figures(monkeypatch):
    """The Figure objects the code under test saves (their files are written as usual)."""
    figures = []
    original = Figure.savefig

    def keep(self, *args, **kwargs):
        figures.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figures


def test_fit_y_fits_the_window_shown():
    ax = Figure().subplots()
    t = np.linspace(0, 10, 1001)
    ax.plot(t, np.where(t < 2, 0.1 * np.sin(t), 1e6 * (t - 2)))  # diverges after t = 2
    ax.axvline(1.0)
    plots.fit_y(ax, 0.0, 2.0, include=(-0.002, 0.002))
    low, high = ax.get_ylim()
    assert -0.02 < low < -0.002 and 0.1 < high < 0.12


def test_a_failed_runs_figures_fit_what_they_show(saved_figures, tmp_path):
    run = simulate(design="pole_placement", poles=(2, -1, -5, -3), stop_time=4.0)  # unstable: it falls
    plots.angles(run, tmp_path / "angles.png", "unstable")
    plots.voltage(run, tmp_path / "u.png")
    for fig in saved_figures:
        for ax in fig.axes:
            t_lo, t_hi = ax.get_xlim()
            low, high = ax.get_ylim()
            for line in ax.get_lines():
                x, y = line.get_data()
                if len(x) > 2:
                    seen = np.asarray(y)[(np.asarray(x) >= t_lo) & (np.asarray(x) <= t_hi)]
                    # nothing shown is clipped, and the curves fill the axis (not a flat line)
                    assert low <= seen.min() and seen.max() <= high
                    assert (seen.max() - seen.min()) > 0.5 * (high - low)


def test_wrapped_angles_break_at_the_wrap():
    t = np.arange(6.0)
    y = np.array([170.0, 178.0, -178.0, -170.0, -175.0, 179.0])
    tb, yb = plots.broken_at_wraps(t, y, 360.0)
    assert np.isnan(yb).sum() == 2 and np.isnan(tb).sum() == 2
    assert list(yb[~np.isnan(yb)]) == list(y)
    assert np.all(np.abs(np.diff(yb[np.isfinite(yb)][:2])) < 180)
    assert plots.broken_at_wraps(t, np.zeros(6), 360.0)[1].tolist() == [0.0] * 6


def test_the_hardware_figure_clips_no_pendulum_angle(saved_figures, tmp_path):
    runs = {}
    for label in hardware.ESTIMATORS:
        for integral in (False, True):
            t = np.arange(0.0, hardware.STOP_TIME + 5e-4, 1e-3)
            dip = -0.2 if label == "observer" else -0.06
            theta2 = 0.1 * np.exp(-t) + dip * np.exp(-((t - 0.3) ** 2) / 0.01)
            plant = {"theta1": np.sin(t), "theta2": theta2, "u_applied": np.zeros_like(t)}
            outputs = {"plant": plant, "controller": {"u": np.zeros_like(t)}}
            runs[(label, integral)] = type("Run", (), {"time": t, "outputs": outputs})
    hardware.figures(runs, tmp_path)
    lowest = min(r.outputs["plant"]["theta2"].min() for r in runs.values())
    assert lowest < -0.07  # below the figure's old fixed limit of -0.06
    loop = next(f for f in saved_figures if len(f.axes) == 6)
    for ax in (loop.axes[0], loop.axes[1]):  # the pendulum row, both columns
        low, high = ax.get_ylim()
        assert low < lowest and high > 0.1


def test_the_animation_names_its_links_and_its_window(tmp_path):
    scene = Scene(frame_period=0.04)
    labels = [t.get_text() for t in scene.figure.legends[0].get_texts()]
    assert labels == ["motor", "arm (theta1)", "pendulum (theta2, 0 = up)", "pendulum tip, last 1 s"]
    scene.draw(0.3, 0.2, "t = 1.00 s\n(shown: 0-3.9 s of 8 s)")
    frame = scene.rgb()
    assert frame.shape == (480, 480, 3)
    assert min(t.get_fontsize() for t in scene.figure.legends[0].get_texts()) >= 10
    assert scene.caption.get_fontsize() >= 12
