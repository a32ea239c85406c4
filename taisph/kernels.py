"""Cubic spline kernel, Eq. (5) of Zheng et al. 2014 (Monaghan & Lattanzio 1985), support radius 2h.

W(R, h) = alpha_d * {2/3 - R^2 + R^3/2 (0 <= R < 1); (2 - R)^3 / 6 (1 <= R < 2); 0 (R >= 2)}, R = r/h,
with alpha_d = 15/(7 pi h^2) in 2D and 3/(2 pi h^3) in 3D, so that the kernel integrates to one.
Each function exists twice: a Taichi ``ti.func`` for the solver and a numpy twin for geometry and tests.
"""
from __future__ import annotations

import math

import numpy as np
import taichi as ti

SUPPORT = 2.0  # support radius in units of h


def alpha(dim: int, h: float) -> float:
    """Normalisation factor alpha_d of Eq. (5)."""
    if dim == 2:
        return 15.0 / (7.0 * math.pi * h * h)
    if dim == 3:
        return 3.0 / (2.0 * math.pi * h ** 3)
    raise ValueError(f"dim={dim} must be 2 or 3")


def w_np(r, h: float, dim: int):
    """W(r, h) for an array of distances r (numpy)."""
    q = np.asarray(r, dtype=np.float64) / h
    out = np.where(q < 1.0, 2.0 / 3.0 - q * q + 0.5 * q ** 3,
                   np.where(q < 2.0, (2.0 - q) ** 3 / 6.0, 0.0))
    return alpha(dim, h) * out


def dwdr_np(r, h: float, dim: int):
    """dW/dr for an array of distances r (numpy); grad_i W_ij = dW/dr * x_ij / r."""
    q = np.asarray(r, dtype=np.float64) / h
    out = np.where(q < 1.0, -2.0 * q + 1.5 * q * q,
                   np.where(q < 2.0, -0.5 * (2.0 - q) ** 2, 0.0))
    return alpha(dim, h) * out / h


@ti.func
def w_cubic(r, h_inv, a_d):
    """W(r, h) with h_inv = 1/h and a_d = alpha_d (Eq. 5)."""
    q = r * h_inv
    w = 0.0
    if q < 1.0:
        w = 2.0 / 3.0 - q * q + 0.5 * q * q * q
    elif q < 2.0:
        t = 2.0 - q
        w = t * t * t / 6.0
    return a_d * w


@ti.func
def dwdr_cubic(r, h_inv, a_d):
    """dW/dr (Eq. 5 differentiated); negative inside the support, zero outside."""
    q = r * h_inv
    d = 0.0
    if q < 1.0:
        d = -2.0 * q + 1.5 * q * q
    elif q < 2.0:
        t = 2.0 - q
        d = -0.5 * t * t
    return a_d * d * h_inv


EPS_R = 1e-12  # m, pairs closer than this have no direction (only coincident particles)


@ti.func
def grad_w_cubic(x_ij, h_inv, a_d):
    """grad_i W_ij = dW/dr x_ij / r_ij (zero for coincident particles)."""
    r = x_ij.norm()
    g = ti.Vector.zero(float, x_ij.n)
    if r > EPS_R:
        g = dwdr_cubic(r, h_inv, a_d) / r * x_ij
    return g


def lattice_offsets(dim: int, dx: float, radius: float) -> np.ndarray:
    """Offsets (m) of the cubic lattice of spacing dx that lie strictly within `radius` of the origin."""
    n = int(math.ceil(radius / dx))
    axes = [np.arange(-n, n + 1)] * dim
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim) * dx
    return grid[np.linalg.norm(grid, axis=1) < radius]


def lattice_kernel_sum(dim: int, dx: float, h: float) -> float:
    """sum_j W(x_j) over a full cubic lattice (1/m^dim). Particle volume dx^dim times this is close to 1;
    taisph sets the particle mass to rho0 / this sum so that a full lattice has density rho0 exactly."""
    off = lattice_offsets(dim, dx, SUPPORT * h)
    return float(w_np(np.linalg.norm(off, axis=1), h, dim).sum())
