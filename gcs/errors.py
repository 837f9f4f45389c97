"""The exception tree of gcs.

Every error that gcs raises on purpose derives from :class:`GcsError` and carries the data needed
to act on it; its message is one line naming the file or vehicle and the problem::

    GcsError
    ├── InputError            bad input data: file, record/line, problem
    │   └── TrajectoryError   a track that breaks the trajectory invariants
    ├── PlanError             planning could not run (not: "conflicts remain", which is a result)
    ├── ExportError           a mission cannot be encoded for the target format
    ├── VehicleError          something about one vehicle: ``vehicle`` names it
    │   ├── VehicleTimeout    no answer within the deadline (after retries)
    │   ├── CommandRejected   the vehicle answered "no" (``result`` holds the code)
    │   ├── UploadError       mission upload failed, or the read-back differs
    │   └── LinkLost          heartbeats stopped
    └── SimError              the built-in simulator could not start or run

The CLI prints ``gcs: error: <message>`` and exits 2 for any of them.
"""

from __future__ import annotations

from os import PathLike


class GcsError(Exception):
    """Base of all errors gcs raises on purpose."""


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
        self.problem = problem
        self.path = None if path is None else str(path)
        self.where = where
        parts = [p for p in (self.path, where) if p]
        super().__init__(f"{': '.join(parts)}: {problem}" if parts else problem)


class TrajectoryError(InputError):
    """A trajectory that is not finite, not time-ordered, or not shaped right."""


class PlanError(GcsError):
    """The planner could not run on its input (e.g. tracks with different origins)."""


class ExportError(GcsError):
    """A trajectory cannot be encoded as a mission for the requested format."""


class VehicleError(GcsError):
    """Something went wrong with one vehicle; ``vehicle`` names it."""

    def __init__(self, vehicle: str, problem: str):
        self.vehicle = vehicle
        self.problem = problem
        super().__init__(f"vehicle {vehicle}: {problem}")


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


class SimError(GcsError):
    """The built-in simulator could not start or keep running."""
