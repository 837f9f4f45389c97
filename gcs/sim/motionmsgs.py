"""MAVLink encoders of the simulated airframe's motion: attitude, IMU, odometry, ground truth.

:class:`BodyMessages` builds the messages that need only the vehicle's body
(:class:`~gcs.sim.vehicle.VehicleBody`): its attitude from the airframe's acceleration, what an
accelerometer reads, the estimator's odometry and the true state. Stamped on the vehicle's own
clock (:func:`time_usec`, :func:`time_boot_ms`). Pure.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.sim.model import GRAVITY_M_S2
from gcs.sim.vehicle import VehicleBody


def time_usec(vehicle: VehicleBody) -> int:
    """Simulated microseconds since boot."""
    return int(vehicle.t_s * 1e6)


def time_boot_ms(vehicle: VehicleBody) -> int:
    """Simulated milliseconds since boot, wrapped to 32 bits."""
    return int(vehicle.t_s * 1000.0) & 0xFFFFFFFF


class BodyMessages:
    """Encoders of one vehicle's motion (``mav``: its link's pymavlink encoder)."""

    def __init__(self, vehicle: VehicleBody, mav):
        self.vehicle = vehicle
        self.mav = mav

    def attitude(self):
        roll, pitch, yaw = self.vehicle.body.attitude_rad()
        yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
        return self.mav.attitude_encode(time_boot_ms(self.vehicle), roll, pitch, yaw, 0.0, 0.0, 0.0)

    def quaternion(self) -> list[float]:
        roll, pitch, yaw = self.vehicle.body.attitude_rad()
        cr, sr = math.cos(roll / 2), math.sin(roll / 2)
        cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
        cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
        return [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]

    def accel_frd_m_s2(self) -> tuple[float, float, float]:
        """Specific force in the body frame (what an accelerometer reads), m/s^2."""
        roll, pitch, _ = self.vehicle.body.attitude_rad()
        g = GRAVITY_M_S2
        if self.vehicle.body.landed:
            return 0.0, 0.0, -g
        return g * math.sin(pitch), -g * math.sin(roll) * math.cos(pitch), -g * math.cos(
            roll) * math.cos(pitch)

    def attitude_quaternion(self):
        q = self.quaternion()
        return self.mav.attitude_quaternion_encode(time_boot_ms(self.vehicle), *q, 0.0, 0.0, 0.0)

    def highres_imu(self):
        ax, ay, az = self.accel_frd_m_s2()
        return self.mav.highres_imu_encode(time_usec(self.vehicle), ax, ay, az, 0.0, 0.0, 0.0,
                                           0.2, 0.0, 0.4, 950.0, 0.0, 0.0, 25.0, 0x1FFF)

    def scaled_imu(self):
        ax, ay, az = (int(v / GRAVITY_M_S2 * 1000) for v in self.accel_frd_m_s2())
        return self.mav.scaled_imu_encode(time_boot_ms(self.vehicle), ax, ay, az, 0, 0, 0, 200, 0,
                                          400)

    def raw_imu(self):
        ax, ay, az = (int(v / GRAVITY_M_S2 * 1000) for v in self.accel_frd_m_s2())
        return self.mav.raw_imu_encode(time_usec(self.vehicle), ax, ay, az, 0, 0, 0, 200, 0, 400)

    def odometry(self):
        p = self.vehicle.body.reported_enu_m()
        v = self.vehicle.body.vel_enu_m_s
        nan21 = [math.nan] * 21
        return self.mav.odometry_encode(
            time_usec(self.vehicle), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
            p[1], p[0], -p[2], self.quaternion(), v[1], v[0], -v[2], 0.0, 0.0, 0.0,
            nan21, nan21,
        )  # fmt: skip

    def ground_truth(self):
        """HIL_STATE_QUATERNION with the *true* state, as PX4 SITL's ground-truth stream."""
        lat, lon, alt = self.vehicle.geodetic(self.vehicle.body.pos_enu_m)
        v = self.vehicle.body.vel_enu_m_s
        ax, ay, az = (int(a / GRAVITY_M_S2 * 1000) for a in self.accel_frd_m_s2())
        return self.mav.hil_state_quaternion_encode(
            time_usec(self.vehicle), self.quaternion(), 0.0, 0.0, 0.0,
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            int(v[1] * 100), int(v[0] * 100), int(-v[2] * 100),
            int(np.linalg.norm(self.vehicle.body.air_vel_enu_m_s) * 100),
            int(np.linalg.norm(self.vehicle.body.air_vel_enu_m_s) * 100), ax, ay, az,
        )  # fmt: skip

