"""Adaptive (self-tuning) fuzzy PID, the paper's AFPID baseline (paper §1, §5.2, ref. [37]).

The paper's reference [37] is not available, so this follows the standard fuzzy
self-tuning PID template:

* Source of the rule tables: Liu Jinkun, *Advanced PID Control and MATLAB Simulation*
  (先进PID控制MATLAB仿真, Publishing House of Electronics Industry), the fuzzy
  self-tuning PID example ("Fuzzy Tunning PID Control", ``fuzzpid.fis``): inputs the
  error ``e`` and its change ``ec``, outputs ``dKp, dKi, dKd``, seven levels
  NB NM NS ZO PS PM PB on each, 49 rules per output. Our tables
  :data:`DELTA_KP_RULES`, :data:`DELTA_KI_RULES`, :data:`DELTA_KD_RULES` are that rule list
  (rows = e from NB to PB, columns = ec from NB to PB) as printed in the book and
  reproduced in many embedded fuzzy-PID implementations. One entry differs between the
  printed table and the rule list of the book's MATLAB example: dKd at (e = PM,
  ec = NM) is NS in the table and PS in the rule list; we keep the printed NS
  (tests/controllers/test_afpid.py checks the other entries against the rule list).
* Mamdani inference: AND = min, implication = min (clipping), aggregation = max,
  centroid defuzzification.
* Membership functions: triangular, uniformly spaced on the normalised universe
  [-3, 3] with peaks at -3, -2, ..., 3 and half-width 1 (a partition of unity; NB/PB are
  shoulders that stay at 1 beyond +-3 for the inputs, half triangles on the output
  universe). Liu's example mixes z/s-shaped end sets and uneven triangles; uniform
  triangles are the common simplification. With these, the output of a single fired PB
  rule is the centroid of the half triangle on [2, 3], i.e. 8/3, so the reachable output
  range is [-8/3, 8/3].

Scaling: the normalised inputs are ``E = clip(k_e e, -3, 3)``, ``EC = clip(k_ec ec, -3, 3)``
(``k_e = 3 / e_full``, ``k_ec = 3 / ec_full``: ``e_full``, ``ec_full`` are the input
magnitudes mapped onto the outer level); the outputs are ``dK = (dK_max / 3) * out`` with
``out`` in [-8/3, 8/3] the defuzzified value, and the gains ``K = max(0, K0 + dK)``.

Speed: the inference surface is precomputed once per process on a (121 x 121) grid of the
normalised inputs (step 0.05; centroid on 301 output points; ~0.5-2 s depending on load)
and read by bilinear interpolation: ~6 us per lookup and ~8-10 us per controller call in
pure Python, no fuzzy-toolkit overhead. :func:`mamdani_inference` is the exact reference
it is built from; the interpolation error is at most ~0.05 on the normalised output
range +-8/3 (< 2 % of dK_max; the min-AND surface has kinks between nodes), mean < 0.005.

The PID law (continuous-time, positional):

    effort = Kp e + Ki int(e) dt + Kd ec,    command = sat(output_sign * effort, limit)

with the integral by rectangles ``I_k = I_{k-1} + e_k (t_k - t_{k-1})`` and anti-windup by
conditional integration (the integral is frozen while the command is saturated and the
error would drive it further into saturation).

Two adapters implement the :class:`controllers.base.Controller` protocol
``command = controller(t_s, x)``:

* :class:`AFPIDYaw` with ``x = [v, r, psi - psi_d]``: ``e = psi_d - psi = -x[2]`` (wrapped),
  ``ec = -r = -x[1]`` by default (``derivative="rate"``: exact for a constant ``psi_d``,
  and it does not kick on steps of ``psi_d``), or ``derivative="difference"``: the
  backward difference of ``e`` between calls.
* :class:`AFPIDDepth` with ``x = [w, q, theta, z - z_d]``: ``e = z_d - z = -x[3]``,
  ``ec = -zdot`` with ``zdot = w cos(theta) - u sin(theta)`` at the given surge speed
  (``derivative="rate"``) or the backward difference of ``e``.

Sign: INFANTE's rudder has ``C_Ndr < 0`` (positive rudder turns the nose to port), so a
positive yaw error ``psi_d - psi`` needs a negative rudder, ``output_sign = -1``. Its stern
plane in ``model/infante.xml`` has ``C_Mds > 0`` (positive plane pitches the nose up and the
vehicle rises), so a positive depth error ``z_d - z`` (target deeper) also needs a negative
plane: ``output_sign = -1`` for depth too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from controllers.angles import wrap_angle
from controllers.base import saturate

__all__ = [
    "DELTA_KD_RULES",
    "DELTA_KI_RULES",
    "DELTA_KP_RULES",
    "LEVELS",
    "AFPIDDepth",
    "AFPIDYaw",
    "AdaptiveFuzzyPID",
    "FuzzyGainSchedule",
    "FuzzyPIDConfig",
    "INFANTE_DEPTH_DEFAULTS",
    "INFANTE_YAW_DEFAULTS",
    "mamdani_inference",
    "membership",
]

#: Linguistic levels, index 0..6, centred at -3..3 on the normalised universe.
LEVELS = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")
NB, NM, NS, ZO, PS, PM, PB = range(-3, 4)

#: dKp rules (Liu Jinkun), rows e = NB..PB, columns ec = NB..PB; entries are level centres.
DELTA_KP_RULES = np.array(
    [
        [PB, PB, PM, PM, PS, ZO, ZO],
        [PB, PB, PM, PS, PS, ZO, NS],
        [PM, PM, PM, PS, ZO, NS, NS],
        [PM, PM, PS, ZO, NS, NM, NM],
        [PS, PS, ZO, NS, NS, NM, NM],
        [PS, ZO, NS, NM, NM, NM, NB],
        [ZO, ZO, NM, NM, NM, NB, NB],
    ]
)
#: dKi rules (Liu Jinkun), same layout.
DELTA_KI_RULES = np.array(
    [
        [NB, NB, NM, NM, NS, ZO, ZO],
        [NB, NB, NM, NS, NS, ZO, ZO],
        [NB, NM, NS, NS, ZO, PS, PS],
        [NM, NM, NS, ZO, PS, PM, PM],
        [NM, NS, ZO, PS, PS, PM, PB],
        [ZO, ZO, PS, PS, PM, PB, PB],
        [ZO, ZO, PS, PM, PM, PB, PB],
    ]
)
#: dKd rules (Liu Jinkun), same layout.
DELTA_KD_RULES = np.array(
    [
        [PS, NS, NB, NB, NB, NM, PS],
        [PS, NS, NB, NM, NM, NS, ZO],
        [ZO, NS, NM, NM, NS, NS, ZO],
        [ZO, NS, NS, NS, NS, NS, ZO],
        [ZO, ZO, ZO, ZO, ZO, ZO, ZO],
        [PB, NS, PS, PS, PS, PS, PB],
        [PB, PM, PM, PM, PS, PS, PB],
    ]
)
_RULES = np.stack([DELTA_KP_RULES, DELTA_KI_RULES, DELTA_KD_RULES])  # (3, 7, 7)
_CENTRES = np.arange(-3.0, 4.0)


def membership(x) -> np.ndarray:
    """Degrees of membership of ``x`` in NB..PB, shape ``x.shape + (7,)``.

    Triangles of half-width 1 centred at -3..3; the end sets are shoulders (1 beyond +-3).
    The degrees sum to 1 everywhere.
    """
    xc = np.clip(np.asarray(x, dtype=float), -3.0, 3.0)
    return np.maximum(0.0, 1.0 - np.abs(xc[..., None] - _CENTRES))


def mamdani_inference(E, EC, n_output: int = 601) -> np.ndarray:
    """Exact Mamdani min–max inference with centroid defuzzification (reference).

    With the uniform triangles at most two levels of each input are active, so at most
    four rules fire; the aggregated output set is ``max_r min(w_r, mu_{L_r}(y))`` over
    those rules (rules with zero strength contribute nothing), and its centroid is
    integrated by the trapezoid rule on ``n_output`` points of the output universe [-3, 3]
    (second-order accurate: the centroid error is below 1e-4 at the default 601 points).

    Parameters
    ----------
    E, EC : float or array
        Normalised inputs (clipped to [-3, 3]).
    n_output : int
        Points of the output universe [-3, 3] for the centroid integral.

    Returns
    -------
    numpy.ndarray
        Shape ``broadcast(E, EC).shape + (3,)``: defuzzified (dKp, dKi, dKd) on the
        normalised output universe, each in [-8/3, 8/3].
    """
    E, EC = np.broadcast_arrays(np.asarray(E, float), np.asarray(EC, float))
    shape = E.shape
    e = np.clip(E.ravel(), -3.0, 3.0) + 3.0  # in [0, 6]: level index coordinate
    c = np.clip(EC.ravel(), -3.0, 3.0) + 3.0
    i0 = np.minimum(np.floor(e).astype(int), 5)
    j0 = np.minimum(np.floor(c).astype(int), 5)
    fe, fc = e - i0, c - j0  # membership of the upper level
    mu_e = np.stack([1.0 - fe, fe], axis=1)  # levels i0, i0 + 1
    mu_c = np.stack([1.0 - fc, fc], axis=1)
    y = np.linspace(-3.0, 3.0, n_output)
    trapezoid = np.ones(n_output)
    trapezoid[[0, -1]] = 0.5
    mu_levels = np.maximum(0.0, 1.0 - np.abs(y[None, :] - _CENTRES[:, None]))  # (7, ny)
    result = np.empty((e.size, 3))
    agg = np.empty((e.size, n_output))
    clipped = np.empty_like(agg)
    for k in range(3):
        agg.fill(0.0)
        for a in (0, 1):
            for b in (0, 1):
                w = np.minimum(mu_e[:, a], mu_c[:, b])  # AND = min
                level = _RULES[k][i0 + a, j0 + b] + 3  # consequent level index
                np.minimum(w[:, None], mu_levels[level], out=clipped)  # implication = min
                np.maximum(agg, clipped, out=agg)  # aggregation = max
        result[:, k] = (agg @ (trapezoid * y)) / (agg @ trapezoid)
    return result.reshape(shape + (3,))


@lru_cache(maxsize=4)
def _table(step: float) -> np.ndarray:
    n = int(round(6.0 / step)) + 1
    grid = np.linspace(-3.0, 3.0, n)
    E, EC = np.meshgrid(grid, grid, indexing="ij")
    out = np.empty((n, n, 3))
    rows = max(1, 2000 // n)
    for i in range(0, n, rows):
        out[i : i + rows] = mamdani_inference(E[i : i + rows], EC[i : i + rows], n_output=301)
    out.setflags(write=False)
    return out


class FuzzyGainSchedule:
    """Precomputed ``(E, EC) -> (dKp, dKi, dKd)`` on the normalised universes.

    Parameters
    ----------
    step : float
        Grid step of the lookup table on [-3, 3] (default 0.05 -> 121 x 121 nodes, built
        once per process and cached per step).
    """

    def __init__(self, step: float = 0.05):
        if not (step > 0 and abs(6.0 / step - round(6.0 / step)) < 1e-9):
            raise ValueError(f"step = {step}: expected > 0 and dividing 6 evenly")
        self.step = float(step)
        self.table = _table(self.step)
        self._n = self.table.shape[0]
        self._rows = self.table.tolist()  # nested lists: fast scalar indexing

    def __call__(self, E: float, EC: float) -> tuple[float, float, float]:
        """Bilinear interpolation of the table at (E, EC), clipped to [-3, 3]."""
        n1 = self._n - 1
        fe = (min(3.0, max(-3.0, E)) + 3.0) / self.step
        fc = (min(3.0, max(-3.0, EC)) + 3.0) / self.step
        i = min(int(fe), n1 - 1)
        j = min(int(fc), n1 - 1)
        a, b = fe - i, fc - j
        r0, r1 = self._rows[i], self._rows[i + 1]
        w00, w01, w10, w11 = (1 - a) * (1 - b), (1 - a) * b, a * (1 - b), a * b
        p00, p01, p10, p11 = r0[j], r0[j + 1], r1[j], r1[j + 1]
        return (
            w00 * p00[0] + w01 * p01[0] + w10 * p10[0] + w11 * p11[0],
            w00 * p00[1] + w01 * p01[1] + w10 * p10[1] + w11 * p11[1],
            w00 * p00[2] + w01 * p01[2] + w10 * p10[2] + w11 * p11[2],
        )


@dataclass(frozen=True)
class FuzzyPIDConfig:
    """Gains and scalings of one AFPID loop (all SI; ``e`` in the loop's error unit).

    Attributes
    ----------
    kp0, ki0, kd0 : float
        Base gains (>= 0) [command per e, per e s, per e/s].
    delta_kp_max, delta_ki_max, delta_kd_max : float
        Output scalings: ``dK = (dK_max / 3) * out`` (>= 0).
    e_full : float
        Error magnitude mapped onto the outer level (``k_e = 3 / e_full``) (> 0).
    ec_full : float
        Error-rate magnitude mapped onto the outer level (``k_ec = 3 / ec_full``) (> 0).
    limit_rad : float
        Fin saturation [rad] (> 0).
    output_sign : float
        +1 or -1: ``command = sat(output_sign * effort)``.
    integral_band : float or None
        Integral separation: integrate only while ``|e| <= integral_band`` (> 0); ``None``
        integrates always. Keeps a large transient error from winding the integral up.
    """

    kp0: float
    ki0: float
    kd0: float
    delta_kp_max: float
    delta_ki_max: float
    delta_kd_max: float
    e_full: float
    ec_full: float
    limit_rad: float
    output_sign: float = -1.0
    integral_band: float | None = None

    def __post_init__(self):
        for name in ("kp0", "ki0", "kd0", "delta_kp_max", "delta_ki_max", "delta_kd_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"afpid.{name} = {v}: expected finite and >= 0")
        for name in ("e_full", "ec_full", "limit_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"afpid.{name} = {v}: expected finite and > 0")
        if self.output_sign not in (1.0, -1.0):
            raise ValueError(f"afpid.output_sign = {self.output_sign}: expected +1 or -1")
        band = self.integral_band
        if band is not None and not (math.isfinite(band) and band > 0):
            raise ValueError(f"afpid.integral_band = {band}: expected None or finite > 0")


#: INFANTE yaw at u = 2 m/s, tuned on the paper's linear model (F_s, G_s2 of §4) with the
#: 0.2 s fin servo of model/infante.xml and a 0.1 s control step (tests/controllers/test_afpid.py):
#: a +-30° step settles to 2 % in about 19 s with about 5.5° overshoot, rudder <= 45°.
#: A plain PD with the NHSF-like gains (Kp 1, Kd 2) overshoots 16° on this plant (it
#: lacks the NHSF's sway feedback), hence the stronger derivative. The integral is kept
#: small: a larger one winds up during the long turn and slows the tail.
INFANTE_YAW_DEFAULTS = FuzzyPIDConfig(
    kp0=1.5,
    ki0=0.005,
    kd0=5.0,
    delta_kp_max=0.5,
    delta_ki_max=0.005,
    delta_kd_max=1.5,
    e_full=math.radians(30.0),
    ec_full=0.1,
    limit_rad=math.radians(45.0),
    output_sign=-1.0,
)

#: Depth defaults for the *assumed* diving plane of model/infante.xml (heave/pitch
#: coefficients, BG = 5 cm) at u = 2 m/s, e in m, ec in m/s; tuned on its linearisation
#: (tests/controllers/test_afpid.py): a 10 m depth step settles to 0.2 m in about 70 s with pitch
#: <= 18° and stern plane <= 17°. Larger Kp pitches the vehicle beyond 30° on such a step.
#: Integral separation (|e| <= 0.5 m) keeps the integral from winding up on the descent.
#: Retune if the diving-plane coefficients change.
INFANTE_DEPTH_DEFAULTS = FuzzyPIDConfig(
    kp0=0.05,
    ki0=0.002,
    kd0=0.4,
    delta_kp_max=0.03,
    delta_ki_max=0.002,
    delta_kd_max=0.2,
    e_full=5.0,
    ec_full=0.5,
    limit_rad=math.radians(45.0),
    output_sign=-1.0,
    integral_band=0.5,
)


class AdaptiveFuzzyPID:
    """Fuzzy self-tuning PID on a scalar error; see the module docstring.

    Parameters
    ----------
    config : FuzzyPIDConfig
        Gains, scalings, limit and sign.
    schedule : FuzzyGainSchedule, optional
        Shared lookup table (default: the cached 0.05-step table).

    Attributes
    ----------
    gains : tuple of float
        ``(Kp, Ki, Kd)`` used at the last call (for recording).
    integral : float
        ``int(e) dt`` [e s].
    """

    def __init__(self, config: FuzzyPIDConfig, schedule: FuzzyGainSchedule | None = None):
        if not isinstance(config, FuzzyPIDConfig):
            raise TypeError(f"config: expected FuzzyPIDConfig, got {type(config).__name__}")
        self.config = config
        self.schedule = schedule if schedule is not None else FuzzyGainSchedule()
        c = config
        self._ke, self._kec = 3.0 / c.e_full, 3.0 / c.ec_full
        self._dkp, self._dki, self._dkd = c.delta_kp_max / 3, c.delta_ki_max / 3, c.delta_kd_max / 3
        self.reset()

    def reset(self) -> None:
        """Clear the integral, the time base and the last error."""
        self.integral = 0.0
        self._t_prev: float | None = None
        self._e_prev: float | None = None
        self.gains = (self.config.kp0, self.config.ki0, self.config.kd0)

    def step(self, t_s: float, e: float, ec: float | None) -> float:
        """One control step: error ``e``, its rate ``ec`` (``None``: backward difference).

        Returns the saturated command [rad].
        """
        c = self.config
        dt = 0.0 if self._t_prev is None else t_s - self._t_prev
        if dt < 0:
            raise ValueError(f"afpid.t_s = {t_s}: time went backwards (previous {self._t_prev})")
        if ec is None:
            ec = 0.0 if (self._e_prev is None or dt == 0) else (e - self._e_prev) / dt
        d_kp, d_ki, d_kd = self.schedule(self._ke * e, self._kec * ec)
        kp = max(0.0, c.kp0 + self._dkp * d_kp)
        ki = max(0.0, c.ki0 + self._dki * d_ki)
        kd = max(0.0, c.kd0 + self._dkd * d_kd)
        band = c.integral_band
        integral = self.integral + (e * dt if band is None or abs(e) <= band else 0.0)
        raw = c.output_sign * (kp * e + ki * integral + kd * ec)
        command = saturate(raw, c.limit_rad)
        # conditional integration: keep the new integral unless it pushes into saturation
        if raw == command or (raw > command) != (c.output_sign * e > 0):
            self.integral = integral
        self.gains = (kp, ki, kd)
        self._t_prev, self._e_prev = t_s, e
        return command


class AFPIDYaw(AdaptiveFuzzyPID):
    """AFPID steering controller, ``rudder = controller(t_s, [v, r, psi - psi_d])``.

    Parameters
    ----------
    config : FuzzyPIDConfig
        Default :data:`INFANTE_YAW_DEFAULTS`.
    derivative : {"rate", "difference"}
        ``ec = -r`` (default) or the backward difference of ``e``.
    """

    def __init__(self, config: FuzzyPIDConfig = INFANTE_YAW_DEFAULTS, derivative="rate", **kw):
        if derivative not in ("rate", "difference"):
            raise ValueError(f"afpid.derivative = {derivative!r}: expected 'rate' or 'difference'")
        self.derivative = derivative
        super().__init__(config, **kw)

    def __call__(self, t_s: float, x) -> float:
        e = -wrap_angle(float(x[2]))
        ec = -float(x[1]) if self.derivative == "rate" else None
        return self.step(float(t_s), e, ec)


class AFPIDDepth(AdaptiveFuzzyPID):
    """AFPID depth controller, ``stern = controller(t_s, [w, q, theta, z - z_d])``.

    Parameters
    ----------
    config : FuzzyPIDConfig
        Default :data:`INFANTE_DEPTH_DEFAULTS` (e in m).
    speed_m_s : float
        Surge speed u used in ``zdot = w cos(theta) - u sin(theta)`` [m/s].
    derivative : {"rate", "difference"}
        ``ec = -zdot`` (default) or the backward difference of ``e``.
    """

    def __init__(
        self,
        config: FuzzyPIDConfig = INFANTE_DEPTH_DEFAULTS,
        speed_m_s: float = 2.0,
        derivative="rate",
        **kw,
    ):
        if derivative not in ("rate", "difference"):
            raise ValueError(f"afpid.derivative = {derivative!r}: expected 'rate' or 'difference'")
        if not math.isfinite(speed_m_s):
            raise ValueError(f"afpid.speed_m_s = {speed_m_s}: expected a finite speed")
        self.derivative = derivative
        self.speed_m_s = float(speed_m_s)
        super().__init__(config, **kw)

    def __call__(self, t_s: float, x) -> float:
        w, theta, dz = float(x[0]), float(x[2]), float(x[3])
        e = -dz
        if self.derivative == "rate":
            ec = -(w * math.cos(theta) - self.speed_m_s * math.sin(theta))
        else:
            ec = None
        return self.step(float(t_s), e, ec)
