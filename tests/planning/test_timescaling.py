"""Rest-to-rest profiles and least durations, against analytic formulas and dense sampling."""

from __future__ import annotations

import numpy as np
import pytest

from planning.timescaling import (
    control_shape,
    control_shape_abs_max,
    minimum_duration,
    minimum_durations,
    peak_rate,
    profile_polynomial,
    scaling,
)

TAU = np.linspace(0.0, 1.0, 20001)


@pytest.mark.parametrize("profile", ["cubic", "quintic"])
def test_rest_to_rest_boundary_conditions(profile: str) -> None:
    f = profile_polynomial(profile)  # type: ignore[arg-type]
    assert f(0.0) == pytest.approx(0.0, abs=1e-15)
    assert f(1.0) == pytest.approx(1.0, abs=1e-15)
    assert f.deriv()(0.0) == pytest.approx(0.0, abs=1e-15)
    assert f.deriv()(1.0) == pytest.approx(0.0, abs=1e-14)
    assert np.all(f.deriv()(TAU) >= -1e-15)  # never reverses: keeps the drag sign pattern
    if profile == "quintic":  # zero acceleration at the ends: continuous controls
        assert f.deriv(2)(0.0) == pytest.approx(0.0, abs=1e-14)
        assert f.deriv(2)(1.0) == pytest.approx(0.0, abs=1e-13)


def test_peak_rates_match_the_closed_forms() -> None:
    # cubic 6 tau (1 - tau) peaks at 3/2, quintic 30 tau^2 (1 - tau)^2 at 15/8
    assert peak_rate("cubic") == pytest.approx(1.5, rel=1e-15)
    assert peak_rate("quintic") == pytest.approx(15 / 8, rel=1e-15)
    for profile in ("cubic", "quintic"):
        assert peak_rate(profile) == pytest.approx(  # type: ignore[arg-type]
            profile_polynomial(profile).deriv()(TAU).max(),
            rel=1e-8,  # type: ignore[arg-type]
        )


def test_scaling_derivatives_match_finite_differences() -> None:
    T = 7.0
    t = np.linspace(0.1, 6.9, 50)
    s, ds, dds = scaling("quintic", T, t)
    h = 1e-5
    sp, _, _ = scaling("quintic", T, t + h)
    sm, _, _ = scaling("quintic", T, t - h)
    np.testing.assert_allclose(ds, (sp - sm) / (2 * h), rtol=1e-7, atol=1e-10)
    h = 1e-3  # second differences: truncation O(h^2), roundoff O(eps / h^2)
    sp, _, _ = scaling("quintic", T, t + h)
    sm, _, _ = scaling("quintic", T, t - h)
    np.testing.assert_allclose(dds, (sp - 2 * s + sm) / h**2, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("profile", ["cubic", "quintic"])
def test_minimum_duration_meets_every_limit_and_binds_one(profile: str) -> None:
    xi = np.array([3.0, 0.5, 0.0, 0.0, 0.2, 0.4])
    alpha = np.array([2.0, -1.0])
    beta = np.array([0.5, 3.0])
    names = ["max_speed", "max_angular_rate", "max_controls[0]", "max_controls[1]"]
    for v_max, w_max, bounds, expected in [
        (0.5, 10.0, [np.inf, np.inf], "max_speed"),
        (100.0, 0.05, [np.inf, np.inf], "max_angular_rate"),
        # both inputs bounded; input 0 reaches its bound first
        (100.0, 10.0, [0.01, 0.02], "max_controls[0]"),
    ]:
        T, binding = minimum_duration(
            profile,  # type: ignore[arg-type]
            xi,
            alpha,
            beta,
            max_speed_mps=v_max,
            max_angular_rate_radps=w_max,
            max_controls=bounds,
        )
        _, ds, _ = scaling(profile, T, TAU * T)  # type: ignore[arg-type]
        speed = ds.max() * np.linalg.norm(xi[:3])
        rate = ds.max() * np.linalg.norm(xi[3:])
        controls = np.array([p(TAU) for p in control_shape(profile, alpha, beta)]) / T**2  # type: ignore[arg-type]
        ratios = [speed / v_max, rate / w_max] + [
            float(np.abs(c).max()) / b for c, b in zip(controls, bounds, strict=True)
        ]
        assert max(ratios) <= 1.0 + 1e-9
        assert max(ratios) == pytest.approx(1.0, rel=1e-6), binding
        # the limit it names is the one at its bound, and the one the case sets up
        assert binding == names[int(np.argmax(ratios))] == expected


@pytest.mark.parametrize("profile", ["cubic", "quintic"])
def test_batched_control_peaks_match_dense_sampling(profile: str) -> None:
    """The companion-matrix peaks of every control shape, batched, against the shapes
    sampled at 20001 points (a peak between samples is at most ~1e-9 relative higher):
    rows with beta = 0 (critical points fixed), alpha = 0 and both zero included."""
    rng = np.random.default_rng(11)
    alpha = rng.standard_normal((40, 3)) * rng.choice([1e-3, 1.0, 1e3], size=(40, 1))
    beta = rng.standard_normal((40, 3))
    beta[:5] = 0.0
    alpha[5:10] = 0.0
    alpha[10, 0] = beta[10, 0] = 0.0
    peaks = control_shape_abs_max(profile, alpha, beta)  # type: ignore[arg-type]
    assert peaks.shape == (40, 3)
    for n in range(40):
        shapes = control_shape(profile, alpha[n], beta[n])  # type: ignore[arg-type]
        dense = np.array([np.abs(p(TAU)).max() for p in shapes])
        np.testing.assert_allclose(peaks[n], dense, rtol=1e-7, atol=1e-300)
        assert np.all(peaks[n] >= dense * (1 - 1e-12))
    assert peaks[10, 0] == 0.0


def test_batched_durations_equal_the_one_segment_durations() -> None:
    rng = np.random.default_rng(5)
    xis = rng.standard_normal((12, 6))
    alpha, beta = rng.standard_normal((12, 2)), rng.standard_normal((12, 2))
    limits = dict(max_speed_mps=1.5, max_angular_rate_radps=0.4, max_controls=[20.0, np.inf])
    durations, bindings = minimum_durations("quintic", xis, alpha, beta, **limits)  # type: ignore[arg-type]
    for n in range(12):
        one = minimum_duration("quintic", xis[n], alpha[n], beta[n], **limits)  # type: ignore[arg-type]
        assert durations[n] == pytest.approx(one[0], rel=1e-14)
        assert bindings[n] == one[1]
    assert set(bindings) <= {"max_speed", "max_angular_rate", "max_controls[0]"}


@pytest.mark.parametrize("profile", ["cubic", "quintic"])
def test_control_shapes_are_bullo_and_lewis_controls(profile: str) -> None:
    # sigma = s'' alpha + s'^2 beta on a unit duration, the profile's derivatives
    # written out by hand: cubic f' = 6 t (1 - t), f'' = 6 - 12 t; quintic
    # f' = 30 t^2 (1 - t)^2, f'' = 60 t - 180 t^2 + 120 t^3.  Their peaks alone cannot
    # tell p(t) from -p(1 - t) (f'' is odd about 1/2, f'^2 even): the values can
    t = np.linspace(0.0, 1.0, 11)
    if profile == "cubic":
        d1, d2 = 6 * t * (1 - t), 6 - 12 * t
    else:
        d1, d2 = 30 * t**2 * (1 - t) ** 2, 60 * t - 180 * t**2 + 120 * t**3
    alpha, beta = np.array([2.0, -0.5]), np.array([0.7, 3.0])
    shapes = control_shape(profile, alpha, beta)  # type: ignore[arg-type]
    for k in range(2):
        expected = d2 * alpha[k] + d1**2 * beta[k]
        np.testing.assert_allclose(shapes[k](t), expected, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("profile", ["cubic", "quintic"])
def test_scaling_is_held_outside_the_segment(profile: str) -> None:
    # "clipped outside": before the start at rest at 0, after the end at rest at 1
    s, ds, _ = scaling(profile, 4.0, np.array([-3.0, 0.0, 4.0, 9.0]))  # type: ignore[arg-type]
    np.testing.assert_allclose(s, [0.0, 0.0, 1.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(ds, 0.0, atol=1e-15)


def test_least_durations_keep_every_bound_without_tolerance() -> None:
    # the durations are rounded up (1 + 1e-12), so that the limits hold exactly, not
    # to a tolerance: the peak speed, rate and controls at the returned durations are
    # at or below the bounds in floating point, and within 2e-12 of the binding one
    rng = np.random.default_rng(8)
    xis = rng.standard_normal((30, 6))
    alpha, beta = rng.standard_normal((30, 2)), rng.standard_normal((30, 2))
    bounds = np.array([1.0, 1.0])
    durations, bindings = minimum_durations(
        "cubic", xis, alpha, beta, max_speed_mps=1.0, max_angular_rate_radps=1.5,
        max_controls=bounds,
    )  # fmt: skip
    speed = 1.5 * np.linalg.norm(xis[:, :3], axis=1) / durations
    rate = 1.5 * np.linalg.norm(xis[:, 3:], axis=1) / durations
    controls = control_shape_abs_max("cubic", alpha, beta) / durations[:, None] ** 2
    ratios = np.column_stack([speed / 1.0, rate / 1.5, controls / bounds])
    assert np.all(ratios <= 1.0), ratios.max()
    assert np.all(ratios.max(axis=1) > 1.0 - 3e-12)
    # every kind of limit binds somewhere in this set (measured 15, 2, 6 and 7 of 30)
    assert set(bindings) == {"max_speed", "max_angular_rate", "max_controls[0]", "max_controls[1]"}
