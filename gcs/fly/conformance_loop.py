"""The conformance loop of a flight: timing error per vehicle and, in mission mode, speed
correction.

At ``FlyOptions.conformance_hz`` :func:`conformance_loop` samples every airborne vehicle of a
:class:`~gcs.fly.fly.Flight`: its telemetry track, its 4D error (distance from the plan's
position at the plan's clock, while the plan is airborne) and its conformance
(:func:`gcs.fly.conformance.conformance`: timing error and cross-track distance, which the
monitor's intent reads). A vehicle flying its mission gets a speed command (checked by its
COMMAND_ACK; recorded only when ACCEPTED) when it is behind or ahead beyond the threshold of
``FlyOptions.speed_policy``, and the leg's planned speed back once it is on time again. Held
vehicles and vehicles past their plan's end are sampled but not timed.
"""

from __future__ import annotations

import asyncio
import logging
from typing import TYPE_CHECKING

import numpy as np

from gcs.errors import GcsError
from gcs.fly.conformance import conformance, speed_correction

if TYPE_CHECKING:
    from gcs.fly.fly import Flight

log = logging.getLogger(__name__)


async def conformance_loop(flight: Flight) -> None:
    """Run until cancelled (see the module docstring)."""
    f = flight
    n = len(f.links)
    correcting = [False] * n
    last_cmd: list[float | None] = [None] * n
    last_leg = [-1] * n
    busy: set[int] = set()
    opt = f.opt

    async def command(k: int, speed: float, t: float) -> None:
        busy.add(k)
        try:
            await f.links[k].set_speed(speed)  # raises unless ACCEPTED
            f.records[k].speed_commands.append((round(t, 2), round(speed, 2)))
        except GcsError as e:
            log.info("%s", e)
        finally:
            busy.discard(k)

    async with asyncio.TaskGroup() as tg:
        while True:
            await f.fleet.sleep(1.0 / opt.conformance_hz)
            t = f.clock_s()
            for k, link in enumerate(f.links):
                st = link.state
                rec = f.records[k]
                if not (st.has_position and st.in_air) or rec.finished:
                    continue
                p = f.position(k)
                rec.track.append((round(t, 3), *map(float, p)))
                if f.monitor is not None and k in f.monitor.held:
                    continue
                plan_t = f.plan_time_s(k)
                if plan_t > f.plans[k].end_s:
                    continue  # past the plan's end: landing, nothing left to time
                first_air = f.follower.first_air_s(k)
                if first_air <= plan_t:
                    rec.error_4d_m.append(round(float(np.linalg.norm(
                        p - f.plans[k].position_at(plan_t))), 3))
                c = conformance(f.plans[k], p, plan_t)
                rec.timing_error_s.append(
                    (round(t, 2), round(c.timing_error_s, 3), round(c.cross_track_m, 3)))
                if f.following[k] or not opt.correct_timing or k in busy:
                    continue
                if plan_t < first_air + 1.0:
                    # The plan's own climb over the pad: the mission waits it out (the
                    # takeoff already climbed); matching it would "correct" a hover.
                    continue
                want = speed_correction(c, opt.speed_policy, correcting=correcting[k])
                # The mission's own DO_CHANGE_SPEED at each new item resets the speed.
                leg_changed = st.mission_current != last_leg[k]
                last_leg[k] = st.mission_current
                if want is None:
                    if correcting[k]:
                        correcting[k] = False
                        last_cmd[k] = None
                        if c.planned_speed_m_s > 0.1:
                            tg.create_task(command(k, c.planned_speed_m_s, t))
                    continue
                prev = last_cmd[k]
                if prev is None or abs(want - prev) > 0.3 or leg_changed:
                    correcting[k] = True
                    last_cmd[k] = want
                    tg.create_task(command(k, want, t))
