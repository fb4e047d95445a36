"""Configuration tracking of Cosserat-rod arms: controller, references (Section 3.1.2-3.1.3)."""

from softarm.control import references
from softarm.control.controller import TrackingController, TrackingResult, segment_of_nodes

__all__ = ["TrackingController", "TrackingResult", "references", "segment_of_nodes"]
