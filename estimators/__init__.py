"""estimators: belief states for robocup_env robots.

Wrappers replace each robot's raw observation with a flat belief vector and offer
``wrapper.belief(agent) -> Belief``.
"""

from .belief import Belief, BeliefLayout, Estimate
from .ekf import EKFBelief
from .fusion import associate, chi2_gate, covariance_intersection, information_fusion, merge_track_sets, nis, random_walk_position
from .mean_fusion import MeanFusionBelief
from .trust import (
    EVIDENCE_KINDS,
    ChiSquareTrust,
    Mass,
    TrustAssessor,
    TrustParams,
    combine,
    combine_all,
    discount,
    evidence_from_jump,
    evidence_from_localisation,
    evidence_from_nis,
    pignistic,
)
from .wrappers import BeliefWrapper, OracleBelief

__all__ = ["Belief", "BeliefLayout", "Estimate", "BeliefWrapper", "OracleBelief", "EKFBelief", "MeanFusionBelief"]
# team fusion rules and trust assessment (estimators/fusion.py, estimators/trust.py)
__all__ += ["information_fusion", "covariance_intersection", "nis", "chi2_gate", "random_walk_position", "associate",
            "merge_track_sets", "Mass", "combine", "combine_all", "discount", "pignistic", "evidence_from_nis",
            "evidence_from_localisation", "evidence_from_jump", "TrustParams", "EVIDENCE_KINDS", "TrustAssessor",
            "ChiSquareTrust"]
