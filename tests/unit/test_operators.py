"""Corrected kernel gradient, Eqs. (16)-(17): exact for linear fields on regular and jittered lattices, also at
a free surface; the documented fallback where the correction matrix is ill-conditioned."""
import numpy as np
import pytest
import taichi as ti

from taisph.kinds import Kind
from taisph.operators import Operators
from taisph.stabilisers import Stabilisers
from taisph.scene import Numerics

from util import lattice, particle_set


def operators(pt, h, mass, variant="corrected", nu=0.0, nu_artificial=0.0, **numerics):
    """Operators with the default numerics but the summation density in the pressure force (source "density"),
    `numerics` (Numerics fields) on top."""
    num = Numerics(**dict(dict(variant=variant, source="density"), **numerics))
    return Operators(pt, h=h, mass=mass, nu=nu, nu_artificial=nu_artificial, kernel=num.kernel,
                     pressure=num.pressure)


def stabilisers(pt, h, mass):
    """The contact rules and shifting (taisph.stabilisers) on the same particles."""
    return Stabilisers(operators(pt, h, mass))


def gradient_of_linear_field(x, variant, dx=0.1):
    pt, grid, pairs, data, h = particle_set(x, dx=dx)
    ops = operators(pt, h, data.mass, variant)
    ops.density(pairs, pt.rho_n)
    pt.unknown.fill(1)
    ops.correction(pairs)
    a = np.array([0.7, -1.3, 2.1][: x.shape[1]])
    f = ti.field(float, pt.capacity)
    f.from_numpy((x @ a + 5.0).astype(f.to_numpy().dtype))
    out = ti.Vector.field(x.shape[1], float, pt.capacity)
    ops.scalar_gradient(pairs, f, out)
    g = np.empty_like(x)
    g[pt.get("pid")] = out.to_numpy()[: len(x)]
    return g, a, int(ops.fallbacks[None]), h


def surface_distance(x, dx):
    """Distance of each particle to the block's boundary (the free surface of a block of fluid in air)."""
    lo, hi = x.min(0) - 0.5 * dx, x.max(0) + 0.5 * dx
    return np.minimum(x - lo, hi - x).min(1)


@pytest.mark.parametrize("dim,n", [(2, 14), (3, 8)])
@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_corrected_gradient_is_exact_for_linear_field_interior_and_at_free_surface(dim, n, jitter, tol):
    dx = 0.1
    x = lattice(dim, n, dx, jitter=jitter, seed=dim)
    g, a, fallbacks, h = gradient_of_linear_field(x, "corrected", dx)
    assert fallbacks == 0
    err = np.abs(g - a).max(1) / np.abs(a).max()
    assert err.max() < 50 * tol, f"largest relative error {err.max():.2e}"
    # the free-surface particles (kernel support cut by the block's edge) are included
    assert np.count_nonzero(surface_distance(x, dx) < 2 * h) > 0


@pytest.mark.parametrize("dim,n", [(2, 14), (3, 8)])
def test_standard_gradient_is_wrong_at_free_surface_but_not_inside(dim, n):
    dx = 0.1
    x = lattice(dim, n, dx)
    g, a, _, h = gradient_of_linear_field(x, "standard", dx)
    err = np.abs(g - a).max(1) / np.abs(a).max()
    inside = surface_distance(x, dx) > 2 * h
    # inside, only the lattice's second moment (sum V x (x) grad W = 0.988 I at h = 1.3 dx) is off
    assert err[inside].max() < 0.02
    assert err[~inside].max() > 0.2  # the truncated kernel loses up to half the gradient


def test_correction_falls_back_to_identity_where_neighbours_do_not_span_the_plane():
    dx = 0.1
    block = lattice(2, 8, dx)
    pair = np.array([[5.0, 5.0], [5.0 + dx, 5.0]])  # two lone particles: their matrix has rank 1
    x = np.concatenate([block, pair])
    pt, grid, pairs, data, h = particle_set(x, dx=dx)
    ops = operators(pt, h, data.mass)
    ops.density(pairs, pt.rho_n)
    pt.unknown.fill(1)
    ops.correction(pairs)
    assert int(ops.fallbacks[None]) == 2
    L = pt.L.to_numpy()[: len(x)]
    lone = np.isin(pt.get("pid"), [len(x) - 2, len(x) - 1])
    assert np.allclose(L[lone], np.eye(2))
    corner = np.argmin(np.linalg.norm(pt.get("x") - block.min(0), axis=1))
    assert not np.allclose(L[corner], np.eye(2))


def test_artificial_viscosity_acts_between_fluid_particles_only():
    """A shear flow u = (z, 0) over a lattice whose lower half is wall at rest: with nu = 0 and nu_art > 0 the
    viscous acceleration of a fluid particle far from the walls equals that with nu = nu_art, while the
    wall rows add nothing (no boundary layer of its own); the laminar nu still feels the walls."""
    from taisph.kinds import Kind
    dx = 0.1
    x = lattice(2, 12, dx)
    kind = np.where(x[:, 1] < 0.4, Kind.WALL, Kind.FLUID).astype(np.int8)
    v = np.where(kind[:, None] == Kind.FLUID, np.stack([x[:, 1] ** 2, 0 * x[:, 1]], 1), 0.0)

    def acc(nu, nu_art):
        pt, grid, pairs, data, h = particle_set(x, kind=kind, dx=dx)
        pt.set_by_pid("v", v)
        ops = operators(pt, h, data.mass, "standard", nu=nu, nu_artificial=nu_art)
        ops.density(pairs, pt.rho)
        ops.viscous_acceleration(pairs)
        a = np.empty_like(x)
        a[pt.get("pid")] = pt.acc.to_numpy()[: len(x)]
        return a

    art, lam, off = acc(0.0, 1e-3), acc(1e-3, 0.0), acc(0.0, 0.0)
    away = (x[:, 1] > 0.7) & (x[:, 1] < 0.9) & (np.abs(x[:, 0] - 0.6) < 0.2)
    assert away.sum() >= 4
    np.testing.assert_allclose(art[away], lam[away], rtol=1e-12)
    assert np.all(lam[away, 0] > 0)                     # d2u/dz2 = 2 > 0
    assert np.all(off == 0)
    near = (kind == Kind.FLUID) & (x[:, 1] < 0.5) & (np.abs(x[:, 0] - 0.6) < 0.2)
    assert near.sum() >= 2
    # next to the wall the laminar term feels the wall at rest (u_w = 0 < u) and decelerates the water; the
    # artificial term sees only the faster water above and accelerates it
    assert np.all(lam[near, 0] < 0) and np.all(art[near, 0] > 0)


def test_particle_contact_stops_a_close_pair_approaching_and_keeps_momentum():
    """Numerics.particle_contact: two fluid particles 0.3 dx apart closing at 1 m/s, a third far away, and a
    receding pair: the close pair's approach within the step is removed, half from each (their momentum is
    unchanged); nothing else is touched."""
    dx, dt = 0.1, 0.01
    x = np.array([[0.0, 0.0], [0.03, 0.0], [1.0, 1.0], [0.5, 0.5], [0.53, 0.5]])
    v = np.array([[0.5, 0.0], [-0.5, 0.0], [0.3, 0.2], [-0.5, 0.0], [0.5, 0.0]])
    pt, grid, pairs, data, h = particle_set(x, dx=dx)
    ops = stabilisers(pt, h, data.mass)
    pt.set_by_pid("v", v)
    pt.acc.fill(0.0)
    du = ti.Vector.field(2, float, pt.capacity)
    held = ops.particle_contact(pairs, dt, 0.5 * dx, du)
    acc = pt.get_by_pid("acc")
    u = v + dt * acc
    # from 0.3 dx apart they may close to 0.5 dx: no closing at all; with gap below the margin, u_rel.n >= 0
    assert held == 2
    assert (u[1, 0] - u[0, 0]) == pytest.approx(0.0, abs=1e-12)
    assert u[0] + u[1] == pytest.approx(v[0] + v[1], abs=1e-12)
    assert np.array_equal(acc[2:], np.zeros((3, 2)))


@pytest.mark.parametrize("kinds", [(Kind.WALL, Kind.WALL), (Kind.PLATE, Kind.WALL), (Kind.PLATE, Kind.PLATE)])
def test_wall_contact_is_order_free_at_a_corner_and_plates_have_their_own_margin(kinds):
    """Numerics.wall_contact / plate_contact: a fluid particle 0.5 dx above a bed face (normal +y) beside a
    corner face (normal (1, 1)/sqrt 2) moves at (-1, -2) m/s. Within dt = 0.01 s it would pass the 0.4 dx margin
    of the bed by 1 m/s and of the corner by 3/sqrt 2 - 1.6 m/s. The largest excess goes first: the bed's
    removes the vertical approach and leaves the corner none, so u = (-1, -1), whatever the order of the
    neighbour list (face by face in list order, the corner first would leave (-0.63, -1.0)). With the plate
    margin 0, a plate face is left out and the other face alone acts."""
    dx, dt, margin = 0.1, 0.01, 0.04
    n2 = np.array([1.0, 1.0]) / np.sqrt(2.0)
    x = np.array([[0.0, 0.05], [0.0, -0.05], [-0.05, -0.05]])
    face = np.array([[0.0, 0.0], [0.0, 0.05], 0.05 * n2])
    v = np.array([[-1.0, -2.0], [0.0, 0.0], [0.0, 0.0]])
    bed_excess = 2.0 - (0.05 - margin) / dt
    corner_excess = 3.0 / np.sqrt(2.0) - ((x[0] - x[2]) @ n2 - 0.05 - margin) / dt
    assert bed_excess > corner_excess > 0
    expected = {(Kind.WALL, Kind.WALL): np.array([-1.0, -1.0]),                  # the bed's excess, then none
                (Kind.PLATE, Kind.WALL): v[0] + corner_excess * n2,              # the bed is a plate: left out
                (Kind.PLATE, Kind.PLATE): v[0]}[kinds]
    for order in ([0, 1, 2], [2, 1, 0]):
        kind = np.array([Kind.FLUID, *kinds], np.int8)[order]
        pt, grid, pairs, data, h = particle_set(x[order], kind=kind, dx=dx, face=face[order])
        ops = stabilisers(pt, h, data.mass)
        pt.set_by_pid("v", v[order])
        pt.acc.fill(0.0)
        held = ops.wall_contact(pairs, dt, margin, 0.0, 0.0)
        u = v[order] + dt * pt.get_by_pid("acc")
        fluid = order.index(0)
        assert held == int(kinds != (Kind.PLATE, Kind.PLATE))
        np.testing.assert_allclose(u[fluid], expected, atol=1e-12)


def test_a_displacement_no_velocity_carries_is_held_at_the_margin_too():
    """The density correction's displacement (wall_contact_displacement) and shifting (shift) move positions
    after the corrector: a fluid particle 0.5 dx over a bed face displaced by (0.3, -0.2) dx keeps its
    tangential part and goes down only to the 0.4 dx margin, (0.3, -0.1) dx; displaced away from the bed,
    or with every margin 0, it moves freely. Without the hold the displacement crept particles into the walls
    (docs/stability.md, the creep into the walls)."""
    dx, margin = 0.1, 0.04
    x = np.array([[0.0, 0.05], [0.0, -0.05]])
    face = np.array([[0.0, 0.0], [0.0, 0.05]])
    for d, margins, expect in (((0.03, -0.02), (margin, 0.0, 0.0), (0.03, -0.01)),
                               ((0.03, 0.02), (margin, 0.0, 0.0), (0.03, 0.02)),
                               ((0.03, -0.02), (0.0, 0.0, 0.0), (0.03, -0.02))):
        pt, grid, pairs, data, h = particle_set(x, kind=[Kind.FLUID, Kind.WALL], dx=dx, face=face)
        ops = stabilisers(pt, h, data.mass)
        dr = ti.Vector.field(2, float, shape=pt.capacity)
        dr.from_numpy(np.array([d, (0.0, 0.0)] + [(0.0, 0.0)] * (pt.capacity - 2)))
        held = ops.wall_contact_displacement(pairs, dr, *margins)
        assert held == int(expect != d)
        np.testing.assert_allclose(dr.to_numpy()[0], expect, atol=1e-15)
    # shifting: a particle beside the bed (its face at y = 0; the wall particle far enough under it to leave
    # the neighbour above the larger kernel gradient) is shifted down: past the margin without the hold, to it
    # with the hold
    for hold, count in ((0.0, 0), (margin, 1)):
        pt, grid, pairs, data, h = particle_set(np.array([[0.0, 0.045], [0.0, -0.2], [0.0, 0.09]]),
                                                kind=[Kind.FLUID, Kind.WALL, Kind.FLUID], dx=dx,
                                                face=np.array([[0.0, 0.0], [0.0, 0.2], [0.0, 0.0]]))
        ops = stabilisers(pt, h, data.mass)
        pt.set_by_pid("v", np.zeros((3, 2)))
        pt.unknown.fill(1)   # inside the water: the whole shift, not its tangential part
        assert ops.shift(pairs, 4.0, 0.01, 10.0, hold, 0.0, 0.0) == count
        y = pt.get_by_pid("x")[0, 1]
        if hold:
            assert y == pytest.approx(margin, abs=1e-15)
        else:
            assert y < margin


@pytest.mark.parametrize("normal, underside", [
    ((0.0, -1.0), True), ((-1.0, -1.0), True), ((-1.0, 0.0), False), ((-1.0, -0.2), False), ((0.0, 1.0), False),
    ((1.0, 1.0), False), ((0.0, 0.0, -1.0), True), ((-1.0, 0.0, -0.66), True), ((0.0, -1.0, 0.0), False),
    ((0.0, 0.0, 1.0), False)])
def test_plate_underside_and_top_faces_have_their_own_margins(normal, underside):
    """Numerics.plate_contact holds water at a plate's underside (a face normal with a downward component,
    n < -1/4 along the last axis: a lower edge too, n = -0.55 in 3D), plate_top_contact at its top and sides
    (docs/stability.md item 23), in 2D and 3D. A fluid particle 0.5 dx off one plate face moves into it at
    2 m/s; within dt = 0.01 s it would pass the 0.4 dx margin by 1 m/s. Only the margin of that face's class
    acts: the other class's margin alone leaves it untouched. Behind the plate particle (below a thin plate's
    top layer, above its underside), moving the same way, away from the plate, it is never held."""
    dx, dt, margin = 0.1, 0.01, 0.04
    n = np.array(normal) / np.linalg.norm(normal)
    zero = np.zeros(len(n))
    x = np.array([0.1 * n, zero])     # the fluid 0.5 dx off the face, the plate particle 0.05 m behind it
    face = np.array([zero, 0.05 * n])
    v = np.array([-2.0 * n, zero])
    for bottom, top in ((margin, 0.0), (0.0, margin)):
        pt, grid, pairs, data, h = particle_set(x, kind=[Kind.FLUID, Kind.PLATE], dx=dx, face=face)
        ops = stabilisers(pt, h, data.mass)
        pt.set_by_pid("v", v)
        pt.acc.fill(0.0)
        held = ops.wall_contact(pairs, dt, 0.0, bottom, top)
        u = v[0] + dt * pt.get_by_pid("acc")[0]
        acts = (bottom > 0) == underside
        assert held == int(acts)
        np.testing.assert_allclose(u, -1.0 * n if acts else v[0], atol=1e-12)
    pt, grid, pairs, data, h = particle_set(-x, kind=[Kind.FLUID, Kind.PLATE], dx=dx, face=face)
    ops = stabilisers(pt, h, data.mass)
    pt.set_by_pid("v", v)
    pt.acc.fill(0.0)
    assert ops.wall_contact(pairs, dt, 0.0, margin, margin) == 0
    np.testing.assert_array_equal(pt.get_by_pid("acc")[0], 0.0)


@pytest.mark.parametrize("source", ["projection", "density"])
def test_every_pressure_gradient_choice_acts_with_either_source(source):
    """A constant pressure on a block of fluid: the difference forms give no force anywhere; Eq. 18's symmetric
    form pushes the block's edge particles outward (p_i + p_j against a truncated support), with the projection's
    rho0 as with the summation density. (The projection once ignored the choice.)"""
    dx = 0.1
    x = lattice(2, 10, dx)

    def acc(form):
        pt, grid, pairs, data, h = particle_set(x, dx=dx)
        ops = operators(pt, h, data.mass, source=source, pressure_gradient=form)
        ops.density(pairs, pt.rho)
        pt.unknown.fill(1)
        ops.correction(pairs)
        pt.set_by_pid("p", np.full(len(x), 1000.0))
        ops.pressure_acceleration(pairs)
        a = np.empty_like(x)
        a[pt.get("pid")] = pt.acc.to_numpy()[: len(x)]
        return a

    diff, hyb, sym = acc("difference"), acc("hybrid"), acc("symmetric")
    assert np.abs(diff).max() < 1e-9 and np.abs(hyb).max() < 1e-9
    outward = x - x.mean(0)
    edge = np.abs(outward).max(1) > 0.4 * dx * (10 - 1)
    assert np.all(np.einsum("ij,ij->i", sym[edge], outward[edge]) > 0)
    assert np.linalg.norm(sym[edge], axis=1).min() > 0.1   # m/s^2, from 1000 Pa over a 0.1 m spacing
