"""Known COLREGs failures of the COLREGs planners on the thesis scenarios, as the evaluator
(guidance_service.evaluation) judges the in-process runs: ``(scenario, method) -> {"target:check"}``
(docs/evaluation.md). The behaviour is fixed later; the tests that use this table make these
runs strict expected failures, so a fix shows up as an XPASS to remove here."""

KNOWN_COLREGS_FAILURES = {
    ("01_overtaking", "nf"): {"ts1:C7"},  # CPA 30 deg off the overtaken bow: cuts in
    ("01_overtaking", "sf"): {"ts1:C7"},  # ... 35 deg
    ("04_head_on", "nf"): {"ts2:C6a_course", "run:C8b"},  # stand-on's starboard turn 33 deg at 2.5 m
    ("06_crossing", "sf"): {"ts2:C6a_course", "ts2:C6a_speed", "run:C8b"},  # stand-on acts early
    ("08_complex", "sf"): {"ts1:C1b"},  # collision course within 7.5 s (300 s full scale)
}
