"""gcs: ground control for flying several drones together without collisions.

The pipeline reads left to right in the package layout::

    record/     stage 1: recorded flights in (CSV, .tlog, .bin, .ulg; live telemetry)
    revise/     stage 2: outlier removal, smoothing, 3D Douglas-Peucker (SED)
    deconflict/ stage 3: exact 4D conflict detection and avoidance planning
    export/     mission files (.plan, QGC WPL 110), planned trajectory CSV, reports
    fly/        the asyncio edge: fleet links, upload, synchronised start, live monitor
    sim/        built-in simulated vehicles speaking real MAVLink

``core/`` holds what every stage shares (the trajectory type, geodesy, atomic file writes) and,
like revise/, deconflict/ and the encoders in export/, imports neither asyncio nor MAVSDK.
"""

__version__ = "0.1.0"
