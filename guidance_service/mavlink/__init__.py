"""The MAVLink 2 edge (pymavlink): endpoints and signing (:mod:`.endpoint`), and the daemon's link
to its autopilot (:mod:`.vessel_link`, built from :mod:`.clock`, :mod:`.pose`, :mod:`.mission`,
:mod:`.tlog` and :mod:`.commands`). Records exchanged with the daemon are
:mod:`guidance_service.autopilot.records`; this package never imports the daemon.
"""
