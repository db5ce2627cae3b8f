"""The ground-station vehicle's energy and failsafes: the battery's state of charge, the
geofence, the ground-station link and the navigation, each raised once per event with a
STATUSTEXT and an action (:data:`~auvsim.runs.vehicle_params.FAILSAFE_MODES`).

Navigation is lost when the instruments the world's ``[faults]`` names (a ``dvl`` or
``usbl`` table: the vehicle carries that instrument) have not aided it for
``FS_NAV_TIMEOUT`` s of simulated time: no bottom lock of the DVL, no USBL fix
(:meth:`auvsim.runs.world.World.navigation_age_s`); at the surface (GPS) it never is. The
action is ``FS_NAV_ACTION`` (default 2: SURFACE, where GPS is); the failsafe clears when
aiding comes back (or the vehicle is at the surface).

:class:`Failsafes` is mixed into :class:`auvsim.runs.gcs_vehicle.SimulatedVehicle`; it uses
the vehicle's ``params``, ``state``, ``armed``, ``consumed_wh``, ``power_w``,
``link_silence_s``, ``world``, ``events``, ``_outbox``, ``_alarms``, ``depth_setpoint_m``
and its ``_end_task``, ``_set_mode``.
"""

from __future__ import annotations

import math

from auvsim.runs.vehicle_params import FAILSAFE_MODES
from telemetry.gcs import identity as ident

#: At or above this depth [m] the vehicle's GPS antenna is out of the water: navigation
#: is aided whatever the DVL and USBL do (the bridges' ``gps_max_depth_m``).
GPS_MAX_DEPTH_M = 0.3


class Failsafes:
    """Energy and failsafes of the vehicle (see the module docstring)."""

    @property
    def battery_remaining(self) -> float:
        """State of charge, 0..1."""
        return max(0.0, 1.0 - self.consumed_wh / self.params["BATT_CAPACITY_WH"])

    def battery(self) -> tuple[float, float, float, float, bool]:
        """``(remaining 0..1, power [W], consumed [Wh], capacity [Wh], low)``."""
        return (self.battery_remaining, self.power_w, self.consumed_wh,
                self.params["BATT_CAPACITY_WH"], "battery" in self._alarms)  # fmt: skip

    def fence_ok(self) -> bool | None:
        """None with no geofence enabled, else whether the vehicle is inside it."""
        if not self.params["FENCE_ENABLE"]:
            return None
        return "fence" not in self._alarms

    def _fence_breach(self) -> str | None:
        if not self.params["FENCE_ENABLE"]:
            return None
        north, east, down = self.state.position_ned_m.tolist()
        if down > self.params["FENCE_DEPTH_MAX"]:
            return f"depth {down:.1f} m > FENCE_DEPTH_MAX {self.params['FENCE_DEPTH_MAX']:g}"
        if math.hypot(north, east) > self.params["FENCE_RADIUS"]:
            return f"{math.hypot(north, east):.0f} m > FENCE_RADIUS {self.params['FENCE_RADIUS']:g}"
        return None

    def _failsafes(self) -> None:
        """Raise each failsafe once when its condition starts, clear it when it ends."""
        silence = self.link_silence_s()
        lost = silence is not None and silence > self.params["FS_GCS_TIMEOUT"]
        breach = self._fence_breach()
        low = 100.0 * self.battery_remaining <= self.params["BATT_LOW_PCT"]
        unaided = self.world.navigation_age_s()
        at_surface = float(self.state.position_ned_m[2]) <= GPS_MAX_DEPTH_M
        nav_lost = unaided is not None and unaided > self.params["FS_NAV_TIMEOUT"]
        nav_lost = nav_lost and not at_surface
        nav_text = f"nav lost {unaided or 0:.0f} s: no DVL lock/USBL fix"  # + action: <= 50
        for name, on, action, text in (
            ("battery", low, "FS_BATT_ACTION", f"battery low {100 * self.battery_remaining:.0f}%"),
            ("fence", breach is not None, "FENCE_ACTION", f"fence: {breach}"),
            ("link", lost, "FS_GCS_ACTION", f"ground station lost ({silence or 0:.0f} s)"),
            ("navigation", nav_lost, "FS_NAV_ACTION", nav_text),
        ):
            if on and name not in self._alarms:
                self._alarms.add(name)
                self._failsafe(name, int(self.params[action]), text)
            elif not on and name in self._alarms and name != "battery":
                self._alarms.discard(name)
                self._outbox.append(ident.notice(f"{name} failsafe cleared"))

    def _failsafe(self, name: str, action: int, text: str) -> None:
        mode = FAILSAFE_MODES.get(action)
        what = "no action" if mode is None else ident.MODE_NAMES[mode]
        if mode is not None and self.armed:
            self._end_task(f"{name} failsafe")
            self._set_mode(mode)
            if name == "fence" and mode == ident.MODE_HOLD:
                self.depth_setpoint_m = min(self.depth_setpoint_m, self.params["FENCE_DEPTH_MAX"])
        self._outbox.append(ident.alarm(f"{text}: {what}"))
        self.events.append({"t_s": self.state.time_s, "event": f"{name} failsafe",
                            "action": what})  # fmt: skip
