"""PNG figures of the steering experiments, laid out like the paper's Figs 6-12 (matplotlib).

Every function takes recorded data (plain arrays or :class:`telemetry.record.RunRecord`) and
a file path, draws with the non-interactive Agg backend and returns the path written.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DPI = 110
#: Magnitudes below this are drawn as 0 (as :data:`auvsim.experiments.report.ZERO_BELOW`).
ZERO_BELOW = 1e-12


def save_figure(fig, path: str | Path, dpi: int = DPI, *, layout: bool = True) -> Path:
    """Lay out ``fig`` (unless ``layout`` is false: the caller did), write it to ``path``
    (PNG; folders made) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if layout:
        top = 0.94 if fig.get_suptitle() else 1.0  # room for the figure's title
        fig.tight_layout(rect=(0, 0, 1, top))
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def steering_response(record, attenuation_ratio, wsu: float, path) -> Path:
    """Figs 6-9: (a) yaw vs desired, (b) rudder, (c) yaw rate, (d) attenuation ratio R_a."""
    t = record["t_s"]
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    ax[0, 0].plot(t, np.degrees(record["yaw_desired_rad"]), "k--", lw=1, label="ψ_d")
    ax[0, 0].plot(t, np.degrees(record["yaw_rad"]), lw=1.2, label="ψ")
    ax[0, 0].set(ylabel="yaw [deg]", title=f"(a) yaw tracking, W_su = {wsu:g}")
    ax[0, 0].legend(loc="best")
    ax[0, 1].plot(t, np.degrees(record["rudder_rad"]), lw=0.8)
    ax[0, 1].set(ylabel="δ_r [deg]", title="(b) rudder angle")
    ax[1, 0].plot(t, np.degrees(record["r_rad_s"]), lw=0.8)
    ax[1, 0].set(ylabel="r [deg/s]", xlabel="t [s]", title="(c) yaw rate")
    ax[1, 1].plot(t, attenuation_ratio, lw=1.2, label="R_a(t)")
    ax[1, 1].axhline(1.0, color="r", ls=":", label="γ² = 1")
    ax[1, 1].set(ylabel="R_a", xlabel="t [s]", title="(d) attenuation ratio (eq. 32)")
    ax[1, 1].set_yscale("log")
    ax[1, 1].legend(loc="best")
    for a in ax.flat:
        a.grid(alpha=0.3)
    fig.suptitle(f"Yaw steps with the paper's noise, NHSF order 2, W_su = {wsu:g} "
                 "(paper Figs 6-9)")  # fmt: skip
    return save_figure(fig, path)


def frequency_response(omega_rad_s, responses: dict, sweep: dict, path) -> Path:
    """Fig. 10: |H(jω)| and phase of ψ_d -> ψ per W_su, with the MuJoCo sine-sweep points.

    Parameters
    ----------
    omega_rad_s : array, shape (N,)
    responses : dict label -> complex array (N,)
    sweep : dict label -> (omega array, gain array, phase array [rad]) measured in MuJoCo
    """
    fig, (mag, ph) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for label, h in responses.items():
        mag.semilogx(omega_rad_s, 20 * np.log10(np.abs(h)), label=label)
        ph.semilogx(omega_rad_s, np.degrees(np.unwrap(np.angle(h))), label=label)
    for label, (w, gain, phase) in sweep.items():
        mag.semilogx(w, 20 * np.log10(gain), "ko", mfc="none", label=label)
        ph.semilogx(w, np.degrees(phase), "ko", mfc="none", label=label)
    mag.axhline(-3, color="grey", ls=":", lw=1)
    mag.axvline(0.1, color="r", ls=":", lw=1, label="0.1 rad/s (paper's requirement)")
    mag.set(ylabel="|ψ/ψ_d| [dB]", title="Closed-loop frequency response", ylim=(-40, 5))
    ph.set(ylabel="phase [deg]", xlabel="ω [rad/s]", title="Phase of ψ/ψ_d")
    mag.legend(fontsize=8, loc="lower left")
    for a in (mag, ph):
        a.grid(alpha=0.3, which="both")
    fig.suptitle("Closed-loop ψ_d → ψ per W_su: linear loop (lines), MuJoCo sine sweep "
                 "(circles) (paper Fig. 10)")  # fmt: skip
    return save_figure(fig, path)


def noise_signals_figure(signals: dict, sample_time_s: float, seconds: float = 60.0):
    """Fig. 11 as a matplotlib Figure: signal and normalised histogram, one row per signal."""
    fig, ax = plt.subplots(len(signals), 2, figsize=(10, 3 * len(signals)), squeeze=False)
    for row, (label, samples) in enumerate(signals.items()):
        n = max(2, int(seconds / sample_time_s))
        t = np.arange(n) * sample_time_s
        ax[row, 0].step(t, samples[:n], where="post", lw=0.8)
        ax[row, 0].set(title=f"{label}: signal (first {seconds:g} s)", xlabel="t [s]",
                       ylabel=f"{label} [-]")  # fmt: skip
        ax[row, 1].hist(samples, bins=80, density=True, alpha=0.7)
        ax[row, 1].set(title=f"{label}: normalised PDF", xlabel=f"{label} [-]",
                       ylabel="probability density")  # fmt: skip
        for a in ax[row]:
            a.grid(alpha=0.3)
    fig.suptitle("Measurement noise w2 of the robustness cases: signal and PDF (paper Fig. 11)")
    return fig


def noise_signals(signals: dict, path, sample_time_s: float, seconds: float = 60.0) -> Path:
    """Fig. 11: noise signal and its normalised histogram (PDF), one row per signal."""
    return save_figure(noise_signals_figure(signals, sample_time_s, seconds), path)


def robustness(records: dict, path) -> Path:
    """Fig. 12: yaw tracking and rudder for each noise case (one row per case)."""
    fig, ax = plt.subplots(len(records), 2, figsize=(10, 3.2 * len(records)), squeeze=False)
    for row, (label, rec) in enumerate(records.items()):
        t = rec["t_s"]
        ax[row, 0].plot(t, np.degrees(rec["yaw_desired_rad"]), "k--", lw=1, label="ψ_d")
        ax[row, 0].plot(t, np.degrees(rec["yaw_rad"]), lw=1, label="ψ")
        ax[row, 0].set(title=f"{label}: yaw tracking", ylabel="yaw [deg]", xlabel="t [s]")
        ax[row, 0].legend(loc="best")
        ax[row, 1].plot(t, np.degrees(rec["rudder_rad"]), lw=0.6)
        ax[row, 1].set(title=f"{label}: rudder", ylabel="δ_r [deg]", xlabel="t [s]")
        for a in ax[row]:
            a.grid(alpha=0.3)
    fig.suptitle("Yaw tracking and rudder under Gaussian (case I) and non-Gaussian (case II) "
                 "noise (paper Fig. 12)")  # fmt: skip
    return save_figure(fig, path)


def path_following(records: dict, path, *, title: str, three_d: bool = False) -> Path:
    """Figs 13-15: the path (in plane, or 3-D), fin angles and the error coordinates.

    Parameters
    ----------
    records : dict label -> path-following RunRecord (same path)
    three_d : bool
        Force the 3-D layout (also chosen when the path's depth varies).
    """
    return save_figure(path_following_figure(records, title=title, three_d=three_d), path)


def _numerically_zero_as_zero(values) -> np.ndarray:
    """Round-off (|x| < 1e-12) drawn as the zero it is, not as autoscaled noise."""
    values = np.asarray(values, dtype=float)
    return np.where(np.abs(values) < ZERO_BELOW, 0.0, values)


#: Channels of the path figure's time panels: (channel, y label, panel title).
PATH_PANELS = (
    ("rudder_rad", "rudder [deg]", "rudder angle"),
    ("stern_rad", "stern plane [deg]", "stern plane angle"),
    ("x_error_m", "x_b/r [m]", "along-track error"),
    ("y_error_m", "y_b/r [m]", "cross-track error"),
    ("z_error_m", "z - z_D [m]", "depth error"),
)


def _has(record, channel: str) -> bool:
    return channel in getattr(record, "channels", record)


#: A time panel whose channel stays below this in every run is left out (1 µm, 1 µrad:
#: round-off of a planar run's depth, a stern plane never used).
NEGLIGIBLE = 1e-6


def _all_zero(records: dict, channel: str) -> bool:
    return all(
        not _has(rec, channel) or np.max(np.abs(rec[channel])) < NEGLIGIBLE
        for rec in records.values()
    )


def desired_extent(records: dict) -> np.ndarray:
    """Mask of the desired path's preview points (``path_*_m``) within the runs' extent:
    the box of the vehicles' (and virtual targets') positions, padded by 5 % (the preview
    of an unbounded path runs on far past where the runs end)."""
    any_rec = next(iter(records.values()))
    path = np.column_stack([any_rec[c] for c in ("path_x_m", "path_y_m", "path_z_m")])
    seen = [np.column_stack([rec[c] for c in ("north_m", "east_m", "down_m")])
            for rec in records.values()]  # fmt: skip
    seen += [np.column_stack([rec[c] for c in ("target_north_m", "target_east_m",
                                                "target_down_m")])
             for rec in records.values() if _has(rec, "target_north_m")]  # fmt: skip
    points = np.concatenate(seen)
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = 0.05 * max(float(np.max(hi - lo)), 1.0)
    return np.all((path >= lo - pad) & (path <= hi + pad), axis=1)


def path_following_figure(records: dict, *, title: str, three_d: bool = False):
    """The Figure of :func:`path_following`: the path (3-D when asked or when its depth
    varies), then a time panel per channel of :data:`PATH_PANELS` that is not zero in every
    run (their absence is said in the figure's title); one legend for the figure."""
    any_rec = next(iter(records.values()))
    three_d = three_d or any(np.ptp(r["path_z_m"]) > 1e-9 for r in records.values())
    panels = [p for p in PATH_PANELS if _has(any_rec, p[0]) and not _all_zero(records, p[0])]
    zero = [p[2] for p in PATH_PANELS if _has(any_rec, p[0]) and _all_zero(records, p[0])]
    n = len(panels) + 1
    cols = 2
    rows = (n + 1) // 2
    fig = plt.figure(figsize=(12, 3.6 * rows + 0.8))
    keep = desired_extent(records)
    desired = [any_rec[c][keep] for c in ("path_y_m", "path_x_m", "path_z_m")]
    if three_d:
        from matplotlib.ticker import MaxNLocator

        ax_path = fig.add_subplot(rows, cols, 1, projection="3d")
        ax_path.plot(*desired, "k--", label="desired path")
        for label, rec in records.items():
            ax_path.plot(rec["east_m"], rec["north_m"], rec["down_m"], label=label)
        ax_path.set(xlabel="east [m]", ylabel="north [m]", zlabel="depth [m]")
        for axis in (ax_path.xaxis, ax_path.yaxis, ax_path.zaxis):
            axis.set_major_locator(MaxNLocator(4))
        ax_path.tick_params(labelsize=8)
        ax_path.invert_zaxis()
    else:
        ax_path = fig.add_subplot(rows, cols, 1)
        ax_path.plot(*desired[:2], "k--", label="desired path")
        for label, rec in records.items():
            ax_path.plot(rec["east_m"], rec["north_m"], label=label)
        ax_path.set(xlabel="east [m]", ylabel="north [m]")
        ax_path.set_aspect("equal", adjustable="datalim")
        ax_path.grid(alpha=0.3)
    ax_path.set_title(title)
    for i, (channel, ylabel, panel_title) in enumerate(panels, 2):
        ax = fig.add_subplot(rows, cols, i)
        for label, rec in records.items():
            values = _numerically_zero_as_zero(rec[channel])
            ax.plot(rec["t_s"], np.degrees(values) if channel.endswith("_rad") else values,
                    label=label)  # fmt: skip
        ax.set(xlabel="t [s]", ylabel=ylabel, title=panel_title)
        ax.grid(alpha=0.3)
    # one legend for every panel, of the lines the path panel draws
    handles, labels = ax_path.get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", ncol=len(labels), fontsize="small")
    what = ", ".join(LABELS_OF_PATH.get(title.split()[0], [title.split()[0]]))
    suffix = f"; {' and '.join(zero)} stay 0 (not drawn)" if zero else ""
    fig.suptitle(f"{what} path following, " + " vs ".join(records) + suffix, x=0.02,
                 ha="left")  # fmt: skip
    return fig


#: The figure title's name of each §5.2 path.
LABELS_OF_PATH = {"straight": ["Straight"], "spline": ["Spline"], "circle": ["3-D circle"]}


#: Marker of each L2-gain signal kind; the colour is the signal, the panel the order.
GAIN_MARKERS = {"peak": "o", "chirp": "s", "pulse": "^"}


def l2_gain_figure(study):
    """The Figure of :func:`l2_gain`: ∫‖p‖²/∫‖w‖² ÷ γ² against |w1|, a row per design
    (γ = 1; γ near γ_min), a panel per Taylor order, a line per signal; each row's y axis
    fits its data (at γ = 1 the bound γ² is far above and said in the panel's title); runs
    with the fins at their limit ringed (eq. 14 assumes free fins); one legend."""
    gammas = study.gammas
    orders = sorted({p.order for p in study.points})
    signals = list(dict.fromkeys(p.signal for p in study.points))
    colour = {sig: f"C{i}" for i, sig in enumerate(signals)}
    fig, axes = plt.subplots(len(gammas), len(orders), figsize=(4.2 * len(orders),
                             3.6 * len(gammas) + 1.2), squeeze=False, sharey="row")  # fmt: skip
    for row, gamma in zip(axes, gammas, strict=True):
        design = "γ = 1 (paper)" if gamma == 1.0 else f"γ = {gamma / study.gamma_min:g} γ_min"
        ratios = [p.ratio_over_gamma_sq for p in study.points if p.gamma == gamma]
        for ax, order in zip(row, orders, strict=True):
            ringed = False
            for sig in signals:
                line = [p for p in study.points
                        if (p.gamma, p.order, p.signal) == (gamma, order, sig)]  # fmt: skip
                if not line:
                    continue
                amp = np.abs([p.amplitude_n for p in line])
                ratio = np.array([p.ratio_over_gamma_sq for p in line])
                negative = line[0].amplitude_n < 0
                ax.plot(amp, ratio, marker=GAIN_MARKERS.get(line[0].kind, "o"), ms=5, lw=1,
                        ls="--" if negative else "-", color=colour[sig], label=sig)  # fmt: skip
                sat = np.array([p.saturated for p in line])
                if sat.any():
                    ax.plot(amp[sat], ratio[sat], ls="none", marker="o", ms=12, mfc="none",
                            mec="k", mew=0.8, label=None if ringed else
                            "fins at the 45° limit (outside eq. 14)")  # fmt: skip
                    ringed = True
            ax.set_xscale("log")
            ax.set_yscale("log")
            top = max(ratios)
            if top >= 0.1:  # the bound is within the data's decade: draw it
                ax.axhline(1.0, color="r", ls=":", lw=1.2, label="γ² (eq. 14)")
                ax.set_title(f"{design}, order {order}", fontsize=10)
            else:
                ax.set_title(f"{design}, order {order}\n(bound γ² = 1 is {1 / top:.0e} × "
                             "above)", fontsize=10)  # fmt: skip
            ax.set_xlabel("|amplitude| of w1 [N]")
            ax.grid(alpha=0.3, which="both")
        row[0].set_ylabel("∫‖p‖²dt / ∫‖w‖²dt ÷ γ²")
    handles = {}
    for ax in axes.flat:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    fig.legend(list(handles.values()), list(handles), loc="lower center",
               ncol=min(3, len(handles)), fontsize="small")  # fmt: skip
    fig.suptitle("L2 gain of the MuJoCo loop from rest: finite-energy w1 against the bound "
                 "γ² (eq. 14); dashed lines: negative amplitudes")  # fmt: skip
    fig.tight_layout(rect=(0, 0.05 + 0.03 * math.ceil(len(handles) / 3), 1, 0.94))
    return fig


def l2_gain(study, path) -> Path:
    """L2-gain experiment figure (:func:`l2_gain_figure`) written to ``path``."""
    return save_figure(l2_gain_figure(study), path, layout=False)
