"""Known COLREGs failures of the COLREGs planners on the thesis scenarios, as the evaluator
(guidance_service.evaluation) judges the in-process runs: ``(scenario, method) -> {"target:check"}``
(docs/evaluation.md). The behaviour is fixed later; the tests that use this table make these
runs strict expected failures, so a fix shows up as an XPASS to remove here."""

KNOWN_COLREGS_FAILURES = {
    ("01_overtaking", "nf"): {"ts1:C7"},  # CPA 30 deg off the overtaken bow: cuts in
    ("01_overtaking", "sf"): {"ts1:C7"},  # ... 35 deg
    ("06_crossing", "sf"): {"ts2:C6a_course", "ts2:C6a_speed", "run:C8b"},  # stand-on acts early
    # the NF wanders west round ts5 and ts3 and arrives after the time limit (178.8 s vs 160 s); the
    # overtaking alteration for ts5 is 17 deg (the 35 deg rule skipped); on that detour ts4 becomes a
    # crossing stand-on encounter whose onset falls during the turns (C6a, C6c, so C8b)
    ("07_complex", "nf"): {"ts5:C2", "ts4:C6a_course", "ts4:C6a_speed", "ts4:C6c", "run:C8b", "run:C9"},
    ("08_complex", "sf"): {"ts1:C1b"},  # collision course within 7.5 s (300 s full scale)
}
