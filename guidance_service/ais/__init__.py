"""AIS in: NMEA 0183 ``!AIVDM`` sentences -> decoded messages -> per-MMSI tracks (``ais-bridge``).

Pure core: :mod:`.decode` (sentences, checksums, multi-sentence assembly), :mod:`.interval`
(the report interval ITU-R M.1371 implies), :mod:`.merge` (static data merged with position
reports into :class:`~guidance_service.tracks.report.TrackReport`). Edges: :mod:`.sources`
(UDP, TCP, serial, file). Design notes: ``docs/ais.md``.
"""
