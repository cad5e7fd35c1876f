"""ROS-free core of sail_perception: ranges and apparent wind to the paper's state vector.

See ``nearness_fourier`` for the conventions (ray angles, nearness scale, normalisation,
weights, float32) and ``kernels`` for the hot path.
"""

from sail_perception.core.nearness_fourier import (
    BELOW_RANGE_MIN,
    BOUNDARY_BLOCK,
    NAN_RANGE,
    NEGATIVE_RANGE,
    TARGET_BLOCK,
    WIND_BLOCK,
    WRONG_RAY_COUNT,
    NearnessFourier,
    PerceptionConfig,
    Reconstruction,
    config_problems,
    max_harmonics,
    scan_fault,
)

__all__ = [
    "BELOW_RANGE_MIN",
    "BOUNDARY_BLOCK",
    "NAN_RANGE",
    "NEGATIVE_RANGE",
    "TARGET_BLOCK",
    "WIND_BLOCK",
    "WRONG_RAY_COUNT",
    "NearnessFourier",
    "PerceptionConfig",
    "Reconstruction",
    "config_problems",
    "max_harmonics",
    "scan_fault",
]
