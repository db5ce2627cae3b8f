"""The ``[faults]`` table of any scenario (steering, path, autopilot): what breaks, and when.

Parsed into a :class:`auvsim.physics.faults.FaultsConfig` (the models and what each fault
does are documented there; docs/faults.md has the measured effects). Every key is
optional; an actuator fault is a table, or an array of tables for several fins::

    [faults]
    seed = 0                        # the draws of the USBL outliers, integer >= 0

    [faults.stuck_fin]              # or [[faults.stuck_fin]], one per fin
    fin = "rudder"                  # "rudder" | "stern"
    onset_s = 60.0                  # >= 0 [s]
    angle_deg = 10.0                # optional: default, where the fin is at onset_s

    [faults.fin_rate_limit]
    fin = "rudder"
    rate_deg_s = 5.0                # > 0 [deg/s]
    onset_s = 0.0

    [faults.fin_effectiveness]
    fin = "stern"
    factor = 0.5                    # 0..1 of the fin's force
    onset_s = 0.0

    [faults.thrust_loss]
    fraction = 0.3                  # 0..1 of the commanded thrust lost
    onset_s = 0.0

    [faults.dvl]
    max_altitude_m = 30.0           # optional: a shorter bottom-lock range [m]
    dropouts_s = [[100.0, 160.0]]   # [start, end) windows without bottom lock [s]

    [faults.usbl]
    outlier_probability = 0.1       # 0..1 of the fixes
    outlier_m = 20.0                # >= 0, horizontal, in a random direction [m]
    latency_s = 2.0                 # >= 0, on top of the transceiver's [s]
    dropouts_s = [[200.0, 260.0]]   # pings without a fix [s]

    [faults.compass]
    steps = [[60.0, 15.0], [120.0, 0.0]]   # [time_s, bias_deg]: the bias from then on

    [faults.depth]
    drift_m_s = 0.01                # [-1, 1] m/s, positive reads deeper
    onset_s = 0.0

Every error is a :class:`~auvsim.errors.ConfigError` naming the file, the table and the key.
"""

from __future__ import annotations

import math

from auvsim.errors import ConfigError
from auvsim.physics import faults as f
from auvsim.scenarios.tomlconfig import Section, check_keys

_TABLES = {
    "stuck_fin": ("fin", "onset_s", "angle_deg"),
    "fin_rate_limit": ("fin", "rate_deg_s", "onset_s"),
    "fin_effectiveness": ("fin", "factor", "onset_s"),
    "thrust_loss": ("fraction", "onset_s"),
    "dvl": ("max_altitude_m", "dropouts_s"),
    "usbl": ("outlier_probability", "outlier_m", "latency_s", "dropouts_s"),
    "compass": ("steps",),
    "depth": ("drift_m_s", "onset_s"),
}
#: Tables that may be arrays of tables (one per fin).
_MANY = ("stuck_fin", "fin_rate_limit", "fin_effectiveness")


def parse_faults(source: str, table) -> f.FaultsConfig:
    """The :class:`~auvsim.physics.faults.FaultsConfig` of a ``[faults]`` table."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [faults] must be a table, got {type(table).__name__}")
    check_keys(source, "[faults]", table, ("seed", *_TABLES))
    top = Section(source, "faults", {k: v for k, v in table.items() if k == "seed"}, ("seed",))
    parts = {name: _tables(source, name, table[name]) for name in _TABLES if name in table}
    config = dict(seed=top.integer("seed", 0, 0))
    config["stuck"] = tuple(_stuck(s) for s in parts.get("stuck_fin", ()))
    config["rate_limits"] = tuple(_rate(s) for s in parts.get("fin_rate_limit", ()))
    config["effectiveness"] = tuple(_effect(s) for s in parts.get("fin_effectiveness", ()))
    for fin in f.FINS:
        if sum(s.fin == fin for s in config["stuck"]) > 1:
            raise ConfigError(f"{source}: [faults.stuck_fin]: {fin} is stuck twice; one angle")
    for name, build in (("thrust_loss", _thrust), ("dvl", _dvl), ("usbl", _usbl),
                        ("compass", _compass), ("depth", _depth)):  # fmt: skip
        if name in parts:
            config[name] = build(parts[name][0])
    return f.FaultsConfig(**config)


def _tables(source: str, name: str, value) -> list[Section]:
    many = isinstance(value, list)
    if many and name not in _MANY:
        raise ConfigError(f"{source}: [faults.{name}]: expected one table, not an array")
    items = value if many else [value]
    if many and not items:
        raise ConfigError(f"{source}: [[faults.{name}]]: an empty array")
    return [
        Section(source, f"faults.{name}" + (f"][{i}" if many else ""), item, _TABLES[name])
        for i, item in enumerate(items)
    ]


def _model(s: Section, build, **values):
    """``build(**values)``, its ValueError as a ConfigError naming the table."""
    try:
        return build(**values)
    except ValueError as exc:
        raise ConfigError(f"{s.source}: [{s.name}]: {exc}") from None


def _required(s: Section, key: str) -> None:
    if key not in s.table:
        raise ConfigError(f"{s.where(key)}: missing (expected {', '.join(_TABLES[_kind(s)])})")


def _kind(s: Section) -> str:
    return s.name.split(".")[1].split("]")[0]


def _fin(s: Section) -> str:
    _required(s, "fin")
    return s.choice("fin", "rudder", f.FINS)


def _onset(s: Section, required: bool = False) -> float:
    if required:
        _required(s, "onset_s")
    value = s.number("onset_s", 0.0)
    if value < 0:
        raise ConfigError(f"{s.where('onset_s')} = {value!r}: expected >= 0 s")
    return value


def _stuck(s: Section) -> f.StuckFin:
    angle = math.radians(s.number("angle_deg", 0.0)) if "angle_deg" in s.table else None
    return _model(s, f.StuckFin, fin=_fin(s), onset_s=_onset(s, True), angle_rad=angle)


def _rate(s: Section) -> f.FinRateLimit:
    _required(s, "rate_deg_s")
    rate = math.radians(s.positive("rate_deg_s", 1.0, " deg/s"))
    return _model(s, f.FinRateLimit, fin=_fin(s), rate_rad_s=rate, onset_s=_onset(s))


def _effect(s: Section) -> f.FinEffectiveness:
    _required(s, "factor")
    return _model(s, f.FinEffectiveness, fin=_fin(s), factor=s.number("factor", 1.0),
                  onset_s=_onset(s))  # fmt: skip


def _thrust(s: Section) -> f.ThrustLoss:
    _required(s, "fraction")
    return _model(s, f.ThrustLoss, fraction=s.number("fraction", 0.0), onset_s=_onset(s))


def _windows(s: Section, key: str, pair: str = "[start_s, end_s]") -> tuple:
    value = s.table.get(key, [])
    if not isinstance(value, list) or not all(
        isinstance(w, list) and len(w) == 2 and all(_is_number(v) for v in w) for w in value
    ):
        raise ConfigError(f"{s.where(key)} = {value!r}: expected a list of {pair}")
    return tuple((float(a), float(b)) for a, b in value)


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


def _dvl(s: Section) -> f.DvlFault:
    top = s.positive("max_altitude_m", 1.0, " m") if "max_altitude_m" in s.table else None
    return _model(s, f.DvlFault, max_altitude_m=top, dropouts_s=_windows(s, "dropouts_s"))


def _usbl(s: Section) -> f.UsblFault:
    return _model(
        s, f.UsblFault, outlier_probability=s.number("outlier_probability", 0.0),
        outlier_m=s.number("outlier_m", 0.0), latency_s=s.number("latency_s", 0.0),
        dropouts_s=_windows(s, "dropouts_s"),
    )  # fmt: skip


def _compass(s: Section) -> f.CompassFault:
    _required(s, "steps")
    steps = _windows(s, "steps", "[time_s, bias_deg]")
    return _model(s, f.CompassFault, steps=tuple((t, math.radians(b)) for t, b in steps))


def _depth(s: Section) -> f.DepthDrift:
    _required(s, "drift_m_s")
    return _model(s, f.DepthDrift, rate_m_s=s.number("drift_m_s", 0.0), onset_s=_onset(s))


# --------------------------------------------------------------------------- campaigns
#: Campaign parameters of the faults (:mod:`auvsim.scenarios.campaign_spec`): a row's value
#: replaces (or adds) that fault in the scenario's ``[faults]``. The stuck angles and the
#: compass bias in degrees; onsets in seconds; ``fault_thrust_loss`` the fraction lost.
FAULT_PARAMETERS = (
    "fault_rudder_stuck_deg", "fault_rudder_stuck_onset_s", "fault_stern_stuck_deg",
    "fault_stern_stuck_onset_s", "fault_rudder_rate_deg_s", "fault_rudder_effectiveness",
    "fault_thrust_loss", "fault_thrust_loss_onset_s", "fault_compass_bias_deg",
    "fault_compass_onset_s", "fault_depth_drift_m_s",
)  # fmt: skip


def fault_nominal(name: str, faults: f.FaultsConfig | None) -> float:
    """The value of a fault parameter in ``faults`` (the scenario's), or its no-fault one
    (angles, biases and losses 0, onsets 0, a rate limit of 1000 deg/s: none)."""
    faults = faults or f.FaultsConfig()
    stuck = {s.fin: s for s in faults.stuck}
    values = {"fault_rudder_rate_deg_s": 1000.0, "fault_rudder_effectiveness": 1.0}
    for fin in f.FINS:
        if fin in stuck:
            values[f"fault_{fin}_stuck_deg"] = math.degrees(stuck[fin].angle_rad or 0.0)
            values[f"fault_{fin}_stuck_onset_s"] = stuck[fin].onset_s
    for limit in faults.rate_limits:
        if limit.fin == "rudder":
            values["fault_rudder_rate_deg_s"] = math.degrees(limit.rate_rad_s)
    for loss in faults.effectiveness:
        if loss.fin == "rudder":
            values["fault_rudder_effectiveness"] = loss.factor
    if faults.thrust_loss is not None:
        values["fault_thrust_loss"] = faults.thrust_loss.fraction
        values["fault_thrust_loss_onset_s"] = faults.thrust_loss.onset_s
    if faults.compass is not None:
        onset, bias = faults.compass.steps[0]
        values.update(fault_compass_bias_deg=math.degrees(bias), fault_compass_onset_s=onset)
    if faults.depth is not None:
        values["fault_depth_drift_m_s"] = faults.depth.rate_m_s
    return float(values.get(name, 0.0))


def faults_with(row: dict, faults: f.FaultsConfig | None, source: str = "campaign"):
    """``faults`` (the scenario's ``[faults]``, or None) with a campaign row's fault
    parameters applied; None if neither has a fault."""
    given = {k: float(row[k]) for k in FAULT_PARAMETERS if k in row}
    if not given:
        return faults
    base = faults or f.FaultsConfig()

    def value(name):
        return given.get(name, fault_nominal(name, faults))

    try:
        changes = {}
        stuck = {s.fin: s for s in base.stuck}
        for fin in f.FINS:
            keys = (f"fault_{fin}_stuck_deg", f"fault_{fin}_stuck_onset_s")
            if any(k in given for k in keys):
                stuck[fin] = f.StuckFin(fin, value(keys[1]), math.radians(value(keys[0])))
        changes["stuck"] = tuple(stuck[fin] for fin in f.FINS if fin in stuck)
        if "fault_rudder_rate_deg_s" in given:
            others = tuple(r for r in base.rate_limits if r.fin != "rudder")
            limit = f.FinRateLimit("rudder", math.radians(given["fault_rudder_rate_deg_s"]))
            changes["rate_limits"] = (*others, limit)
        if "fault_rudder_effectiveness" in given:
            others = tuple(e for e in base.effectiveness if e.fin != "rudder")
            loss = f.FinEffectiveness("rudder", given["fault_rudder_effectiveness"])
            changes["effectiveness"] = (*others, loss)
        if any(k in given for k in ("fault_thrust_loss", "fault_thrust_loss_onset_s")):
            changes["thrust_loss"] = f.ThrustLoss(value("fault_thrust_loss"),
                                                  value("fault_thrust_loss_onset_s"))  # fmt: skip
        if any(k in given for k in ("fault_compass_bias_deg", "fault_compass_onset_s")):
            step = (value("fault_compass_onset_s"), math.radians(value("fault_compass_bias_deg")))
            changes["compass"] = f.CompassFault((step,))
        if "fault_depth_drift_m_s" in given:
            changes["depth"] = f.DepthDrift(given["fault_depth_drift_m_s"])
        return base.with_changes(**changes)
    except ValueError as exc:
        raise ConfigError(f"{source}: run {row.get('run')}: {exc} (narrow its range)") from None
