"""``auvsim synth``: run the NHSF synthesis for one plane of the model and print it.

With ``--json`` one JSON object is printed: ``theta`` (n x n list), ``u`` (list of
``{"exponents": [...], "coef": c}`` over the plane's state, steering x = [v, r, psi_error],
diving x = [w, q, theta, z_error]), ``w`` (one such list per disturbance channel; the
planes have one, w1), ``gamma``, ``gamma_min``, ``order``, ``hji_residual`` (max |HJI| on
64 states uniform in [-0.1, 0.1]^n against the plant expanded to order q + 2),
``closed_loop_eigs`` (eigenvalues of the linear closed loop F + G2 K as [re, im] pairs),
plus ``plane``, ``speed_m_s``, ``wsu``, ``state`` (component names) and ``linear_gain``.

Beyond the paper (issue 19): ``--integral`` (state ``psi_i`` / ``z_i``, the integral of the
error, weight ``--integral-weight``), ``--servo-in-model`` (state ``delta``, the fin; u is
then the servo command; ``--servo-tau``), ``--abs-terms odd`` (``--abs-epsilon``).
"""

from __future__ import annotations

import json

import numpy as np

from auvsim.cli.arguments import add_model_argument, model_path
from auvsim.errors import ConfigError
from auvsim.physics.vehicle import load_vehicle
from auvsim.scenarios.scenario import ControllerConfig
from controllers.hinf_synthesis import SynthesisError
from controllers.nhsf import diving_controller, steering_controller
from controllers.planes import ABS_TERMS, INTEGRAL_WEIGHT, ODD_EPSILON


def register(subparsers) -> None:
    parser = subparsers.add_parser("synth", help="NHSF synthesis for the steering/diving plane")
    parser.add_argument(
        "--plane",
        choices=["steering", "diving"],
        default="steering",
        help="steering (sway, yaw) or diving (heave, pitch) plane",
    )
    parser.add_argument("--speed", type=float, default=2.0, help="surge speed u0 [m/s]")
    parser.add_argument("--order", type=int, default=2, help="Taylor order q >= 1")
    parser.add_argument("--wsu", type=float, default=1.0, help="control weight W_su > 0")
    parser.add_argument("--gamma", type=float, default=1.0, help="attenuation level gamma")
    parser.add_argument(
        "--integral", action="store_true",
        help="integral action: augment the plane with the integral of its error state",
    )  # fmt: skip
    parser.add_argument("--integral-weight", type=float, default=INTEGRAL_WEIGHT,
                        help="penalty weight W_i > 0 on the integral [1/s]")  # fmt: skip
    parser.add_argument(
        "--servo-in-model",
        action="store_true",
        help="the fin servo as a first-order state of the synthesis model",
    )
    parser.add_argument(
        "--servo-tau",
        type=float,
        default=0.2,
        help="servo time constant > 0 [s] (with --servo-in-model)",
    )
    parser.add_argument(
        "--abs-terms",
        choices=list(ABS_TERMS),
        default="square",
        help="v|v|, r|r| in the model: square (paper), drop, odd surrogate",
    )
    parser.add_argument(
        "--abs-epsilon",
        type=float,
        default=ODD_EPSILON,
        help="eps of the odd surrogate a(sqrt(a^2+eps^2)-eps) > 0",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_model_argument(parser)
    parser.add_argument("--no-cache", action="store_true", help="ignore the disk cache")
    parser.set_defaults(func=_synth)


def synth_json(controller, plane: str, speed_m_s: float, wsu: float) -> dict:
    """The ``--json`` object of one synthesis (see the module docstring)."""
    s = controller.synthesis
    return {
        "plane": plane,
        "speed_m_s": speed_m_s,
        "wsu": wsu,
        "state": list(s.model.state_names),
        "theta": s.theta.tolist(),
        "u": s.u[0].to_json(),
        "w": [p.to_json() for p in s.w],
        "gamma": s.gamma,
        "gamma_min": s.gamma_min,
        "order": s.order,
        "hji_residual": s.hji_residual,
        "closed_loop_eigs": [[float(z.real), float(z.imag)] for z in s.closed_loop_eigs],
        "linear_gain": np.asarray(s.linear_gain).tolist(),
    }


def _synth(args) -> int:
    params = load_vehicle(model_path(args)).params
    factory = steering_controller if args.plane == "steering" else diving_controller
    try:
        controller = factory(
            params,
            speed_m_s=args.speed,
            order=args.order,
            wsu=args.wsu,
            gamma=args.gamma,
            cache=not args.no_cache,
            **_beyond(args),
        )
    except SynthesisError as exc:
        raise ConfigError(f"synth --plane {args.plane}: {exc}") from exc
    data = synth_json(controller, args.plane, args.speed, args.wsu)
    if args.json:
        print(json.dumps(data))
        return 0
    _print_summary(controller, data)
    return 0


def _beyond(args) -> dict:
    """Keywords of the options beyond the paper (empty: the paper's synthesis)."""
    for name, value in (
        ("--integral-weight", args.integral_weight),
        ("--servo-tau", args.servo_tau),
        ("--abs-epsilon", args.abs_epsilon),
    ):
        if not (np.isfinite(value) and value > 0):
            raise ConfigError(f"synth {name} {value!r}: expected a finite value > 0")
    return ControllerConfig(
        integral=args.integral, integral_weight=args.integral_weight,
        servo_in_model=args.servo_in_model, servo_tau_s=args.servo_tau,
        abs_terms=args.abs_terms, abs_epsilon=args.abs_epsilon,
    ).beyond_paper  # fmt: skip


def _print_summary(controller, data) -> None:
    s = controller.synthesis
    names = data["state"]
    print(
        f"NHSF {data['plane']} plane, u0 = {data['speed_m_s']:g} m/s, order q = {s.order}, "
        f"W_su = {data['wsu']:g}, gamma = {s.gamma:g} (gamma_min = {s.gamma_min:.4g})"
    )
    print(f"state x = [{', '.join(names)}]")
    print("Theta (eq. 28):")
    for row in s.theta:
        print("  " + "  ".join(f"{v:10.4f}" for v in row))
    gain = " ".join(f"{g:+.4g} {n}" for g, n in zip(np.atleast_1d(s.linear_gain), names))
    print(f"u[1] = {gain}")
    display = s.sympy()
    print(f"u(x) = {_rounded(display['u'][0])}")
    for i, w in enumerate(display["w"], start=1):
        print(f"w{i}(x) = {_rounded(w)}")
    eigs = ", ".join(f"{z.real:.4f}{z.imag:+.4f}j" for z in s.closed_loop_eigs)
    print(f"closed-loop eigenvalues (F + G2 K): {eigs}")
    print(f"max |HJI| on 64 states in [-0.1, 0.1]^n: {s.hji_residual:.3e}")
    print(f"cache: {s.info.get('cache', '?')}")


def _rounded(expr, digits: int = 4):
    import sympy as sp

    return (
        expr.xreplace({f: sp.Float(float(f"{float(f):.{digits}g}")) for f in expr.atoms(sp.Float)})
        if expr.atoms(sp.Float)
        else expr
    )
