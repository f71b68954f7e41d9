"""Collocation coefficients: the points of a Legendre or Radau scheme and the
derivative, end-value and integral matrices of its Lagrange basis."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CollocationScheme:
    """Points ``tau_0 = 0, tau_1..tau_d`` and the matrices of the collocation equations:
    ``C[r, j]`` is the derivative of the r-th Lagrange basis polynomial at ``tau_j``,
    ``D[r]`` its value at 1, ``B[r]`` its integral over [0, 1]."""

    degree: int
    name: str
    tau: Array
    C: Array
    D: Array
    B: Array

    @classmethod
    def build(cls, degree: int, name: str) -> CollocationScheme:
        tau = np.concatenate([[0.0], np.asarray(ca.collocation_points(degree, name), float)])
        n = degree + 1
        C = np.zeros((n, n))
        D = np.zeros(n)
        B = np.zeros(n)
        for r in range(n):
            basis = np.poly1d([1.0])
            for s in range(n):
                if s != r:
                    basis *= np.poly1d([1.0, -tau[s]]) / (tau[r] - tau[s])
            D[r] = basis(1.0)
            derivative = np.polyder(basis)
            for j in range(n):
                C[r, j] = derivative(tau[j])
            B[r] = np.polyint(basis)(1.0)
        return cls(degree, name, tau, C, D, B)

    def basis_at(self, tau: Array) -> Array:
        """``(len(tau), d + 1)`` values of the Lagrange basis at ``tau`` in [0, 1]."""
        t = np.asarray(tau, dtype=float)
        n = self.degree + 1
        out = np.ones((t.size, n))
        for r in range(n):
            for s in range(n):
                if s != r:
                    out[:, r] *= (t - self.tau[s]) / (self.tau[r] - self.tau[s])
        return out

    @property
    def ends_on_point(self) -> bool:
        """Radau's last point is tau = 1: the last collocation state is x_k+1."""
        return bool(abs(self.tau[-1] - 1.0) < 1e-12)


__all__ = ["CollocationScheme"]
