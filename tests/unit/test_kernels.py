"""Cubic spline of Eq. (5): normalisation, compact support, lattice sums, and the Taichi/numpy twins agree."""
import numpy as np
import pytest
import taichi as ti

from taisph.kernels import SUPPORT, alpha, dwdr_cubic, dwdr_np, lattice_offsets, w_cubic, w_np


@pytest.mark.parametrize("dim", [2, 3])
def test_kernel_integrates_to_one_on_a_fine_lattice(dim):
    h, dx = 1.0, 0.05
    off = lattice_offsets(dim, dx, SUPPORT * h)
    total = w_np(np.linalg.norm(off, axis=1), h, dim).sum() * dx ** dim
    assert total == pytest.approx(1.0, abs=2e-3)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("h_factor", [1.2, 1.3, 1.5])
def test_kernel_sum_times_volume_is_one_and_gradient_sum_vanishes_on_particle_lattice(dim, h_factor):
    dx = 0.01
    h = h_factor * dx
    off = lattice_offsets(dim, dx, SUPPORT * h)
    r = np.linalg.norm(off, axis=1)
    assert w_np(r, h, dim).sum() * dx ** dim == pytest.approx(1.0, abs=0.01)
    safe = np.where(r > 0, r, 1.0)
    grad = (dwdr_np(r, h, dim) / safe)[:, None] * (-off)   # grad_i W_ij with x_ij = -offset
    assert np.abs(grad.sum(0)).max() * dx ** dim * h < 1e-12


@pytest.mark.parametrize("dim", [2, 3])
def test_kernel_has_compact_support_and_is_positive_inside(dim):
    h = 0.3
    r = np.linspace(0, 3 * h, 301)
    w = w_np(r, h, dim)
    assert np.all(w[r < SUPPORT * h] > 0)
    assert np.all(w[r >= SUPPORT * h] == 0)
    assert np.all(dwdr_np(r[r >= SUPPORT * h], h, dim) == 0)


@pytest.mark.parametrize("dim", [2, 3])
def test_kernel_derivative_matches_finite_difference(dim):
    h = 0.7
    r = np.linspace(0.01, 1.99 * h, 97)
    eps = 1e-6
    fd = (w_np(r + eps, h, dim) - w_np(r - eps, h, dim)) / (2 * eps)
    assert np.allclose(dwdr_np(r, h, dim), fd, rtol=1e-5, atol=1e-8 * alpha(dim, h))


@pytest.mark.parametrize("dim", [2, 3])
def test_taichi_kernel_matches_numpy(dim, tol):
    h = 0.2
    r = np.linspace(0, 0.45, 64)
    rf = ti.field(float, 64)
    wf = ti.field(float, 64)
    df = ti.field(float, 64)
    rf.from_numpy(r.astype(rf.to_numpy().dtype))
    a_d = alpha(dim, h)

    @ti.kernel
    def ev():
        for i in range(64):
            wf[i] = w_cubic(rf[i], 1.0 / h, a_d)
            df[i] = dwdr_cubic(rf[i], 1.0 / h, a_d)

    ev()
    assert np.allclose(wf.to_numpy(), w_np(r, h, dim), rtol=tol * 10, atol=tol * a_d)
    assert np.allclose(df.to_numpy(), dwdr_np(r, h, dim), rtol=tol * 10, atol=tol * a_d / h)


def test_default_float_is_the_chosen_precision(backend):
    f = ti.field(float, 1)
    assert f.dtype == (ti.f64 if backend.fp64 else ti.f32)
