"""estimators: belief states for robocup_env robots.

Wrappers replace each robot's raw observation with a flat belief vector and offer
``wrapper.belief(agent) -> Belief``.
"""

from .belief import Belief, BeliefLayout, Estimate
from .centralized import CentralizedBelief
from .ekf import EKFBelief
from .mean_fusion import MeanFusionBelief
from .wrappers import BeliefWrapper, OracleBelief

__all__ = ["Belief", "BeliefLayout", "Estimate", "BeliefWrapper", "OracleBelief", "EKFBelief", "MeanFusionBelief",
           "CentralizedBelief"]
