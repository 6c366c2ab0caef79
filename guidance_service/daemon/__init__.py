"""``guidance-service``: the long-running guidance daemon (``docs/daemon.md``).

The daemon runs the same core as ``guidance-sim`` (stepwise guidance of
:mod:`guidance_service.guidance.stepwise`, the backstepping controller of
:mod:`guidance_service.control.backstepping`), fed by real links instead of an in-process world:

* :mod:`~guidance_service.daemon.config`: the one TOML file, typed and validated;
* :mod:`~guidance_service.mavlink.vessel_link`: the MAVLink 2 edge to the autopilot;
* :mod:`~guidance_service.daemon.loop`: the planning/control loop (pure core, clock injected);
* :mod:`~guidance_service.daemon.phases`, :mod:`~guidance_service.daemon.loop_state`: the loop's
  phase transition table, its state records and output;
* :mod:`~guidance_service.daemon.mission_store`: resume after a restart;
* :mod:`~guidance_service.daemon.main`: the command line, signals, logs.
"""
