"""estimators: belief states for robocup_env robots.

Wrappers replace each robot's raw observation with a flat belief vector and offer
``wrapper.belief(agent) -> Belief``. The pure fusion rules live in
:mod:`estimators.fusion`, the reliability assessment in :mod:`estimators.trust` and the
128-byte team message codec in :mod:`estimators.messages`.
"""

from .belief import ArrayBeliefs, Belief, BeliefArrays, BeliefLayout, Estimate
from .centralized import CentralizedBelief
from .ekf import EKFBelief
from .fused import FusedEKFBelief, FusionParams
from .mean_fusion import MeanFusionBelief
from .messages import (
    MAX_MESSAGE_BYTES,
    REJECTION_REASONS,
    MessageError,
    MessageReceiver,
    RobotReport,
    TeamMessage,
    decode_message,
    encode_message,
    message_size,
)
from .teams import TeamBeliefs
from .trust import ChiSquareTrust, TrustAssessor, TrustParams
from .wrappers import BeliefWrapper, OracleBelief

__all__ = ["Belief", "BeliefLayout", "BeliefArrays", "ArrayBeliefs", "Estimate", "BeliefWrapper", "OracleBelief",
           "EKFBelief", "MeanFusionBelief", "CentralizedBelief", "FusedEKFBelief", "FusionParams", "TeamBeliefs",
           "TrustParams", "TrustAssessor", "ChiSquareTrust",
           "MAX_MESSAGE_BYTES", "REJECTION_REASONS", "MessageError", "MessageReceiver", "RobotReport", "TeamMessage",
           "decode_message", "encode_message", "message_size"]
