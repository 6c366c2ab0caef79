"""The software-in-the-loop harness: runs ``sil-vessel``, ``guidance-service`` and ``guidance-dashboard``
as processes on loopback and judges the recorded run. Test and demo tooling, not product code.

:mod:`~sil_vessel.harness.procs` (console scripts, child processes, readiness lines, the dashboard),
:mod:`~sil_vessel.harness.recorder` (the monitor link that records the trajectory),
:mod:`~sil_vessel.harness.run` (one scenario run and its :class:`~sil_vessel.harness.run.SilRun`),
:mod:`~sil_vessel.harness.demo` (``sil-demo``, the README's main command),
:mod:`~sil_vessel.harness.hub` (a stand-alone Zenoh router process).
"""
