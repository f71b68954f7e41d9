"""Which equations a trim leaves unbalanced, and the reason a refinement gives for a
trim that does not exist, including one whose equations are not finite."""

from __future__ import annotations

import numpy as np

from models.dynamics import STATE_SIZE
from models.trim import TRIM_EQUATIONS, Trim
from ocp.warm_plan import no_trim_reason as _no_trim_reason


def _trim(residuals: list[float]) -> Trim:
    r = np.asarray(residuals, dtype=float)
    return Trim(np.zeros(STATE_SIZE), np.zeros(2), float(np.max(np.abs(r))), r)


def test_unbalanced_equations_come_largest_first() -> None:
    trim = _trim([3e-3, 8e-2, 0.0, 1e-9, 0.0, -5e-2, 0.0])
    assert trim.unbalanced() == ["sway", "yaw", "surge"]  # 1e-9 is below the 1e-8
    assert len(TRIM_EQUATIONS) == len(trim.residuals)


def test_a_non_finite_equation_is_unbalanced_and_named_as_such() -> None:
    # NaN compares false: before, a NaN residual looked balanced and the reason listed
    # no equation at all ("left unbalanced: ")
    trim = _trim([1e-3, float("nan"), 0.0, 0.0, 0.0, float("inf"), 0.0])
    assert trim.unbalanced()[:2] == ["sway", "yaw"] and "surge" in trim.unbalanced()
    reason = _no_trim_reason(trim, 1200.0)
    assert reason == (
        "no level straight run at 1200 rpm: the trim's equations do not evaluate to "
        "finite numbers (sway, yaw)"
    )


def test_a_trim_without_residuals_gives_its_largest() -> None:
    trim = Trim(np.zeros(STATE_SIZE), np.zeros(2), 0.25)
    reason = _no_trim_reason(trim, 600.0)
    assert reason.endswith("(residual 0.25)") and "left unbalanced" not in reason
