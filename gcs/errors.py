"""The exception tree of gcs.

Every error that gcs raises on purpose derives from :class:`GcsError` and carries the data needed
to act on it; its message is one line naming the file or vehicle and the problem. Every one has
``problem`` (what is wrong, without the file or vehicle), ``vehicle`` and ``path`` (None where
they do not apply), so a caller that re-words an error reads them instead of parsing ``str(e)``::

    GcsError
    ├── InputError            bad input data: file, record/line, problem
    │   └── TrajectoryError   a track that breaks the trajectory invariants
    ├── PlanError             planning could not run (not: "conflicts remain", which is a result)
    ├── ExportError           a mission cannot be encoded for the target format
    ├── VehicleError          something about one vehicle: ``vehicle`` names it
    │   ├── VehicleTimeout    no answer within the deadline (after retries)
    │   ├── CommandRejected   the vehicle answered "no" (``result`` holds the code)
    │   ├── UploadError       mission upload failed, or the read-back differs
    │   ├── LinkLost          heartbeats stopped
    │   └── GroundClash       before arming: two vehicles closer than H on the ground, or one on
    │                         another's pad (``vehicles`` names both)
    └── SimError              the built-in simulator could not start or run

The CLI prints ``gcs: error: <message>`` and exits 2 for any of them.
"""

from __future__ import annotations

from os import PathLike


class GcsError(Exception):
    """Base of all errors gcs raises on purpose.

    Parameters
    ----------
    problem : str
        What is wrong, one line.
    message : str, optional
        The whole line (``problem`` prefixed by the file or vehicle); default ``problem``.
    """

    #: The vehicle it is about (VehicleError and below), else None.
    vehicle: str | None = None
    #: The file it is about (InputError and below), else None.
    path: str | None = None

    def __init__(self, problem: str = "", message: str | None = None):
        self.problem = problem
        super().__init__(problem if message is None else message)


class InputError(GcsError, ValueError):
    """Input data that cannot be used.

    Parameters
    ----------
    problem : str
        What is wrong, e.g. ``"time goes backwards (12.3 s after 12.4 s)"``.
    path : str or PathLike, optional
        The file it came from.
    where : str, optional
        Where in the file: ``"line 17"``, ``"record 230"``, ``"column lat_deg"``.
    """

    def __init__(
        self, problem: str, *, path: str | PathLike | None = None, where: str | None = None
    ):
        self.path = None if path is None else str(path)
        self.where = where
        parts = [p for p in (self.path, where) if p]
        super().__init__(problem, f"{': '.join(parts)}: {problem}" if parts else None)


class TrajectoryError(InputError):
    """A trajectory that is not finite, not time-ordered, or not shaped right."""


class PlanError(GcsError):
    """The planner could not run on its input (e.g. tracks with different origins)."""


class ExportError(GcsError):
    """A trajectory cannot be encoded as a mission for the requested format."""


class VehicleError(GcsError):
    """Something went wrong with one vehicle; ``vehicle`` names it."""

    def __init__(self, vehicle: str, problem: str, message: str | None = None):
        self.vehicle = vehicle
        super().__init__(problem, f"vehicle {vehicle}: {problem}" if message is None else message)


class VehicleTimeout(VehicleError):
    """The vehicle gave no answer within the deadline, retries included."""


class CommandRejected(VehicleError):
    """The vehicle refused a command; ``result`` is the autopilot's result code or name."""

    def __init__(self, vehicle: str, problem: str, result: object = None):
        self.result = result
        super().__init__(vehicle, problem if result is None else f"{problem} ({result})")


class UploadError(VehicleError):
    """A mission upload failed, or the mission read back differs from the one sent."""


class LinkLost(VehicleError):
    """The vehicle's heartbeats stopped."""


class GroundClash(VehicleError):
    """Before arming: two vehicles stand closer than the plan's horizontal separation on the
    ground, or one stands on another vehicle's pad; ``vehicles`` names both and the message,
    which names them with the distance, is the problem itself."""

    def __init__(self, vehicles: tuple[str, str], problem: str):
        super().__init__(", ".join(vehicles), problem, problem)
        self.vehicles = vehicles


class SimError(GcsError):
    """The built-in simulator could not start or keep running."""
