"""``guidance-dashboard``: a live web view of the Zenoh telemetry of every vessel and of all tracks.

* :mod:`guidance_service.dashboard.view_model` (pure): telemetry messages -> a JSON-able view
  model (per vessel and per track), staleness from an injected ``now``.
* :mod:`guidance_service.dashboard.server` (the edge): Zenoh subscriber, ticker and the CLI;
  :mod:`~guidance_service.dashboard.http_server` (HTTP), :mod:`~guidance_service.dashboard.sse`
  (Server-Sent Events), :mod:`~guidance_service.dashboard.figure` (the matplotlib picture).
* ``static/``: the page (``index.html``, ``app.js``, ``style.css``), no external resources.
"""
