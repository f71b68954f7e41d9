"""What planners hand to :mod:`tracking`: the LQR's weights and the closed-loop
verification's cases and tolerance, as one options object."""

from __future__ import annotations

from dataclasses import dataclass, field

from tracking.lqr import TrackingWeights
from tracking.verification import VerificationOptions


@dataclass(frozen=True)
class TrackingOptions:
    """The feedback designed along every plan and refinement and how it is verified:
    the LQR's ``weights`` and the closed-loop cases and tolerance of ``verification``;
    ``prefer_robust``: the kinematic planner passes over a plan flown only nominally
    (a disturbed case fails or ends more than ``FRAGILE_M`` off) for the next that
    holds under every case (:func:`planning.planner.plan_motion`)."""

    weights: TrackingWeights = field(default_factory=TrackingWeights)
    verification: VerificationOptions = field(default_factory=VerificationOptions)
    prefer_robust: bool = True
