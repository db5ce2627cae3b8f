"""``auvsim learn``: train a heading policy, then score it beside NHSF and AFPID.

:func:`learn` trains (:func:`auvsim.envs.ars.train` on the fleet), then runs the learned
policy, the scenario's NHSF law and AFPID through the same single environments on seeds
the training never drew (:data:`HELD_OUT_SEED0` on), on the evaluation scenario (default
the training one; its ``[run] duration_s`` as the episode), and optionally on a
robustness campaign (each held-out seed a row of its sampler). It writes ``policy.json``,
``learning_curve.png``, ``table.txt`` and ``table.json`` into the output directory and
returns the table rows with the verdict: whether the learned policy beats NHSF as
measured (lower median and lower 95th-percentile yaw error, neither diverging more).
"""

from __future__ import annotations

import json
from pathlib import Path

from auvsim.envs.ars import ArsSettings, train
from auvsim.envs.evaluate import format_table, score, table
from auvsim.envs.policies import baseline_policy
from auvsim.envs.tracking import HeadingEnv

#: Held-out evaluation seeds start here; training seeds are drawn below 2^31 - 1 from the
#: trainer's generator, so the evaluation's (1e10 + i) are never training seeds.
HELD_OUT_SEED0 = 10_000_000_000


def verdict(rows: list[dict]) -> str:
    """ "beats NHSF" or "does not beat NHSF", with the numbers that decide it."""
    by = {r["policy"]: r for r in rows}
    mine, nhsf = by["learned"], by["nhsf"]
    better = (
        mine["yaw_error_median_deg"] < nhsf["yaw_error_median_deg"]
        and mine["yaw_error_p95_deg"] < nhsf["yaw_error_p95_deg"]
        and mine["diverged"] <= nhsf["diverged"]
    )
    word = "beats" if better else "does not beat"
    return (
        f"learned {word} NHSF as measured: |yaw error| median {mine['yaw_error_median_deg']:.3f}"
        f" vs {nhsf['yaw_error_median_deg']:.3f} deg, p95 {mine['yaw_error_p95_deg']:.3f} vs "
        f"{nhsf['yaw_error_p95_deg']:.3f} deg; fin activity: rudder p99 "
        f"{mine['rudder_p99_deg']:.2f} vs {nhsf['rudder_p99_deg']:.2f} deg, rate RMS "
        f"{mine['rudder_rate_rms_deg_s']:.2f} vs {nhsf['rudder_rate_rms_deg_s']:.2f} deg/s, "
        f"diverged {mine['diverged']} vs {nhsf['diverged']} of {mine['episodes']}"
    )


def compare(policy, scenario, seeds, **env) -> list[dict]:
    """Table rows of the learned ``policy``, NHSF and AFPID on ``scenario``'s episodes."""
    envs = HeadingEnv(scenario, **env)
    policies = {"learned": policy, "nhsf": baseline_policy(envs),
                "afpid": baseline_policy(envs, "afpid")}  # fmt: skip
    rows = table({name: score(envs, p, seeds) for name, p in policies.items()})
    envs.close()
    return rows


def plot_curve(curve: list[float], path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 3.5))
    ax.plot(range(1, len(curve) + 1), curve, marker="o", markersize=3)
    ax.set_xlabel("ARS iteration")
    ax.set_ylabel("mean episode return of W")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def learn(scenario, out: Path, settings: ArsSettings | None = None, *,
          evaluate: str | None = None, seeds: int = 10, robustness: str | None = None,
          progress=None, workers: int = 1, **env) -> dict:  # fmt: skip
    """Train (on ``workers`` processes, :func:`auvsim.envs.ars.train`), score and write (see
    the module docstring); returns the summary dict."""
    out, settings = Path(out), settings or ArsSettings()
    result = train(scenario, settings, progress=progress, workers=workers, **env)
    held_out = [HELD_OUT_SEED0 + i for i in range(seeds)]
    target = evaluate or scenario
    rows = compare(result.policy, target, held_out, episode_s=_full(target))
    summary = {"scenario": str(scenario), "evaluated_on": str(target),
               "settings": settings.__dict__, "held_out_seeds": held_out,
               "vehicle_steps": result.vehicle_steps, "curve": result.curve, "table": rows,
               "verdict": verdict(rows)}  # fmt: skip
    text = f"{target}, {seeds} held-out seeds\n{format_table(rows)}\n{summary['verdict']}\n"
    if robustness is not None:
        robust = compare(result.policy, target, held_out, episode_s=_full(target),
                         randomise=str(Path(robustness).resolve()))  # fmt: skip
        summary["robustness"] = {"spec": str(robustness), "table": robust,
                                 "verdict": verdict(robust)}  # fmt: skip
        text += f"\nrobustness campaign {robustness} (row = seed mod runs)\n"
        text += f"{format_table(robust)}\n{verdict(robust)}\n"
    result.policy.save(out / "policy.json", scenario=str(scenario), settings=settings.__dict__)
    plot_curve(result.curve, out / "learning_curve.png",
               f"ARS on {scenario}: {settings.directions} directions x {settings.episodes} "
               f"seeds, degree {settings.degree}")  # fmt: skip
    (out / "table.txt").write_text(text)
    (out / "table.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    summary["text"] = text
    return summary


def _full(scenario) -> float:
    """The evaluation episode: the scenario's whole ``[run] duration_s``."""
    from auvsim.envs.tracking import resolve_scenario

    return resolve_scenario(scenario)[0].run.duration_s
