"""Flying: vehicle links, the fleet, mission upload, flying a plan together, live monitoring.

The I/O edge of gcs. :mod:`gcs.fly.separation` and :mod:`gcs.fly.conformance` hold the pure maths
the monitor runs; :mod:`gcs.link` talks to one vehicle (MAVSDK 4.x), :mod:`gcs.fly.fleet` keeps
many of them, :mod:`gcs.fly.upload` uploads missions and :mod:`gcs.fly.fly` runs a flight's
phases (:mod:`gcs.fly.preflight`, :mod:`gcs.fly.startup`, :mod:`gcs.fly.airborne`) over a
:class:`~gcs.fly.context.FlightContext`, with :mod:`gcs.fly.follow`, :mod:`gcs.fly.departure`,
:mod:`gcs.fly.actions`, :mod:`gcs.fly.gotostart` and :mod:`gcs.fly.conformance_loop`.
"""
