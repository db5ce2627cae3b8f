"""Figures: a title on every panel, labelled axes on Fig. 11, numerically zero signals drawn
as zero, no legend over the 3-D axis."""

from __future__ import annotations

from pathlib import Path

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


def test_path_figure_3d_has_one_figure_legend_titles_everywhere_and_no_zero_panels():
    fig = figures.path_following_figure(
        {"NHSF": _path_record(1.0), "AFPID": _path_record(2.0)}, title="circle", three_d=True
    )
    try:
        three_d = [a for a in fig.axes if a.name == "3d"]
        assert len(three_d) == 1 and three_d[0].get_legend() is None
        assert all(a.get_title() for a in fig.axes) and fig.get_suptitle()
        assert not any(a.get_legend() for a in fig.axes)  # one legend, the figure's
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert labels == ["desired path", "NHSF", "AFPID"]
        # round-off (1e-13 m, 1e-14 rad): the stern and depth panels are left out, said so
        titles = [a.get_title() for a in fig.axes]
        assert "stern plane angle" not in titles and "depth error" not in titles
        assert "stern plane angle and depth error stay 0" in fig.get_suptitle()
        assert all(len(a.get_xticks()) <= 6 for a in three_d)  # uncrowded 3-D ticks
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


#: Most entries one legend may have (the L2-gain figure's one legend has 6).
MAX_LEGEND_ENTRIES = 8


def _drawn(ax) -> bool:
    lines = [
        ln for ln in ax.get_lines() if np.isfinite(np.asarray(ln.get_ydata(), float)).sum() > 1
    ]
    return bool(
        lines or ax.patches or any(len(c.get_offsets()) or c.get_paths() for c in ax.collections)
    )


def _fits(ax) -> bool:
    """The y data of the panel's data lines (reference lines such as axhline are drawn in
    axes coordinates and left out) span at least a fifth of its y axis (a fifth of the
    decades on a log axis)."""
    ys = [np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()
          if ln.get_transform() == ax.transData]  # fmt: skip
    ys = np.concatenate([y[np.isfinite(y)] for y in ys]) if ys else np.array([])
    if ys.size < 2 or ax.name == "3d":
        return True
    lo, hi = ax.get_ylim()
    if ax.get_yscale() == "log":
        ys, lo, hi = np.log10(ys[ys > 0]), np.log10(lo), np.log10(hi)
    return np.ptp(ys) >= 0.2 * abs(hi - lo)


def _check_every_save(monkeypatch) -> tuple[list, list]:
    """``(seen, problems)``: every figure :func:`figures.save_figure` writes from now on,
    by file name, and what :func:`_problems` finds in it just before it is written."""
    seen, problems = [], []
    original = figures.save_figure

    def checked(fig, path, *args, **kwargs):
        seen.append(Path(path).name)
        problems.extend(_problems(fig, Path(path).name))
        return original(fig, path, *args, **kwargs)

    monkeypatch.setattr(figures, "save_figure", checked)
    return seen, problems


def _problems(fig, name: str) -> list[str]:
    out = []
    if not fig.get_suptitle():
        out.append(f"{name}: no figure title")
    axes = [a for a in fig.axes if a.get_visible()]
    labelled = {a.get_label() for ax in axes for a in [*ax.get_lines(), *ax.collections,
                                                        *ax.patches, *ax.containers]}  # fmt: skip
    for i, ax in enumerate(axes):
        if not _drawn(ax):
            out.append(f"{name}: panel {i} ({ax.get_title()!r}) is empty")
        elif not _fits(ax):
            out.append(f"{name}: panel {i} ({ax.get_title()!r}): y axis far wider than its data")
    legends = [*fig.legends, *(ax.get_legend() for ax in axes if ax.get_legend())]
    for legend in legends:
        texts = [t.get_text() for t in legend.get_texts()]
        if len(texts) > MAX_LEGEND_ENTRIES:
            out.append(f"{name}: a legend of {len(texts)} entries")
        out += [f"{name}: legend entry {t!r} is not drawn" for t in texts if t not in labelled]
    return out


def test_every_figure_reproduce_writes_has_a_title_data_in_every_panel_and_short_legends(
    tmp_path, monkeypatch
):
    """The figures of every paper section (the L2-gain study on fewer amplitudes and
    orders), checked as matplotlib objects just before they are written, and as PNGs."""
    from auvsim.experiments import gain
    from auvsim.experiments.reproduce import PAPER_SECTIONS, reproduce

    monkeypatch.setattr(gain, "AMPLITUDES_N", (10.0, 2000.0))
    monkeypatch.setattr(gain, "ORDERS", (1, 2))
    seen, problems = _check_every_save(monkeypatch)
    report = reproduce(tmp_path, only=PAPER_SECTIONS, rerun=False).read_text()
    assert problems == []
    written = sorted(p.name for p in tmp_path.glob("*.png"))
    assert sorted(seen) == written and len(written) == 11
    for name in written:
        assert f"]({name})" in report
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_checks_catch_the_defects_of_the_old_figures():
    """An empty panel, a y axis six decades wider than its data, a legend entry not drawn,
    a legend of 15 entries, no title: each is reported."""
    fig, (a, b, c) = plt.subplots(1, 3)
    a.plot([0, 1], [0, 0])
    a.set_ylim(-1, 1)  # constant data: the old empty stern panel
    b.semilogy([1, 2], [1.4e-6, 2.9e-6])
    b.set_ylim(1e-6, 1.0)
    for i in range(15):
        c.plot([0, 1], [i, i + 1], label=f"line {i}")
    c.legend()
    fig.legend([a.get_lines()[0]], ["desired"])  # a label no artist carries
    try:
        found = " / ".join(_problems(fig, "old"))
        for what in ("no figure title", "panel 0", "panel 1", "15 entries", "'desired'"):
            assert what in found, what
    finally:
        plt.close(fig)


def test_the_straight_paths_desired_line_ends_where_the_runs_end():
    t = np.arange(0.0, 300.0, 0.1)
    s = np.linspace(0.0, 2000.0, t.size)  # the preview runs far past the run
    rec = RunRecord({
        "t_s": t, "path_x_m": s / np.sqrt(2), "path_y_m": s / np.sqrt(2), "path_z_m": 0 * t,
        "north_m": 2 * t / np.sqrt(2), "east_m": 2 * t / np.sqrt(2), "down_m": 0 * t,
        "rudder_rad": 0.01 * np.sin(t), "stern_rad": 0 * t, "x_error_m": np.exp(-t / 10),
        "y_error_m": np.exp(-t / 20), "z_error_m": 0 * t,
    })  # fmt: skip
    fig = figures.path_following_figure({"NHSF": rec}, title="straight")
    try:
        desired = fig.axes[0].get_lines()[0]
        assert desired.get_label() == "desired path"
        assert np.max(desired.get_ydata()) <= 1.1 * np.max(rec["north_m"])
        assert [ax.get_title() for ax in fig.axes[1:]] == [
            "rudder angle",
            "along-track error",
            "cross-track error",
        ]  # zero panels left out
        assert "stern plane angle and depth error stay 0" in fig.get_suptitle()
        assert _problems(fig, "straight") == []
    finally:
        plt.close(fig)


def test_the_beyond_sections_figures_pass_the_same_checks(tmp_path, monkeypatch):
    """``reproduce --only beyond`` writes three more figures (minutes of runs): drawn here
    from small stand-in results of the same shapes, checked as the paper's are."""
    from types import SimpleNamespace

    from auvsim.experiments import beyond

    rng = np.random.default_rng(5)
    t = np.arange(0.0, 150.0, 0.5)
    campaigns = [
        beyond.CampaignResult(label, [{"current_speed_m_s": float(v)} for v in rng.random(40)],
                              rng.lognormal(np.log(scale), 1.0, 40))
        for label, scale in (("NHSF order 2 (paper)", 5.0), ("NHSF order 2 + integral", 0.05))
    ]  # fmt: skip
    checks = {
        "heading": {k: RunRecord({"t_s": t, "yaw_rad": a * (1 - np.exp(-t / 20))})
                    for k, a in (("paper order 2", 0.4), ("order 2 + integral", 0.0 + 1e-3))},
        "path": {k: RunRecord({"t_s": t, "y_error_m": 40 * np.exp(-t / 20) + a})
                 for k, a in (("paper order 2", 5.0), ("integral + integral LOS", 0.0))},
    }  # fmt: skip
    slacks = {(1, False): -0.015, (2, False): -0.023, (3, False): -0.023,
              (1, True): 0.009, (2, True): 0.0003, (3, True): 0.0004}  # fmt: skip
    diss = {key: (SimpleNamespace(relative_slack=s), None) for key, s in slacks.items()}
    equilibrium = {
        (label, order, force): RunRecord({"t_s": t, "r_rad_s": 0.1 * np.exp(-t / 5) * (
            1 + (label.startswith("v|v|") and force > 0) * t / 50)})
        for label in ("v|v| = v² (paper)", "odd surrogate ε = 1")
        for order in (2, 3) for force in (600.0, -600.0)
    }  # fmt: skip
    seen, problems = _check_every_save(monkeypatch)
    beyond._figures(tmp_path, campaigns, checks, diss, equilibrium)
    assert seen == ["fig_beyond_campaign.png", "fig_beyond_current.png",
                    "fig_beyond_servo_vv.png"]  # fmt: skip
    assert problems == []
