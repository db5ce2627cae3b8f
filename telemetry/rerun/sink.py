"""Rerun telemetry sink: a run's state on a sim-time timeline, live or recorded.

Imports nothing from :mod:`auvsim`: the sink takes a :class:`telemetry.record.RunRecord`
(or any mapping of channel name -> 1-D array with a ``"t_s"`` channel), single rows of
plain floats, the vehicle's shape as a plain list of geom dicts and the ocean as a mapping
of plain arrays (both described, and drawn, by :mod:`telemetry.rerun.geometry`).

Frames (docs/design.md §2): world NED, body FRD. The world entity declares
``RIGHT_HAND_Z_DOWN``; positions are logged in NED as they are, the body pose as the
ZYX-Euler (Fossen) rotation body -> NED.

Entities
--------
``world``                    static ``ViewCoordinates.RIGHT_HAND_Z_DOWN``
``world/vehicle``            pose: ``Transform3D`` (translation north/east/down,
                             quaternion of roll/pitch/yaw), on ``sim_time``
``world/vehicle/<geom>``     static shape per geom (``Ellipsoids3D``, ``Boxes3D``,
                             ``Cylinders3D``); fins additionally rotate with
                             ``rudder_rad`` / ``stern_rad`` (see
                             :func:`telemetry.rerun.geometry.fin_orientation_xyzw`)
``world/trail``              one ``LineStrips3D`` segment per row (previous -> current
                             position); the 3-D view shows all rows up to the time cursor
``world/desired_path``       static ``LineStrips3D`` of the desired path
``world/target``             virtual target: ``Transform3D`` translation + static point
``plots/<group>/<series>``   ``Scalars`` per channel (:func:`channel_entity`)
``world/seafloor``           static ``Mesh3D`` of the bottom (``ocean["seafloor"]``)
``world/sea_surface``        ``Mesh3D`` of the free surface around the vehicle, moving with
                             the waves (``ocean["waves"]``), every ``1 / surface_rate_hz``
``world/current``            ``Arrows3D``: the water velocity at the vehicle (channels
                             ``water_north_m_s``, ``water_east_m_s``, ``water_down_m_s``)

Modes (:class:`RerunSink`): ``"spawn"`` a native viewer, ``"save"`` to an ``.rrd`` file,
``"serve"`` a gRPC server and web viewer (a ``rerun`` CLI subprocess bound to
127.0.0.1 by default), ``"connect"`` to a running viewer/server URL. An unreachable viewer
gives exactly one :class:`RerunUnavailableWarning` and the sink turns into a no-op.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from telemetry.attitude import attitude
from telemetry.mavlink.transport import free_port, port_open
from telemetry.rerun.geometry import (
    check_ocean,
    current_arrow,
    fin_of,
    fin_transform_columns,
    geom_pose,
    geom_shape,
    rgba_u8,
    sea_surface_mesh,
    seafloor_mesh,
)
from telemetry.rerun.viewer import (
    DEFAULT_GRPC_PORT,
    DEFAULT_WEB_PORT,
    ViewerProcess,
    find_rerun_executable,
    grpc_url,
    parse_grpc_url,
)
from telemetry.warn_once import WarnOnce

TIMELINE = "sim_time"
TIME = "t_s"
MODES = ("spawn", "save", "serve", "connect")

#: Known channels -> (plot group, series name). Every other channel goes to
#: ``plots/other/<channel>``. Groups name their unit.
KNOWN_CHANNELS: dict[str, tuple[str, str]] = {
    "yaw_rad": ("yaw_rad", "yaw"),
    "yaw_desired_rad": ("yaw_rad", "desired"),
    "rudder_rad": ("fins_rad", "rudder"),
    "stern_rad": ("fins_rad", "stern_plane"),
    "v_m_s": ("sway_m_s", "v"),
    "r_rad_s": ("yaw_rate_rad_s", "r"),
    "down_m": ("depth_m", "depth"),
    "target_down_m": ("depth_m", "target"),
    "path_z_m": ("depth_m", "path"),
    "attenuation_ratio": ("attenuation_ratio", "R_a"),
    "w1_n": ("disturbance", "w1_n"),
    "w2_rad": ("disturbance", "w2_rad"),
    "north_m": ("position_m", "north"),
    "east_m": ("position_m", "east"),
    "target_north_m": ("position_m", "target_north"),
    "target_east_m": ("position_m", "target_east"),
    "path_x_m": ("position_m", "path_x"),
    "path_y_m": ("position_m", "path_y"),
    "roll_rad": ("attitude_rad", "roll"),
    "pitch_rad": ("attitude_rad", "pitch"),
    "u_m_s": ("velocity_m_s", "u"),
    "w_m_s": ("velocity_m_s", "w"),
    "p_rad_s": ("rates_rad_s", "p"),
    "q_rad_s": ("rates_rad_s", "q"),
    "thrust_n": ("thrust_n", "thrust"),
}
#: Plot groups shown in the first ("steering") tab of the default blueprint, in order.
PRIMARY_GROUPS = (
    "yaw_rad",
    "fins_rad",
    "sway_m_s",
    "yaw_rate_rad_s",
    "depth_m",
    "path_error_m",
    "attenuation_ratio",
    "disturbance",
)
POSITION = ("north_m", "east_m", "down_m")
EULER = ("roll_rad", "pitch_rad", "yaw_rad")
TARGET = ("target_north_m", "target_east_m", "target_down_m")
PATH = ("path_x_m", "path_y_m", "path_z_m")
FIN_CHANNELS = {"rudder": "rudder_rad", "stern_plane": "stern_rad"}
#: Derived path-error series (vehicle minus virtual target, NED [m]) when no channel
#: carries a path error itself; see :func:`channel_entity` for error channels.
DERIVED_ERRORS = {"north": 0, "east": 1, "down": 2}

WATER = ("water_north_m_s", "water_east_m_s", "water_down_m_s")
TRAIL_COLOR = (0.10, 0.55, 0.95, 1.0)
PATH_COLOR = (0.20, 0.80, 0.30, 1.0)
TARGET_COLOR = (0.90, 0.15, 0.15, 1.0)


class RerunUnavailableWarning(RuntimeWarning):
    """The rerun viewer or server could not be reached; the sink logs nothing further."""


# ============================================================================ channels
def _entity_part(name: str) -> str:
    return rr.escape_entity_path_part(name)


def channel_entity(name: str) -> str:
    """Entity path of the ``Scalars`` series that carries channel ``name``.

    Known channels (:data:`KNOWN_CHANNELS`) go to their plot group; channels whose name
    contains ``"error"`` go to ``plots/path_error_m/<name>``; anything else to
    ``plots/other/<name>``.
    """
    if name in KNOWN_CHANNELS:
        group, series = KNOWN_CHANNELS[name]
        return f"plots/{group}/{series}"
    if "error" in name:
        return f"plots/path_error_m/{_entity_part(name)}"
    return f"plots/other/{_entity_part(name)}"


def _has(names: Iterable[str], wanted: Sequence[str]) -> bool:
    names = set(names)
    return all(w in names for w in wanted)


def default_blueprint(channel_names: Iterable[str]) -> rrb.Blueprint:
    """3-D view beside the plots: a "steering" tab (yaw vs desired, fins, sway, yaw rate,
    depth, path errors, attenuation ratio, disturbances) and an "other" tab for the rest.

    Only groups that some channel feeds are shown; the 3-D view draws all data up to the
    time cursor, so the per-row trail segments accumulate into the trajectory.
    """
    names = [n for n in channel_names if n != TIME]
    groups: dict[str, None] = {}
    for name in names:
        groups[channel_entity(name).split("/")[1]] = None
    if _has(names, POSITION + TARGET) and not any("error" in n for n in names):
        groups["path_error_m"] = None
    primary = [g for g in PRIMARY_GROUPS if g in groups]
    secondary = [g for g in groups if g not in PRIMARY_GROUPS]

    def plots(group_names):
        return [rrb.TimeSeriesView(origin=f"plots/{g}", name=g) for g in group_names]

    tabs = []
    if primary:
        tabs.append(rrb.Grid(*plots(primary), name="steering"))
    if secondary:
        tabs.append(rrb.Grid(*plots(secondary), name="other"))
    view3d = rrb.Spatial3DView(
        origin="world",
        name="vehicle (NED)",
        time_ranges=rrb.VisibleTimeRange(
            TIMELINE,
            start=rrb.TimeRangeBoundary.infinite(),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        ),
    )
    right = rrb.Tabs(*tabs) if tabs else rrb.TextDocumentView(origin="plots", name="plots")
    return rrb.Blueprint(
        rrb.Horizontal(view3d, right, column_shares=[3, 2]),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True,
    )


# ============================================================================ helpers
def sim_time_ns(t_s):
    """Sim time [s] as ``numpy.timedelta64`` nanoseconds, rounded (not truncated)."""
    return np.round(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")


# ============================================================================ the sink
class RerunSink:
    """Send a run to rerun: a recorded :class:`RunRecord` in columns, or live rows.

    Parameters
    ----------
    mode : {"spawn", "save", "serve", "connect"}
        ``"save"``: write ``target`` (a ``.rrd`` path). ``"connect"``: stream to ``target``
        (``rerun+http://HOST:PORT/proxy``; default ``127.0.0.1:9876``). ``"spawn"``: start a
        native viewer on ``grpc_port`` and stream to it. ``"serve"``: start a ``rerun`` CLI
        gRPC server + web viewer bound to ``bind`` and stream to it (:attr:`viewer_url`).
    target : str or Path, optional
        File path (save) or URL (connect).
    geoms : sequence of dict, optional
        The vehicle's visual geoms (module docstring); drawn under ``world/vehicle``.
    rate_hz : float or None
        Live logging (:meth:`log_row`): at most this many rows per second of *sim time*;
        ``None`` logs every row. Recorded runs (:meth:`log_record`) log every row.
    desired_path_ned_m : array_like, shape (N, 3), optional
        Desired path polyline in NED [m], logged once as ``world/desired_path``.
    bind : str
        Address the spawned viewer / served CLI listens on (default loopback only).
    grpc_port, web_port : int
        Ports for spawn/serve; 0 picks a free port.
    application_id, recording_id : str
        rerun store identity (the recording id defaults to a fresh one).
    connect_timeout_s : float
        How long spawn/serve wait for the viewer, and connect probes the server.
    live_batch_s : float
        Live rows are buffered and sent in columns at most this often (wall clock [s]),
        and at :meth:`flush` / :meth:`close`: one ``send_columns`` per entity per batch
        instead of one ``log`` per entity per row.

    Notes
    -----
    Unreachable viewer (spawn fails, no display, port taken, connection refused, flush
    failing at close): exactly one :class:`RerunUnavailableWarning`; afterwards every
    method is a no-op and :attr:`enabled` is False. The simulation never sees an exception
    from the viewer side.
    """

    def __init__(
        self,
        mode: str = "save",
        target: str | Path | None = None,
        *,
        geoms: Sequence[Mapping] | None = None,
        rate_hz: float | None = 10.0,
        desired_path_ned_m=None,
        bind: str = "127.0.0.1",
        grpc_port: int = DEFAULT_GRPC_PORT,
        web_port: int = DEFAULT_WEB_PORT,
        application_id: str = "auvsim",
        recording_id: str | None = None,
        connect_timeout_s: float = 10.0,
        live_batch_s: float = 0.2,
        ocean: Mapping | None = None,
    ):
        if mode not in MODES:
            raise ValueError(f"rerun mode = {mode!r}: expected one of {MODES}")
        if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz = {rate_hz!r}: expected a finite value > 0 rows/s or None")
        if mode == "save" and target is None:
            raise ValueError("rerun mode 'save' needs target = PATH.rrd")
        self.mode = mode
        self.rate_hz = rate_hz
        self.ocean = check_ocean(ocean)
        self._last_surface_t: float | None = None
        self.geoms = [dict(g) for g in (geoms or [])]
        for g in self.geoms:
            geom_shape(g)  # validate now, not mid-run
        self.enabled = True
        self.path: Path | None = None
        self.server: ViewerProcess | None = None
        self.viewer_url: str | None = None
        self._warn = WarnOnce()
        self._static_done = False
        self._blueprint_names: tuple[str, ...] | None = None
        self._last_t: float | None = None
        self._last_pos: np.ndarray | None = None
        self._last_path: np.ndarray | None = None
        self._target_marker_done = False
        self.live_batch_s = float(live_batch_s)
        self._pending: list[tuple[float, dict]] = []
        self._last_send = time.monotonic()
        self.rows_logged = 0
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id)
        # One timeline only: sim time (no wall-clock log_time / log_tick on live rows).
        self.rec.set_log_time_enabled(False)
        self.rec.set_log_tick_enabled(False)
        self._open(target, bind, grpc_port, web_port, connect_timeout_s)
        if self.enabled and desired_path_ned_m is not None:
            self.log_desired_path(desired_path_ned_m)

    # ------------------------------------------------------------------ opening
    def _unavailable(self, reason: str) -> None:
        self.enabled = False
        self._warn(
            f"rerun {self.mode}: {reason}; the run continues without the viewer",
            RerunUnavailableWarning,
        )

    def _open(self, target, bind, grpc_port, web_port, timeout_s) -> None:
        if self.mode == "save":
            self.path = Path(target)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.rec.save(self.path)
            return
        if self.mode == "connect":
            url = str(target) if target is not None else grpc_url("127.0.0.1", DEFAULT_GRPC_PORT)
            host, port = parse_grpc_url(url)
            if not port_open(host, port, timeout_s=min(timeout_s, 2.0)):
                self._unavailable(f"cannot reach {url} (connection refused or timed out)")
                return
            self.viewer_url = url
            self.rec.connect_grpc(url)
            return
        exe = find_rerun_executable()
        if exe is None:
            self._unavailable("the `rerun` executable is neither on PATH nor beside Python")
            return
        grpc_port = grpc_port or free_port(bind)
        if self.mode == "spawn":
            if sys.platform.startswith("linux") and not (
                os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
            ):
                self._unavailable("no display (neither DISPLAY nor WAYLAND_DISPLAY is set)")
                return
            args = [exe, "--port", str(grpc_port), "--bind", bind, "--expect-data-soon"]
            proc = ViewerProcess(args, host=bind, grpc_port=grpc_port)
        else:
            web_port = web_port or free_port(bind)
            args = [exe, "--serve-web", "--bind", bind, "--port", str(grpc_port),
                    "--web-viewer-port", str(web_port)]  # fmt: skip
            proc = ViewerProcess(args, host=bind, grpc_port=grpc_port, web_port=web_port)
        reason = proc.wait_ready(timeout_s, grace_s=1.0 if self.mode == "spawn" else 0.2)
        if reason is not None:
            self._unavailable(reason)
            return
        self.server = proc
        self.viewer_url = proc.web_url or proc.grpc_url
        self.rec.connect_grpc(proc.grpc_url)

    # ------------------------------------------------------------------ static parts
    def _log_static(self) -> None:
        if self._static_done:
            return
        self._static_done = True
        rec = self.rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
        if self.ocean.get("seafloor") is not None:
            rec.log("world/seafloor", seafloor_mesh(self.ocean["seafloor"]), static=True)
        for i, geom in enumerate(self.geoms):
            entity = self._geom_entity(i, geom)
            rec.log(entity, geom_shape(geom), static=True)
            if fin_of(geom) is None:
                rec.log(entity, geom_pose(geom), static=True)

    @staticmethod
    def _geom_entity(i: int, geom: Mapping) -> str:
        name = str(geom.get("name") or f"geom_{i}")
        return f"world/vehicle/{_entity_part(name)}"

    def _log_target_marker(self) -> None:
        self.rec.log(
            "world/target",
            rr.Points3D([[0.0, 0.0, 0.0]], radii=0.4, colors=[rgba_u8(TARGET_COLOR)]),
            static=True,
        )

    def _log_series_styles(self, names: Iterable[str]) -> None:
        for name in names:
            if name == TIME:
                continue
            entity = channel_entity(name)
            self.rec.log(entity, rr.SeriesLines(names=[name]), static=True)

    def _send_blueprint(self, names: Iterable[str]) -> None:
        names = tuple(names)
        if self._blueprint_names == names:
            return
        self._blueprint_names = names
        self.rec.send_blueprint(default_blueprint(names), make_active=True, make_default=True)

    def log_desired_path(self, points_ned_m) -> None:
        """Log the desired path polyline (N, 3) in NED [m] as static ``world/desired_path``."""
        if not self.enabled:
            return
        pts = np.asarray(points_ned_m, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2 or not np.all(np.isfinite(pts)):
            raise ValueError(
                f"desired_path_ned_m has shape {pts.shape}: expected (N >= 2, 3) finite "
                "NED points [m]"
            )
        self._log_static()
        self.rec.log(
            "world/desired_path",
            rr.LineStrips3D([pts], radii=0.08, colors=[rgba_u8(PATH_COLOR)]),
            static=True,
        )

    # ------------------------------------------------------------------ recorded runs
    def log_record(self, record) -> None:
        """Log a whole recorded run in columns (``send_columns``), every row.

        Parameters
        ----------
        record : RunRecord or Mapping[str, array_like]
            Channels of equal length with ``"t_s"`` (sim time [s], non-decreasing).
        """
        if not self.enabled:
            return
        channels = getattr(record, "channels", record)
        if TIME not in channels:
            raise ValueError(f"a record needs a {TIME!r} channel; got {sorted(channels)}")
        data = {k: np.asarray(v, dtype=float).reshape(-1) for k, v in channels.items()}
        n = len(data[TIME])
        bad = {k: len(v) for k, v in data.items() if len(v) != n}
        if bad:
            raise ValueError(f"channels differ in length from {TIME} ({n} rows): {bad}")
        if n == 0:
            return
        if np.any(np.diff(data[TIME]) < 0):
            raise ValueError(f"{TIME} must be non-decreasing")
        self._log_columns(data, live=False)

    def _log_columns(self, data: dict[str, np.ndarray], *, live: bool) -> None:
        """Send rows in columns; ``live`` continues the trail and path trace of earlier
        batches (the record path draws the desired path once, statically)."""
        n = len(data[TIME])
        self._log_static()
        self._log_series_styles(data)
        rec = self.rec
        times = [rr.TimeColumn(TIMELINE, duration=sim_time_ns(data[TIME]))]
        for name, values in data.items():
            if name != TIME:
                rec.send_columns(channel_entity(name), indexes=times,
                                 columns=rr.Scalars.columns(scalars=values))  # fmt: skip
        names = set(data)
        if _has(names, POSITION):
            pos = np.column_stack([data[c] for c in POSITION])
            columns = {"translation": pos}
            if _has(names, EULER):
                columns["quaternion"] = np.atleast_2d(attitude(data).as_quat())
            rec.send_columns("world/vehicle", indexes=times,
                             columns=rr.Transform3D.columns(**columns))  # fmt: skip
            first = pos[:1] if self._last_pos is None else self._last_pos[None, :]
            segments = np.stack([np.vstack([first, pos[:-1]]), pos], axis=1)
            rec.send_columns("world/trail", indexes=times,
                             columns=rr.LineStrips3D.columns(strips=segments))  # fmt: skip
            if self._last_pos is None:
                rec.log("world/trail", rr.LineStrips3D.from_fields(
                    radii=0.06, colors=[rgba_u8(TRAIL_COLOR)]), static=True)  # fmt: skip
            self._last_pos = pos[-1]
            if _has(names, TARGET) and not any("error" in c for c in names):
                target = np.column_stack([data[c] for c in TARGET])
                for series, k in DERIVED_ERRORS.items():
                    rec.send_columns(
                        f"plots/path_error_m/{series}",
                        indexes=times,
                        columns=rr.Scalars.columns(scalars=pos[:, k] - target[:, k]),
                    )
                    rec.log(
                        f"plots/path_error_m/{series}",
                        rr.SeriesLines(names=[f"{series} (vehicle - target)"]),
                        static=True,
                    )
        if _has(names, TARGET):
            if not self._target_marker_done:
                self._log_target_marker()
                self._target_marker_done = True
            target = np.column_stack([data[c] for c in TARGET])
            rec.send_columns("world/target", indexes=times,
                             columns=rr.Transform3D.columns(translation=target))  # fmt: skip
        if _has(names, PATH):
            path = np.column_stack([data[c] for c in PATH])
            if live:
                first = path[:1] if self._last_path is None else self._last_path[None, :]
                segments = np.stack([np.vstack([first, path[:-1]]), path], axis=1)
                if self._last_path is None:
                    rec.log("world/desired_path_trace", rr.LineStrips3D.from_fields(
                        radii=0.08, colors=[rgba_u8(PATH_COLOR)]), static=True)  # fmt: skip
                rec.send_columns("world/desired_path_trace", indexes=times,
                                 columns=rr.LineStrips3D.columns(strips=segments))  # fmt: skip
                self._last_path = path[-1]
            else:
                rec.log("world/desired_path",
                        rr.LineStrips3D([path], radii=0.08, colors=[rgba_u8(PATH_COLOR)]),
                        static=True)  # fmt: skip
        for i, geom in enumerate(self.geoms):
            fin = fin_of(geom)
            if fin is None:
                continue
            angle = data.get(FIN_CHANNELS[fin], np.zeros(n))
            rec.send_columns(self._geom_entity(i, geom), indexes=times,
                             columns=fin_transform_columns(fin, geom, angle))  # fmt: skip
        if self.ocean or _has(names, WATER):
            self._log_ocean_rows(data)
        self.rows_logged += n
        self._send_blueprint(data)

    def _log_ocean_rows(self, data: dict[str, np.ndarray]) -> None:
        """The moving sea surface around the vehicle and the current arrow, every
        ``1 / surface_rate_hz`` of sim time."""
        if not _has(set(data), POSITION):
            return
        rec, ocean = self.rec, self.ocean
        period = 1.0 / float(ocean.get("surface_rate_hz", 2.0))
        half = float(ocean.get("surface_half_size_m", 40.0))
        cells = int(ocean.get("surface_cells", 24))
        waves = ocean.get("waves")
        for i, t in enumerate(data[TIME]):
            if self._last_surface_t is not None and t < self._last_surface_t + period - 1e-9:
                continue
            self._last_surface_t = float(t)
            rec.set_time(TIMELINE, duration=sim_time_ns(t))
            n, e, d = (float(data[c][i]) for c in POSITION)
            if waves is not None:
                rec.log("world/sea_surface", sea_surface_mesh(waves, n, e, t, half, cells))
            if _has(set(data), WATER):
                water = np.array([float(data[c][i]) for c in WATER])
                rec.log("world/current", current_arrow((n, e, d), water))
        rec.reset_time()

    # ------------------------------------------------------------------ live rows
    def log_row(self, t_s: float, values: Mapping[str, float]) -> bool:
        """Log one row of a running simulation, at most ``rate_hz`` rows per sim second.

        Parameters
        ----------
        t_s : float
            Simulation time [s].
        values : Mapping[str, float]
            Channel name -> value (the same names as a record's channels, without t_s).

        Returns
        -------
        bool
            Whether this row was logged (False: decimated, or the sink is disabled).
        """
        if not self.enabled:
            return False
        t_s = float(t_s)
        if self._last_t is not None and self.rate_hz is not None:
            if t_s < self._last_t + 1.0 / self.rate_hz - 1e-9:
                return False
        self._last_t = t_s
        self._pending.append((t_s, dict(values)))  # a copy: callers may reuse their dict
        if time.monotonic() - self._last_send >= self.live_batch_s:
            self._send_pending()
        return True

    def _send_pending(self) -> None:
        """Send the buffered live rows as one batch of columns."""
        self._last_send = time.monotonic()
        if not self._pending or not self.enabled:
            self._pending.clear()
            return
        rows, self._pending = self._pending, []
        names = list(dict.fromkeys(k for _, row in rows for k in row if k != TIME))
        data = {TIME: np.array([t for t, _ in rows])}
        for name in names:
            data[name] = np.array([float(row.get(name, np.nan)) for _, row in rows])
        self._log_columns(data, live=True)

    # ------------------------------------------------------------------ closing
    def flush(self, timeout_s: float = 10.0) -> None:
        """Push buffered data to the sink; a failing viewer gives the one warning."""
        if not self.enabled:
            return
        self._send_pending()
        try:
            self.rec.flush(timeout_sec=timeout_s)
        except RuntimeError as exc:  # gRPC sink gave up: the viewer went away
            self._unavailable(f"flush failed: {exc}")

    def close(self, *, stop_server: bool = True) -> None:
        """Flush and disconnect; stop a server/viewer this sink started if ``stop_server``
        (a spawned native viewer is left running for the user)."""
        self.flush()
        if self.enabled or self.mode != "save":
            try:
                self.rec.disconnect()
            except RuntimeError as exc:
                self._unavailable(f"disconnect failed: {exc}")
        self.enabled = False
        if self.server is not None and stop_server and self.mode == "serve":
            self.server.stop()

    def wait_for_viewer_exit(self) -> None:
        """Block until the served/spawned viewer process exits (e.g. the user's Ctrl-C)."""
        if self.server is not None:
            self.server.process.wait()

    def __enter__(self) -> RerunSink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def save_recording(
    channels,
    path: str | Path,
    *,
    geoms: Sequence[Mapping] | None = None,
    name: str | None = None,
    ocean: Mapping | None = None,
) -> Path:
    """Write a finished run as a rerun recording (``.rrd``, in columns, every row).

    Parameters
    ----------
    channels : RunRecord or Mapping[str, array_like]
        See :meth:`RerunSink.log_record`.
    path : path
        The ``.rrd`` file.
    geoms : sequence of mapping, optional
        The hull's visual geometry (``auvsim.physics.visual_geometry.body_geoms``).
    name : str, optional
        Recording id (e.g. the scenario name).
    ocean : mapping, optional
        Waves and seafloor to draw (see the module docstring).
    """
    with RerunSink("save", path, geoms=geoms, recording_id=name, ocean=ocean) as sink:
        sink.log_record(channels)
    return Path(path)
