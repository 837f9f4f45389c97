"""The one retry loop of gcs (every vehicle command goes through :func:`retry`), and the one
fan-out over a fleet (:func:`each`).

Each attempt runs under ``asyncio.timeout``; answers that mean "not now, ask again" (busy,
denied while a mode switch settles, no answer, and for some commands FAILED /
TEMPORARILY_REJECTED while pre-arm checks settle) are retried a bounded number of times; then
:class:`~gcs.errors.VehicleTimeout` or :class:`~gcs.errors.CommandRejected` names the vehicle.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable, Iterable, Sequence
from typing import Any

from gcs.errors import CommandRejected, VehicleError, VehicleTimeout

log = logging.getLogger(__name__)

#: MAVSDK result names that mean "not now, ask again" rather than "no".
TRANSIENT_RESULTS = frozenset(
    {"BUSY", "TIMEOUT", "COMMAND_DENIED", "DENIED", "CONNECTION_ERROR", "NO_SYSTEM", "UNKNOWN"}
)
#: Also transient while a vehicle is getting ready (estimator, GPS, pre-arm checks settling).
SETTLING_RESULTS = TRANSIENT_RESULTS | {"FAILED", "TEMPORARILY_REJECTED",
                                        "COMMAND_DENIED_NOT_LANDED"}


def result_name(exc: BaseException) -> str | None:
    """The MAVSDK result name an exception carries (``.result``), or None."""
    r = getattr(exc, "result", None)
    return None if r is None else getattr(r, "name", str(r))


async def retry(
    call: Callable[[], Awaitable[Any]],
    *,
    vehicle: str,
    what: str,
    attempts: int = 3,
    timeout_s: float = 5.0,
    delay_s: float = 0.5,
    transient: Iterable[str] = TRANSIENT_RESULTS,
) -> Any:
    """Run ``call()`` until it succeeds, at most ``attempts`` times.

    Parameters
    ----------
    call : callable returning an awaitable
        One attempt, e.g. ``lambda: action.arm()``.
    vehicle, what : str
        Names for the error message ("vehicle a: arm ...").
    attempts : int
        Attempts in all (>= 1).
    timeout_s : float
        Deadline of each attempt, loop seconds.
    delay_s : float
        Pause between attempts, loop seconds.
    transient : iterable of str
        Result names (MAVSDK ``<Plugin>Result`` or :class:`CommandRejected` ``.result``) worth
        retrying; any other error result fails at once with :class:`CommandRejected`.

    Raises
    ------
    VehicleTimeout
        No attempt answered within ``timeout_s``.
    CommandRejected
        The vehicle refused (last result code attached).
    LinkLost
        Raised by ``call`` itself (not retried here: the fleet decides).
    """
    transient = frozenset(transient)
    last: BaseException | None = None
    attempts = max(1, attempts)
    for attempt in range(1, attempts + 1):
        try:
            async with asyncio.timeout(timeout_s):
                return await call()
        except TimeoutError as e:
            last = e
            log.info("vehicle %s: %s: no answer in %.1f s (attempt %d)", vehicle, what,
                     timeout_s, attempt)
        except CommandRejected as e:
            name = None if e.result is None else str(getattr(e.result, "name", e.result))
            if name not in transient:
                raise
            last = e
            log.info("vehicle %s: %s: %s (attempt %d)", vehicle, what, name, attempt)
        except VehicleError:
            raise
        except Exception as e:  # a MAVSDK <Plugin>Error carrying .result
            name = result_name(e)
            if name is None:
                raise
            last = e
            if name not in transient:
                raise CommandRejected(vehicle, f"{what} refused", name) from e
            log.info("vehicle %s: %s: %s (attempt %d)", vehicle, what, name, attempt)
        if attempt < attempts:
            await asyncio.sleep(delay_s)
    if isinstance(last, TimeoutError):
        raise VehicleTimeout(vehicle, f"{what}: no answer after {attempts} attempts") from last
    code: object = last.result if isinstance(last, CommandRejected) else result_name(last)  # type: ignore[arg-type]
    raise CommandRejected(
        vehicle, f"{what} still refused after {attempts} attempts", code) from last


async def each(links: Sequence[Any], fn: Callable[[Any], Awaitable], *, limit: int = 16,
               error: type[VehicleError] = VehicleError, what: str = "vehicles") -> list:
    """Run ``fn(link)`` for every link concurrently (at most ``limit`` at once); results in
    link order. On failure raise one error naming the vehicle.

    Every vehicle is tried; exceptions are not grouped: one failure is raised as it is, several
    as one ``error`` naming each vehicle (the first one's reason in the message).
    """
    sem = asyncio.Semaphore(max(1, limit))
    errors: dict[int, BaseException] = {}
    results: dict[int, object] = {}

    async def one(k: int, link: Any) -> None:
        async with sem:
            try:
                results[k] = await fn(link)
            except Exception as e:  # collected, raised below as one error
                errors[k] = e

    async with asyncio.TaskGroup() as tg:
        for k, link in enumerate(links):
            tg.create_task(one(k, link))
    if errors:
        ks = sorted(errors)
        first = errors[ks[0]]
        if len(ks) == 1:
            raise first
        names = ", ".join(links[k].name for k in ks)
        raise error(names, f"{len(ks)} {what} failed; first: {first}") from first
    return [results[k] for k in range(len(links))]
