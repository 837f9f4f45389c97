"""Before a flight: does each vehicle really have the limits its plan was made for?

``gcs plan`` retimes every track with a vehicle profile (``PlannedVehicle.profile``, from
``report.json``'s ``vehicle_timing``) whose numbers stand for real autopilot parameters
(:attr:`gcs.autopilot.Autopilot.params`).
:func:`check_parameters` reads those parameters from every vehicle — the names of whichever
firmware generation it has (ArduCopter 4.7 renamed ``WPNAV_SPEED`` in cm/s to ``WP_SPD`` in
m/s) — and returns one warning per parameter that differs, naming vehicle, parameter, both
values and units. A vehicle whose parameters cannot be read is named once and not compared;
the check never stops a flight.
"""

from __future__ import annotations

import asyncio
from collections.abc import Sequence

from gcs.autopilot import autopilot_for
from gcs.core.profile import VehicleProfile
from gcs.link import VehicleLink
from gcs.link.retry import each

#: Seconds for reading one vehicle's profile parameters.
READ_TIMEOUT_S = 10.0


async def read_profile_params(link: VehicleLink) -> dict[str, float]:
    """The vehicle's values of the parameters behind a profile (its own names and units);
    empty when none can be read."""
    for names in link.autopilot.profile_name_sets():
        first = await link.param.read(names[0])
        if first is None:
            continue  # not this generation's names
        got = {names[0]: first}
        for name in names[1:]:
            value = await link.param.read(name)
            if value is not None:
                got[name] = value
        return got
    return {}


async def check_parameters(links: Sequence[VehicleLink],
                           profiles: Sequence[VehicleProfile | None]) -> list[str]:
    """One line per difference between a vehicle's parameters and its plan's profile."""

    async def one(link: VehicleLink, profile: VehicleProfile | None) -> list[str]:
        if profile is None:
            return []
        autopilot = link.autopilot
        if autopilot_for(profile.autopilot) != autopilot:
            return [f"{link.name}: planned with a {profile.autopilot} profile but the vehicle "
                    f"runs {autopilot.name}: its limits were not compared"]
        try:
            async with asyncio.timeout(READ_TIMEOUT_S):
                params = await read_profile_params(link)
        except TimeoutError:
            params = {}
        if not params:
            return [f"{link.name}: could not read its speed and acceleration parameters: "
                    "not compared with the plan's profile"]
        return [f"{link.name}: {line}" for line in autopilot.profile_differences(profile, params)]

    profile_of = {id(link): p for link, p in zip(links, profiles, strict=True)}
    found = await each(list(links), lambda link: one(link, profile_of[id(link)]))
    return [line for lines in found for line in lines]
