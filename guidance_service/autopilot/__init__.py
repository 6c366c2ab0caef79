"""The interface to the autopilot: its modes and the records exchanged with it."""
