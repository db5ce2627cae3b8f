"""Figures: a title on every panel, labelled axes on Fig. 11, numerically zero signals drawn
as zero, no legend over the 3-D axis."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from auvsim.experiments import figures
from telemetry.record import RunRecord


def _path_record(offset: float) -> RunRecord:
    t = np.arange(0.0, 50.0, 0.1)
    rng = np.random.default_rng(0)
    circle = 100 * np.exp(1j * t / 50)
    return RunRecord({
        "t_s": t, "path_x_m": circle.real, "path_y_m": circle.imag, "path_z_m": 30 + 0 * t,
        "north_m": circle.real + offset, "east_m": circle.imag, "down_m": 30 + 0 * t,
        "rudder_rad": 0.01 * np.sin(t), "stern_rad": 1e-14 * rng.standard_normal(t.size),
        "x_error_m": np.exp(-t / 10), "y_error_m": offset * np.exp(-t / 10),
        "z_error_m": 3e-13 * rng.standard_normal(t.size),
    })  # fmt: skip


def test_path_figure_3d_has_no_legend_on_the_3d_axis_and_titles_everywhere():
    fig = figures.path_following_figure(
        {"NHSF": _path_record(1.0), "AFPID": _path_record(2.0)}, title="circle", three_d=True
    )
    try:
        three_d = [a for a in fig.axes if a.name == "3d"]
        assert len(three_d) == 1 and three_d[0].get_legend() is None
        assert all(a.get_title() for a in fig.axes)
        flat = [a for a in fig.axes if a.name != "3d"]
        assert flat[0].get_legend() is not None  # the lines are still explained
        labels = [t.get_text() for t in flat[0].get_legend().get_texts()]
        assert "desired" in labels and "NHSF" in labels
        # round-off noise (1e-13 m, 1e-14 rad) is drawn as the zero it is
        for ax in flat:
            if ax.get_ylabel() in ("z - z_D [m]", "stern plane [deg]"):
                for line in ax.get_lines():
                    assert np.all(line.get_ydata() == 0.0)
    finally:
        plt.close(fig)


def test_fig11_panels_have_titles_and_labelled_axes():
    rng = np.random.default_rng(1)
    fig = figures.noise_signals_figure({"case I w2": rng.normal(size=600)}, 0.1)
    try:
        for ax in fig.axes:
            assert ax.get_title() and ax.get_xlabel() and ax.get_ylabel()
    finally:
        plt.close(fig)
