"""One definition of every shared default: separation, takeoff height, airborne test, limits.

Planning, export, flight, monitor and simulator import these instead of repeating numbers, so
changing a default changes it everywhere. :class:`Separation`, :class:`Margins` and
:class:`Kinematics` are frozen and validated; the planning stage's vehicle profile builds on
:class:`Kinematics`. A plan's separation and margins travel as these values from the command
line to the monitor (``separation.h_m``, ``margins.v_m``); ``report.json`` keeps them as
``separation_h_m`` / ``margin_h_m`` ... in its ``parameters``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TAKEOFF_ALT_M = 5.0
"""Default takeoff height above home, m."""

AIRBORNE_FRACTION = 0.9
"""A vehicle counts as airborne once it is in the air above this fraction of its takeoff height."""


def _positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{owner}.{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class Separation:
    """The protected cylinder around each vehicle: horizontal radius and vertical half-height.

    Two vehicles are separated while their horizontal distance is at least ``h_m`` *or* their
    vertical distance is at least ``v_m``.
    """

    h_m: float = 5.0
    v_m: float = 2.0

    def __post_init__(self) -> None:
        _positive("Separation", h_m=self.h_m, v_m=self.v_m)


DEFAULT_SEPARATION = Separation()


@dataclass(frozen=True, slots=True)
class Margins:
    """What a plan keeps clear beyond the protected cylinder, metres: ``h_m`` horizontally,
    ``v_m`` vertically (0 = none). A vehicle flies its plan while it stays within them of it."""

    h_m: float
    v_m: float

    def __post_init__(self) -> None:
        for name in ("h_m", "v_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Margins.{name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class Kinematics:
    """Speed and acceleration limits of a multicopter, SI units.

    Defaults are PX4's multicopter parameter defaults (``MPC_XY_VEL_MAX``, ``MPC_Z_VEL_MAX_UP``,
    ``MPC_Z_VEL_MAX_DN``, ``MPC_ACC_HOR``, ``MPC_ACC_UP_MAX``).
    """

    speed_h_m_s: float = 12.0
    climb_m_s: float = 3.0
    descent_m_s: float = 1.5
    accel_h_m_s2: float = 3.0
    accel_v_m_s2: float = 3.0

    def __post_init__(self) -> None:
        _positive("Kinematics", speed_h_m_s=self.speed_h_m_s, climb_m_s=self.climb_m_s,
                  descent_m_s=self.descent_m_s, accel_h_m_s2=self.accel_h_m_s2,
                  accel_v_m_s2=self.accel_v_m_s2)


DEFAULT_KINEMATICS = Kinematics()


def is_airborne(in_air: bool, rel_alt_m: float, takeoff_alt_m: float) -> bool:
    """The one airborne test: in the air and above :data:`AIRBORNE_FRACTION` of takeoff height."""
    return bool(in_air) and rel_alt_m >= AIRBORNE_FRACTION * takeoff_alt_m
