"""Feedback along a reference trajectory: the error state, the linearisation of the
full forced dynamics in it, the finite-horizon time-varying LQR, and the closed-loop
verification by simulation.

Nothing here knows HTTP.  Planning and the OCP hand a :class:`models.trajectory.Trajectory`
(the reference) and a :class:`models.plant.Plant`; they get back a
:class:`~tracking.lqr.TrackingController` (gains on a time grid) and a
:class:`~tracking.verification.TrackingVerification`.
"""

from tracking.errors import ERROR_STATE_TEXT, LAW_TEXT, error_state
from tracking.lqr import (
    TrackingController,
    TrackingDesignError,
    TrackingWeights,
    design_tracking,
)
from tracking.options import TrackingOptions
from tracking.verification import (
    CaseResult,
    TrackingTolerance,
    TrackingVerification,
    VerificationOptions,
    verify_tracking,
)

__all__ = [
    "ERROR_STATE_TEXT",
    "LAW_TEXT",
    "CaseResult",
    "TrackingController",
    "TrackingDesignError",
    "TrackingOptions",
    "TrackingTolerance",
    "TrackingVerification",
    "TrackingWeights",
    "VerificationOptions",
    "design_tracking",
    "error_state",
    "verify_tracking",
]
