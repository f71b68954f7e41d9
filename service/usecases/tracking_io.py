"""Between the tracking schemas and :mod:`tracking`: request options in, the feedback
law and its closed-loop verification out."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from service.schemas.tracking import (
    ClosedLoopCaseOut,
    ClosedLoopOut,
    MarginOut,
    TrackingOut,
    TrackingSpec,
    TrackingWeightsSpec,
    finite_or_none,
)
from tracking import (
    TrackingController,
    TrackingOptions,
    TrackingTolerance,
    TrackingVerification,
    TrackingWeights,
    VerificationOptions,
)
from tracking.uncertainty import UncertaintyBox


def tracking_options(spec: TrackingSpec | None) -> TrackingOptions:
    """The library's options from the request's ``tracking`` (defaults when absent)."""
    s = spec or TrackingSpec()
    w = s.weights
    weights = TrackingWeights(
        position_m=w.position_m,
        attitude_rad=float(np.deg2rad(w.attitude_deg)),
        speed_mps=w.speed_mps,
        rate_radps=float(np.deg2rad(w.rate_degps)),
        control_fraction=w.control_fraction,
    )
    tolerance = TrackingTolerance(s.goal_tolerance_m, float(np.deg2rad(s.goal_tolerance_deg)))
    u = s.uncertainty
    added = None if u.added_mass_scale is None else (u.added_mass_scale[0], u.added_mass_scale[1])
    box = UncertaintyBox(
        (u.drag_scale[0], u.drag_scale[1]), (u.inertia_scale[0], u.inertia_scale[1]), added
    )
    verification = VerificationOptions(
        tolerance, disturbances=s.disturbances, uncertainty=box, margin=u.margin
    )
    return TrackingOptions(weights, verification, prefer_robust=s.prefer_robust)


def margin_out(verification: TrackingVerification) -> MarginOut | None:
    m = verification.margin
    if m is None:
        return None
    box = m.box
    return MarginOut(
        fraction=m.fraction,
        drag_scale=list(box.drag_scale),
        inertia_scale=list(box.inertia_scale),
        added_mass_scale=None if box.added_mass_scale is None else list(box.added_mass_scale),
        at_limit=m.at_limit,
        limiting_case=None if m.limiting is None else m.limiting.name,
        flights=m.flights,
    )


def tracking_out(
    controller: TrackingController | None,
    include_gains: bool,
    units: Sequence[str] | None = None,
) -> TrackingOut | None:
    """The law as the response gives it; ``units`` names the inputs' units when the
    controller is in other units than the actuator set lists (a physical set's rpm and
    degrees: :meth:`TrackingController.in_units` made it so)."""
    if controller is None:
        return None
    w = controller.weights
    return TrackingOut(
        units=None if units is None else list(units),
        t_s=np.asarray(controller.t_s, dtype=float).tolist(),
        gains=controller.gains.tolist() if include_gains else [],
        max_controls=[finite_or_none(float(b)) for b in controller.max_controls],
        weights=TrackingWeightsSpec(
            position_m=w.position_m,
            attitude_deg=float(np.rad2deg(w.attitude_rad)),
            speed_mps=w.speed_mps,
            rate_degps=float(np.rad2deg(w.rate_radps)),
            control_fraction=w.control_fraction,
        ),
        control_scale=[float(c) for c in controller.control_scale],
        hold_controls=[float(c) for c in controller.hold_controls],
        current_ned=[float(c) for c in controller.current_ned],
    )


def closed_loop_out(
    verification: TrackingVerification | None,
    controller: TrackingController | None,
    positions: bool = True,
) -> ClosedLoopOut | None:
    """The closed-loop figures; ``positions`` adds the nominal flight's positions (a
    survey leaves them out unless it carries samples: thousands of legs)."""
    if verification is None or controller is None:
        return None
    return ClosedLoopOut(
        flown=verification.flown,
        reason=verification.reason,
        goal_tolerance_m=verification.tolerance.position_m,
        goal_tolerance_rad=verification.tolerance.attitude_rad,
        open_loop_growth_per_s=controller.open_loop_growth_per_s,
        uncontrolled_dimension=controller.uncontrolled_dimension,
        uncontrolled_growth_per_s=controller.uncontrolled_growth_per_s,
        robust=verification.robust,
        margin=margin_out(verification),
        cases=[
            ClosedLoopCaseOut(
                name=c.name,
                success=c.success,
                message=c.message,
                final_position_error_m=finite_or_none(c.final_position_error_m),
                final_attitude_error_rad=finite_or_none(c.final_attitude_error_rad),
                end_position_error_m=finite_or_none(c.end_position_error_m),
                max_deviation_m=finite_or_none(c.max_deviation_m),
                peak_control_fraction=finite_or_none(c.peak_control_fraction),
                saturated_fraction=finite_or_none(c.saturated_fraction),
                peak_rate_fraction=finite_or_none(c.peak_rate_fraction),
            )
            for c in verification.cases
        ],
        nominal_position=(
            verification.nominal.states[: len(controller.reference.t_s), 0:3].tolist()
            if positions and verification.nominal.success
            else []
        ),
        design_s=verification.timings_s.get("design", 0.0),
        simulation_s=verification.timings_s.get("simulation", 0.0),
        margin_s=verification.timings_s.get("margin", 0.0),
    )
