"""estimators: belief states for robocup_env robots.

Wrappers replace each robot's raw observation with a flat belief vector and offer
``wrapper.belief(agent) -> Belief``.
"""

from .belief import Belief, BeliefLayout, Estimate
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
from .wrappers import BeliefWrapper, OracleBelief

__all__ = ["Belief", "BeliefLayout", "Estimate", "BeliefWrapper", "OracleBelief", "EKFBelief", "MeanFusionBelief",
           "CentralizedBelief", "FusedEKFBelief", "FusionParams",
           "MAX_MESSAGE_BYTES", "REJECTION_REASONS", "MessageError", "MessageReceiver", "RobotReport", "TeamMessage",
           "decode_message", "encode_message", "message_size"]
