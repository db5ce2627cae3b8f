"""PNG figures of the steering experiments, laid out like the paper's Figs 6-12 (matplotlib).

Every function takes recorded data (plain arrays or :class:`telemetry.record.RunRecord`) and
a file path, draws with the non-interactive Agg backend and returns the path written.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DPI = 110
#: Magnitudes below this are drawn as 0 (as :data:`auvsim.experiments.report.ZERO_BELOW`).
ZERO_BELOW = 1e-12


def save_figure(fig, path: str | Path, dpi: int = DPI) -> Path:
    """Lay out ``fig``, write it to ``path`` (PNG; folders made) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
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


def path_following_figure(records: dict, *, title: str, three_d: bool = False):
    """The Figure of :func:`path_following` (titled panels; no legend on the 3-D axis)."""
    any_rec = next(iter(records.values()))
    three_d = three_d or any(np.ptp(r["path_z_m"]) > 1e-9 for r in records.values())
    fig = plt.figure(figsize=(12, 9 if three_d else 8))
    if three_d:
        ax_path = fig.add_subplot(3, 2, 1, projection="3d")
        axes = [fig.add_subplot(3, 2, i) for i in range(2, 7)]
        panels = [("rudder_rad", "rudder [deg]", "rudder angle"),
                  ("stern_rad", "stern plane [deg]", "stern plane angle"),
                  ("x_error_m", "x_b/r [m]", "along-track error"),
                  ("y_error_m", "y_b/r [m]", "cross-track error"),
                  ("z_error_m", "z - z_D [m]", "depth error")]  # fmt: skip
        ax_path.plot(any_rec["path_y_m"], any_rec["path_x_m"], any_rec["path_z_m"], "k--",
                     label="desired")  # fmt: skip
        for label, rec in records.items():
            ax_path.plot(rec["east_m"], rec["north_m"], rec["down_m"], label=label)
        ax_path.set(xlabel="east [m]", ylabel="north [m]", zlabel="depth [m]")
        ax_path.invert_zaxis()
    else:
        ax_path = fig.add_subplot(2, 2, 1)
        axes = [fig.add_subplot(2, 2, i) for i in range(2, 5)]
        panels = [("rudder_rad", "rudder [deg]", "rudder angle"),
                  ("x_error_m", "x_b/r [m]", "along-track error"),
                  ("y_error_m", "y_b/r [m]", "cross-track error")]  # fmt: skip
        ax_path.plot(any_rec["path_y_m"], any_rec["path_x_m"], "k--", label="desired")
        for label, rec in records.items():
            ax_path.plot(rec["east_m"], rec["north_m"], label=label)
        ax_path.set(xlabel="east [m]", ylabel="north [m]")
        ax_path.set_aspect("equal", adjustable="datalim")
        ax_path.grid(alpha=0.3)
    ax_path.set_title(title)
    for ax, (channel, ylabel, panel_title) in zip(axes, panels, strict=True):
        for label, rec in records.items():
            values = _numerically_zero_as_zero(rec[channel])
            ax.plot(rec["t_s"], np.degrees(values) if channel.endswith("_rad") else values,
                    label=label)  # fmt: skip
        ax.set(xlabel="t [s]", ylabel=ylabel, title=panel_title)
        ax.grid(alpha=0.3)
    if three_d:  # a legend would hide part of the 3-D view: the path's lines go on panel 2
        handles, labels = ax_path.get_legend_handles_labels()
        axes[0].legend(handles, labels, fontsize="small")
    else:
        ax_path.legend(fontsize="small")
        axes[0].legend(fontsize="small")
    return fig


def l2_gain(study, path) -> Path:
    """L2-gain experiment: ∫‖p‖²/∫‖w‖² ÷ γ² against the amplitude of w1, one panel per
    design (γ = 1; γ near γ_min), a line per order and signal; hollow markers: fins
    saturated; the bound (1) dashed. Colour: the order; marker: the signal."""
    gammas = study.gammas
    fig, axes = plt.subplots(1, len(gammas), figsize=(6.5 * len(gammas), 6.5), squeeze=False)
    markers = {"peak": "o", "chirp": "s", "pulse": "^"}
    for ax, gamma in zip(axes[0], gammas, strict=True):
        pts = [p for p in study.points if p.gamma == gamma]
        for order in sorted({p.order for p in pts}):
            for sig in dict.fromkeys(p.signal for p in pts):
                line = [p for p in pts if p.order == order and p.signal == sig]
                if not line:
                    continue
                amp = np.abs([p.amplitude_n for p in line])
                ratio = np.array([p.ratio_over_gamma_sq for p in line])
                marker = "v" if line[0].amplitude_n < 0 else markers.get(line[0].kind, "o")
                (h,) = ax.loglog(amp, ratio, marker=marker, lw=1, color=f"C{order - 1}",
                                 label=f"order {order}, {sig}")  # fmt: skip
                sat = np.array([p.saturated for p in line])
                ax.loglog(amp[sat], ratio[sat], ls="none", marker="o", ms=11, mfc="none",
                          color=h.get_color())  # fmt: skip
        ax.axhline(1.0, color="r", ls="--", lw=1, label="γ² (eq. 14)")
        label = "γ = 1 (paper)" if gamma == 1.0 else f"γ = {gamma / study.gamma_min:g} γ_min"
        ax.set(title=f"L2 gain, {label}", xlabel="|amplitude| of w1 [N]",
               ylabel="∫‖p‖² dt / ∫‖w‖² dt ÷ γ²")  # fmt: skip
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    return save_figure(fig, path)
