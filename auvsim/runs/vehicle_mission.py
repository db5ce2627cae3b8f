"""The ground-station vehicle's mission engine: the items of an uploaded mission flown in
order (:mod:`auvsim.runs.gcs_vehicle` explains the rules), legs turned into Serret-Frenet
paths through their points, loiters, RTL, reached items.

:class:`MissionFlying` is mixed into :class:`auvsim.runs.gcs_vehicle.SimulatedVehicle`; it
uses the vehicle's ``params``, ``mission`` (protocol), ``origin``, ``state``, ``armed``,
``custom_mode``, ``mission_state``, ``events``, ``_outbox``, setpoints and ``_run`` (the
mission being flown, None when none), and its ``_hold_here``, ``_change_speed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvsim.errors import ConfigError
from auvsim.runs.vehicle_params import M_LOITER, M_RTL, M_SPEED, M_WAYPOINT, SPEED_RANGE_M_S
from controllers.guidance import PathFollower
from controllers.paths import CirclePath, PathError
from controllers.waypoint_path import WaypointPath
from telemetry.gcs import commands as cmds
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import (
    POSITION_COMMANDS,
    MissionState,
    check_mission,
    flight_sequence,
    invalid_mission,
    item_reached,
    waypoint_ned_m,
)


@dataclass
class _Step:
    """One item as flown (a DO_JUMP unrolled gives several steps of one item)."""

    seq: int | None  # None: not a mission item (the RTL mode)
    command: int
    point_ned_m: np.ndarray | None = None  # position items and RTL
    radius_m: float = 0.0  # acceptance radius [m]
    value: float = 0.0  # DO_CHANGE_SPEED speed [m/s], NAV_LOITER_TIME time [s]
    loiter_radius_m: float = 0.0  # signed: negative = counter-clockwise


@dataclass
class _Leg:
    follower: PathFollower | None  # None: every point already within reach
    knots_m: dict  # step index -> path parameter of its point
    end: int  # index of the leg's last step


@dataclass
class _MissionRun:
    steps: list
    first: int
    last: int
    mode: int
    index: int = 0
    leg: _Leg | None = None
    loiter: PathFollower | None = None
    loiter_end_s: float = math.inf
    closest_m: dict | None = None


class MissionFlying:
    """The mission part of the vehicle (see the module docstring)."""

    def _check_mission(self, items):
        check = check_mission(
            items, self.origin, max_depth_m=self.params["DEPTH_MAX_M"],
            max_items=self.mission.max_items, speed_range_m_s=SPEED_RANGE_M_S,
        )  # fmt: skip
        points = [
            (i.seq, waypoint_ned_m(i, self.origin)) for i in items if i.command in POSITION_COMMANDS
        ]
        if check.accepted and self.params["FENCE_ENABLE"]:
            for seq, (north, east, down) in points:
                if (
                    down > self.params["FENCE_DEPTH_MAX"]
                    or math.hypot(north, east) > self.params["FENCE_RADIUS"]
                ):
                    return invalid_mission(f"item {seq}: outside the geofence (FENCE_*)")
        if check.accepted and len(points) > 1:
            try:  # the path through them must exist too (e.g. no vertical-only leg)
                WaypointPath([p for _, p in points])
            except PathError as exc:
                return invalid_mission(str(exc))
        return check

    def _mission_changed(self, items) -> None:
        if self._run is not None and self._run.mode == ident.MODE_MISSION:
            self._leave_mission("mission replaced" if items else "mission cleared")
        self.mission_state = MissionState.NOT_STARTED if items else MissionState.NO_MISSION

    def _set_current(self, seq: int) -> None:
        if self._run is not None and self._run.mode == ident.MODE_MISSION:
            self.start_mission(seq, 0)

    def _leave_mission(self, why: str) -> None:
        was_mission = self._run is not None and self._run.mode == ident.MODE_MISSION
        self._run = None
        if was_mission:
            self.mission_state = MissionState.PAUSED
            self._outbox.append(ident.notice(f"mission left: {why}"))
        self._hold_here()
        self.custom_mode = ident.MODE_HOLD

    def _step(self, seq: int) -> _Step:
        item = self.mission.items[seq]
        c = item.command
        p1, p2, p3, _ = item.params
        if c in POSITION_COMMANDS:
            point = np.array(waypoint_ned_m(item, self.origin))
            radius = p2 if c == M_WAYPOINT and p2 > 0 else self.params["WP_RADIUS_M"]
            loiter = p3 if p3 != 0 else self.params["LOITER_RAD_M"]
            return _Step(seq, c, point, radius, p1, loiter)
        if c == M_RTL:
            return _Step(seq, c, np.zeros(3), self.params["WP_RADIUS_M"])
        return _Step(seq, c, value=p2)

    def start_mission(self, first: int, last: int) -> cmds.Refusal | None:
        """Fly items ``first..last`` (``last`` 0: to the end) from here; None or a Refusal
        (no mission, items out of range, disarmed)."""
        items = self.mission.items
        if not items:
            return cmds.denied("no mission uploaded")
        last = len(items) - 1 if last == 0 else last
        if not 0 <= first <= last < len(items):
            return cmds.denied(f"items {first}..{last} not in 0..{len(items) - 1}")
        if not self.armed:
            return cmds.denied("disarmed: arm first")
        try:
            order = flight_sequence(items, first, last)
        except ValueError as exc:
            return cmds.denied(str(exc))
        self._run = _MissionRun([self._step(k) for k in order], first, last, ident.MODE_MISSION)
        self._run.closest_m = {}
        self.custom_mode = ident.MODE_MISSION
        self.mission_state = MissionState.ACTIVE
        self.mission.current_seq = first
        self.events.append({"t_s": self.state.time_s, "event": "mission start", "first": first,
                            "last": last})  # fmt: skip
        return None

    def fly_mission(self, items, what: str = "mission") -> None:
        """Accept ``items`` as if a ground station uploaded them and fly them from here, or
        raise :class:`~auvsim.errors.ConfigError` naming ``what`` and the reason."""
        check = self.mission.check(items)
        if not check.accepted:
            raise ConfigError(f"{what}: refused: {check.reason}")
        self.mission.set_items(tuple(items))
        refusal = self.start_mission(0, 0)
        if refusal is not None:
            raise ConfigError(f"{what}: {refusal.reason}")

    def _return_to_launch(self) -> cmds.Refusal | None:
        if not self.armed:
            return cmds.denied("disarmed: arm first")
        if self._run is not None and self._run.mode == ident.MODE_MISSION:
            self._leave_mission("RTL")
        rtl = _Step(None, M_RTL, np.zeros(3), self.params["WP_RADIUS_M"])
        self._run = _MissionRun([rtl], 0, 0, ident.MODE_RTL, closest_m={})
        self.custom_mode = ident.MODE_RTL
        self.events.append({"t_s": self.state.time_s, "event": "rtl start"})
        return None

    def _build_leg(self, start: int) -> _Leg:
        """The path from here through the points of steps ``start..`` up to the next loiter
        or RTL (inclusive)."""
        run = self._run
        here = self.state.position_ned_m.astype(float)
        points, knots_of, end = [here], {}, start
        for k in range(start, len(run.steps)):
            step = run.steps[k]
            end = k
            if step.point_ned_m is None:
                continue
            if np.linalg.norm(step.point_ned_m - points[-1]) >= 1.0:
                points.append(step.point_ned_m)
            knots_of[k] = len(points) - 1
            if step.command != M_WAYPOINT:
                break
        if len(points) < 2:
            return _Leg(None, {}, end)
        path = WaypointPath(np.array(points), start_heading_rad=float(self.state.yaw_rad))
        knots = {k: float(path.knots_m[n]) for k, n in knots_of.items()}
        return _Leg(PathFollower(path, self.params["GUID_XI_M"], 0.0), knots, end)

    def _reached(self, step: _Step, t_s: float, distance_m: float | None = None) -> None:
        run = self._run
        if step.seq is not None:
            self._outbox.append(item_reached(step.seq))
            event = {"t_s": t_s, "event": "reached", "seq": step.seq}
            if distance_m is not None:
                event["distance_m"] = float(distance_m)
            self.events.append(event)
        run.index += 1
        if run.index < len(run.steps) and run.steps[run.index].seq is not None:
            self.mission.current_seq = run.steps[run.index].seq

    def _finish_run(self, t_s: float):
        run = self._run
        self._run = None
        self.custom_mode = ident.MODE_HOLD
        if run.mode == ident.MODE_MISSION:
            seqs = sorted(k for k in run.closest_m if isinstance(k, int))
            self.mission_closest_m = [run.closest_m[k] for k in seqs]
            self.events.append({"t_s": t_s, "event": "mission complete",
                                "closest_m": self.mission_closest_m})  # fmt: skip
            self.mission_state = MissionState.COMPLETE
            self._outbox.append(ident.notice("mission complete"))
        else:
            self.events.append({"t_s": t_s, "event": "rtl complete"})
            self._outbox.append(ident.notice("returned to launch"))
        return self.yaw_setpoint_rad, self.depth_setpoint_m

    def _mission_guidance(self, t_s: float, u: float, v: float):
        run = self._run
        pos = self.state.position_ned_m
        for _ in range(len(run.steps) + 2):  # each pass completes a step or returns
            if run.index >= len(run.steps):
                return self._finish_run(t_s)
            step = run.steps[run.index]
            if step.point_ned_m is None:  # DO_CHANGE_SPEED, DO_JUMP: done when their turn comes
                if step.command == M_SPEED and step.value != -1.0:
                    self._change_speed(step.value)
                self._reached(step, t_s)
                continue
            if run.loiter is not None:
                if t_s >= run.loiter_end_s:
                    run.loiter, run.leg = None, None
                    self._reached(step, t_s)
                    continue
                g = run.loiter(t_s, pos, u, v)
                return g.psi_d_rad, g.z_d_m
            if run.leg is None or run.index > run.leg.end:
                try:
                    run.leg = self._build_leg(run.index)
                except PathError as exc:
                    self._outbox.append(ident.statustext(f"mission aborted: {exc}"))
                    self._leave_mission(str(exc))
                    return self.yaw_setpoint_rad, self.depth_setpoint_m
            leg = run.leg
            g = None if leg.follower is None else leg.follower(t_s, pos, u, v)
            distance = float(np.linalg.norm(step.point_ned_m - pos))
            key = step.seq if step.seq is not None else "rtl"
            run.closest_m[key] = min(run.closest_m.get(key, math.inf), distance)
            passed = g is not None and (
                g.s_r >= leg.knots_m.get(run.index, math.inf) or leg.follower.at_end
            )
            if g is None or distance <= step.radius_m or passed:
                self.yaw_setpoint_rad = float(self.state.yaw_rad if g is None else g.psi_r_rad)
                self.depth_setpoint_m = float(step.point_ned_m[2])
                if step.command == M_LOITER:
                    self._start_loiter(step, t_s)
                    continue
                self._reached(step, t_s, distance)
                if step.command == M_RTL:  # RTL ends the mission
                    run.index = len(run.steps)
                continue
            return g.psi_d_rad, g.z_d_m
        return self.yaw_setpoint_rad, self.depth_setpoint_m

    def _start_loiter(self, step: _Step, t_s: float) -> None:
        """Circle the loiter point at its depth, entering at the vehicle's bearing."""
        run = self._run
        radius = abs(step.loiter_radius_m)
        rate = (1.0 if step.loiter_radius_m > 0 else -1.0) / radius
        north, east, depth = step.point_ned_m
        pos = self.state.position_ned_m
        phase = math.atan2(pos[1] - east, pos[0] - north)
        circle = CirclePath(radius, depth, (north, east), rate, phase)
        run.loiter = PathFollower(circle, self.params["GUID_XI_M"], 0.0)
        run.loiter_end_s = t_s + step.value
        self.events.append({"t_s": t_s, "event": "loiter", "seq": step.seq,
                            "until_s": run.loiter_end_s})  # fmt: skip
