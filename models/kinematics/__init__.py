"""Kinematics from a camera (thesis ch. 2): structure identification and GP forward kinematics."""

from .forward import GPForwardKinematics
from .structure import KinematicStructure, identify_structure, score_all_triplets
from .triplets import TripletResidual

__all__ = ["GPForwardKinematics", "KinematicStructure", "TripletResidual", "identify_structure", "score_all_triplets"]
