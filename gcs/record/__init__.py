"""Stage 1: recorded flights in.

``read_track(path)`` opens a recorded flight from a track CSV, a MAVLink ``.tlog``, an ArduPilot
DataFlash ``.bin`` or a PX4 ``.ulg`` (see :mod:`gcs.record.files`); :mod:`gcs.record.synthetic`
makes flights with a known truth for tests and benchmarks. Recording live telemetry is on
the flying side, :mod:`gcs.fly.recorder`.
"""

from gcs.record.files import Recording, read_recording, read_track

__all__ = ["Recording", "read_recording", "read_track"]
