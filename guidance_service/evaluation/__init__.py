"""COLREGs evaluation of recorded runs, the literature's way (checks C1-C9 per target and per
run, classified at each encounter's onset); pure functions and frozen dataclasses, no I/O."""

from guidance_service.evaluation.checks import CheckResult
from guidance_service.evaluation.evaluate import Evaluation, TargetResult, evaluate
from guidance_service.evaluation.params import FULL_SCALE, EvaluationParams, basin_scale
from guidance_service.evaluation.tracks import Mission, OwnTrajectory, TargetTrajectory

__all__ = [
    "FULL_SCALE",
    "CheckResult",
    "Evaluation",
    "EvaluationParams",
    "Mission",
    "OwnTrajectory",
    "TargetResult",
    "TargetTrajectory",
    "basin_scale",
    "evaluate",
]
