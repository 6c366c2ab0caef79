"""Thrust allocation (thesis section 6.2) for a thruster layout (CSE1, the Otter): rectangular B,
pseudo-inverse and QP."""

from guidance_service.allocation.configuration import (
    TUNNEL_ANGLE_RAD,
    ThrusterConfiguration,
    build_configuration,
    tau_from_forces,
)
from guidance_service.allocation.qp import (
    QpAllocator,
    QpAllocatorParams,
    attainable_tau_facets,
    max_generalised_forces,
    polygon_constraints,
)
from guidance_service.allocation.rectangular import RectangularAllocator
from guidance_service.allocation.result import AllocationResult

__all__ = [
    "TUNNEL_ANGLE_RAD",
    "AllocationResult",
    "QpAllocator",
    "QpAllocatorParams",
    "RectangularAllocator",
    "ThrusterConfiguration",
    "attainable_tau_facets",
    "build_configuration",
    "max_generalised_forces",
    "polygon_constraints",
    "tau_from_forces",
]
