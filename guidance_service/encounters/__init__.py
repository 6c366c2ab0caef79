"""Encounter assessment: CPA/TCPA, risk and the COLREGs situation of each obstacle (the post-run
judgement of a recorded run is :mod:`guidance_service.evaluation`)."""

from guidance_service.encounters.assessment import assess, assess_one
from guidance_service.encounters.cpa import cpa_tcpa
from guidance_service.encounters.params import EncounterParams
from guidance_service.encounters.types import Encounter, Role, Side, Situation

__all__ = [
    "Encounter",
    "EncounterParams",
    "Role",
    "Side",
    "Situation",
    "assess",
    "assess_one",
    "cpa_tcpa",
]
