"""The re-plan from where the vehicle is (issue 28): a moving start and the actuator set
as it now is.  :mod:`.physical` for the physical vehicle (a recovery onto a trim, the
crippled sets and their alternatives), :mod:`.kinematic` for the paper's reduced models
(a first segment to rest along the decoupled motion the start is on, then the kinematic
plan)."""

from planning.replan.kinematic import KinematicReplan, StopSegment, replan_kinematic, stop_segment
from planning.replan.physical import (
    Alternative,
    CrippledAnalysis,
    MovingStart,
    Replan,
    crippled_analysis,
    failures_of,
    recovery_maneuver,
    replan_physical,
    surface_rise,
)

__all__ = [
    "Alternative",
    "CrippledAnalysis",
    "KinematicReplan",
    "MovingStart",
    "Replan",
    "StopSegment",
    "crippled_analysis",
    "failures_of",
    "recovery_maneuver",
    "replan_kinematic",
    "replan_physical",
    "stop_segment",
    "surface_rise",
]
