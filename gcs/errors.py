"""The exception tree of gcs.

Two roots: :class:`GcsError` is what the user acts on (bad input, a vehicle that says no), and
:class:`InternalError` is a fault inside gcs, which the user can only report. Every error that
gcs raises on purpose derives from :class:`GcsError` and carries the data needed to act on it;
its message is one line naming the file or vehicle and the problem. Every one has ``problem``
(what is wrong, without the file or vehicle), ``vehicle`` and ``path`` (None where they do not
apply), so a caller that re-words an error reads them instead of parsing ``str(e)``::

    GcsError                  the user's to act on: ``gcs: error: <file or vehicle>: <problem>``
    ├── InputError            bad input data: file, record/line, problem
    │   └── TrajectoryError   a track that breaks the trajectory invariants (``vehicle``: its name)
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

    InternalError             a fault inside gcs: ``stage``, ``vehicle``, ``problem``; message:
                              ``internal error in <stage> (<vehicle>): <problem> -- please report``
                              ``this``

The CLI prints ``gcs: error: <message>`` and exits 2 for a :class:`GcsError`, and prints
``gcs: <message>`` and exits 3 for an :class:`InternalError`. A command runs its steps in
:func:`faults_in` blocks (every :func:`gcs.core.stages.stage` is one): what goes wrong inside
one that is not a deliberate :class:`GcsError` (an exception of gcs's own code, or a trajectory
gcs built that breaks the invariants) becomes an :class:`InternalError` naming the step.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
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
    vehicle : str, optional
        The vehicle the data belongs to.
    """

    def __init__(
        self, problem: str, *, path: str | PathLike | None = None, where: str | None = None,
        vehicle: str | None = None,
    ):
        self.path = None if path is None else str(path)
        self.where = where
        self.vehicle = vehicle
        parts = [p for p in (vehicle, self.path, where) if p]
        super().__init__(problem, f"{': '.join(parts)}: {problem}" if parts else None)


class TrajectoryError(InputError):
    """A trajectory that is not finite, not time-ordered, or not shaped right; ``vehicle`` is
    the trajectory's name where it has one."""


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


class InternalError(Exception):
    """A fault inside gcs (not a :class:`GcsError`: nothing the user gave is wrong).

    Parameters
    ----------
    stage : str
        The step of the command it happened in: ``read``, ``revise``, ``plan``, ``verify``,
        ``export``, or the command's name.
    problem : str
        What went wrong, one line.
    vehicle : str, optional
        The vehicle it happened with, where known.
    """

    def __init__(self, stage: str, problem: str, vehicle: str | None = None):
        self.stage = stage
        self.problem = problem
        self.vehicle = vehicle
        where = stage if vehicle is None else f"{stage} ({vehicle})"
        super().__init__(f"internal error in {where}: {problem} -- please report this")


@contextmanager
def faults_in(name: str, vehicle: str | None = None, *, reads_input: bool = False
              ) -> Iterator[None]:
    """Run one step of a command; a fault inside it leaves as an :class:`InternalError`.

    A deliberate :class:`GcsError` (bad input found, planning refused) and an ``OSError`` (a
    file that cannot be read or written) pass unchanged, and so does a :class:`TrajectoryError`
    where the step ``reads_input`` (a recording that breaks the invariants is bad input). Any
    other exception is gcs's own fault, and so is a :class:`TrajectoryError` after reading: the
    step built that trajectory from valid ones.

    Parameters
    ----------
    name : str
        The step, for the message (``read``, ``revise``, ``plan``, ``verify``, ``export``).
    vehicle : str, optional
        The vehicle the step works on; else the failing trajectory's name, where it has one.
    reads_input : bool
        The step reads the user's files.
    """
    try:
        yield
    except InternalError:
        raise
    except TrajectoryError as e:
        if reads_input:
            raise
        raise InternalError(name, e.problem, vehicle or e.vehicle) from e
    except (GcsError, OSError):
        raise
    except Exception as e:
        raise InternalError(name, f"{type(e).__name__}: {e}", vehicle) from e
