"""estimators: belief states for robocup_env robots.

Wrappers replace each robot's raw observation with a flat belief vector and offer
``wrapper.belief(agent) -> Belief``.
"""

from .belief import Belief, BeliefLayout, Estimate
from .wrappers import BeliefWrapper, OracleBelief

__all__ = ["Belief", "BeliefLayout", "Estimate", "BeliefWrapper", "OracleBelief"]
