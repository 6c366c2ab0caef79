"""The Zenoh bus: session (:mod:`.session`), key layout (:mod:`.keys`), the telemetry publisher
(:mod:`.publishers`) and the track subscriber (:mod:`.subscribers`).

Importing this package does not import ``zenoh``; :mod:`guidance_service.bus.session` imports it
when a session is configured or opened.
"""
