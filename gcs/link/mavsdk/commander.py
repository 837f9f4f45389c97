"""What every MAVSDK facet of one vehicle shares: :class:`Commander` sends its commands.

Every command goes through :func:`~gcs.link.retry.retry` (after a heartbeat check), and the
quickest answer seen gives the link's one-way latency estimate.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Awaitable, Callable, Iterable
from typing import Any

from gcs.autopilot import MAV_RESULT
from gcs.errors import CommandRejected
from gcs.link.facets import Telemetry
from gcs.link.interface import note_event, require_alive
from gcs.link.retry import TRANSIENT_RESULTS, retry


def now_s() -> float:
    """The running loop's clock, s."""
    return asyncio.get_running_loop().time()


class Commander:
    """Sends one vehicle's commands: retries, deadlines, latency, events.

    Parameters
    ----------
    name : str
        The vehicle's name in messages.
    system_id : int
    telemetry : Telemetry
        Its state (heartbeat, latency estimate, events).
    direct : mavsdk.asyncio.plugins.mavlink_direct.MavlinkDirectAsync
        For commands MAVSDK has no call for (:meth:`command_long`).
    command_timeout_s : float
        Deadline of one command attempt, wall seconds.
    """

    def __init__(self, name: str, system_id: int, telemetry: Telemetry, direct, *,
                 command_timeout_s: float = 5.0):
        self.name = name
        self.system_id = system_id
        self.telemetry = telemetry
        self.direct = direct
        self.command_timeout_s = command_timeout_s

    def event(self, text: str) -> None:
        note_event(self.telemetry, self.name, text)

    async def __call__(self, what: str, call: Callable[[], Awaitable[Any]], *, attempts: int = 3,
                       transient: Iterable[str] = TRANSIENT_RESULTS,
                       timeout_s: float | None = None, delay_s: float = 0.5) -> Any:
        """``call()`` through :func:`retry` as command ``what``; its result."""
        require_alive(self.telemetry, self.name, what)
        t0 = now_s()
        out = await retry(call, vehicle=self.name, what=what, attempts=attempts,
                          timeout_s=timeout_s or self.command_timeout_s, transient=transient,
                          delay_s=delay_s)
        # Half the quickest answered command is the link's one-way latency, at most (retries and
        # the autopilot's own handling only make a round trip longer).
        state = self.telemetry.state
        half_rtt_s = (now_s() - t0) / 2.0
        if state.latency_s <= 0.0 or half_rtt_s < state.latency_s:
            state.latency_s = half_rtt_s
        return out

    async def command_long(self, command: int, *params: float, what: str) -> None:
        """Send a COMMAND_LONG through MAVSDK's MavlinkDirect and require ACCEPTED."""
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        fields: dict[str, float] = {"target_system": self.system_id, "target_component": 1,
                                    "command": command, "confirmation": 0}
        for k in range(7):
            fields[f"param{k + 1}"] = float(params[k]) if k < len(params) else 0.0
        msg = MavlinkMessage(message_name="COMMAND_LONG", system_id=0, component_id=0,
                             target_system_id=self.system_id, target_component_id=1,
                             fields_json=json.dumps(fields))

        async def once():
            ack = await self.direct.send_command(msg)
            result = int(json.loads(ack.fields_json or "{}").get("result", -1))
            if result != MAV_RESULT.ACCEPTED:
                try:
                    name = MAV_RESULT(result).name
                except ValueError:
                    name = str(result)
                raise CommandRejected(self.name, f"{what} refused", name)

        await self(what, once, attempts=2)
