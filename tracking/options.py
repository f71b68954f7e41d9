"""What planners hand to :mod:`tracking`: the LQR's weights and the closed-loop
verification's cases and tolerance, as one options object."""

from __future__ import annotations

from dataclasses import dataclass, field

from tracking.lqr import TrackingWeights
from tracking.verification import VerificationOptions


@dataclass(frozen=True)
class TrackingOptions:
    """The feedback designed along every plan and refinement and how it is verified:
    the LQR's ``weights`` and the closed-loop cases and tolerance of ``verification``."""

    weights: TrackingWeights = field(default_factory=TrackingWeights)
    verification: VerificationOptions = field(default_factory=VerificationOptions)
