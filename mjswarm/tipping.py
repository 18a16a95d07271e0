"""Tipped robots: a robot whose body stays tilted past its tip angle for longer than a moment.

The tip angle is the robot model's static tip-over angle (``mjswarm.robot_limits``, ~60° for
the model shipped): tilted further, the centre of mass is outside the wheels and casters, so a
robot past it for ``TIP_HOLD`` s is on its side or upside down, not bouncing over a bump. A
tipped robot stays tipped until it has been back within the tip angle for ``TIP_HOLD`` s.

Its tilt sensor reports the state (``Perception.tipped``, through ``SensorHealth.tipped``): the
robot knows it cannot drive, and its task allocator stops bidding (a physical fault, §6.5.3.3).
"""

from __future__ import annotations

import math

import numpy as np

TIP_HOLD = 1.0  # s: how long a tilt past the tip angle lasts before the robot counts as tipped
_NONE = np.zeros(0, dtype=int)
_NONE.flags.writeable = False


class TipWatch:
    """Per-robot tilt watch over a run (times in s, angles in rad).

    ``update(t, up_z)`` after every control tick with the chassis up axes' z components (n,);
    ``tipped`` (n,) bool is the state now, ``first_tipped`` (n,) the time each robot was first
    tipped (the start of the tilt that lasted ``hold`` s; NaN: never), ``up_z`` the last
    reading."""

    def __init__(self, n: int, tip_angle: float, hold: float = TIP_HOLD) -> None:
        self.cos_tip = math.cos(tip_angle)
        self.hold = hold
        self.tipped = np.zeros(n, dtype=bool)
        self.first_tipped = np.full(n, np.nan)
        self.up_z = np.ones(n)
        self._since = np.full(n, np.nan)  # when the tilt state last changed to differ from tipped
        self._watching = False  # a robot is tipped or its tilt state is changing

    def update(self, t: float, up_z: np.ndarray) -> np.ndarray:
        """Advance to time ``t`` s; returns the robots (ids) that became tipped now."""
        self.up_z = np.asarray(up_z, dtype=float)
        tilted = self.up_z < self.cos_tip
        if not self._watching and not tilted.any():
            return _NONE  # all upright, nothing pending: the common case, kept cheap
        changing = tilted != self.tipped
        self._since[~changing] = np.nan
        start = changing & np.isnan(self._since)
        self._since[start] = t
        flip = changing & (t - self._since >= self.hold - 1e-9)
        new = np.flatnonzero(flip & tilted)
        self.first_tipped[new] = np.where(
            np.isnan(self.first_tipped[new]), self._since[new], self.first_tipped[new]
        )
        self.tipped[flip] = tilted[flip]
        self._since[flip] = np.nan
        self._watching = bool(self.tipped.any() or (~np.isnan(self._since)).any())
        return new

    def ever(self) -> list[int]:
        """Ids of the robots that tipped at some time, in increasing order."""
        return np.flatnonzero(~np.isnan(self.first_tipped)).tolist()
