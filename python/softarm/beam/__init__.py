"""Semi-discrete Euler-Bernoulli beam (Section 2.1.1) and its regulator plant (2.8).

``model`` holds (2.3)-(2.7), the boundary-condition variants of Errata E1 and the exact modal
solutions; ``regulator`` assembles (2.8) and simulates closed loops from (2.14).
"""

from softarm.beam.model import (
    BOUNDARY_CONDITIONS,
    BeamParams,
    exact_counterpart,
    exact_free_vibration,
    exact_frequencies,
    initial_condition_2_14,
    model_frequencies,
    state_space,
    stiffness_stencil,
)

__all__ = [
    "BOUNDARY_CONDITIONS",
    "BeamParams",
    "exact_counterpart",
    "exact_free_vibration",
    "exact_frequencies",
    "initial_condition_2_14",
    "model_frequencies",
    "state_space",
    "stiffness_stencil",
]
