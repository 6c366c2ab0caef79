"""``sil-vessel``: the CSE1 software-in-the-loop vessel, an ArduPilot-Rover-like autopilot over MAVLink 2.

Pure core: :mod:`~sil_vessel.autopilot` (modes, arming, failsafe, setpoint validation),
:mod:`~sil_vessel.station_keeping` (the onboard DP controller), :mod:`~sil_vessel.mission`
(mission protocol server), :mod:`~sil_vessel.telemetry` (streams and message builders),
:mod:`~sil_vessel.core` (plant + allocator + all of the above, stepped in simulated time),
:mod:`~sil_vessel.traffic` (the scenario's obstacles as tracks). Edges:
:mod:`~sil_vessel.clock` (pacing), :mod:`~sil_vessel.config` and :mod:`~sil_vessel.main` (the CLI);
the pymavlink endpoints and signing are :mod:`guidance_service.mavlink.endpoint`, shared with
``guidance-service``. :mod:`sil_vessel.harness` runs the vessel, the daemon and the dashboard
together as processes (SIL tests, ``sil-demo``).
"""
