"""Recordings of the Zenoh traffic to MCAP (:mod:`.mcap_writer`) and their replay into the planners
(:mod:`.replay`). Design notes: ``docs/recording.md``."""
