"""Grid hashing: the scan, the cell sort and the CSR neighbour list against brute force."""
import numpy as np
import pytest
import taichi as ti

from taisph import scenes
from taisph.errors import PairCapacityError, ParticleEscapeError
from taisph.geometry import build_particles
from taisph.grid import Scan
from taisph.kernels import SUPPORT

from util import brute_force_pairs, particle_set


@pytest.mark.parametrize("n", [1, 5, 255, 256, 257, 1000, 70_001])
def test_exclusive_scan_matches_numpy_cumsum(n):
    rng = np.random.default_rng(n)
    a = rng.integers(0, 40, n).astype(np.int32)
    src = ti.field(ti.i32, n + 1)
    out = ti.field(ti.i32, n + 1)
    src.from_numpy(np.concatenate([a, [0]]).astype(np.int32))
    total = Scan(n + 1)(src, out, n)
    expect = np.concatenate([[0], np.cumsum(a)])
    assert total == expect[-1]
    assert np.array_equal(out.to_numpy(), expect)


@pytest.mark.parametrize("dim", [2, 3])
def test_neighbour_list_equals_brute_force_for_random_particles(dim):
    rng = np.random.default_rng(dim)
    x = rng.uniform(0, 0.5 if dim == 3 else 1.0, (600, dim))
    pt, grid, pairs, data, h = particle_set(x, dx=0.05)
    assert pairs.to_sets() == brute_force_pairs(x, SUPPORT * h)


@pytest.mark.parametrize("dim", [2, 3])
def test_neighbour_list_equals_brute_force_in_a_tank_with_walls_and_corners(dim):
    sc = scenes.hydrostatic(dim=dim, dx=0.1, depth=0.4, length=0.4, width=0.4, freeboard=0.1)
    data = build_particles(sc)
    x = data.x + np.random.default_rng(1).uniform(-0.2, 0.2, data.x.shape) * sc.dx * (data.kind == 0)[:, None]
    pt, grid, pairs, _, h = particle_set(x, kind=data.kind, dx=sc.dx)
    assert pairs.to_sets() == brute_force_pairs(x, SUPPORT * h)
    # the corner wall particles have neighbours from both walls and the fluid
    corner = np.argmin(np.linalg.norm(x - x.min(0), axis=1))
    assert len(pairs.to_sets()[corner]) > 0


@pytest.mark.parametrize("dim", [2, 3])
def test_count_pairs_equals_the_brute_force_count(dim):
    """What sizes the pair lists before they exist: the pairs closer than a radius, counted on the cells."""
    rng = np.random.default_rng(10 + dim)
    x = rng.uniform(0, 0.5 if dim == 3 else 1.0, (600, dim))
    pt, grid, pairs, data, h = particle_set(x, dx=0.05)
    for radius in (SUPPORT * h, 0.7 * SUPPORT * h):
        assert grid.count_pairs(radius) == sum(len(s) for s in brute_force_pairs(x, radius))
    with pytest.raises(ValueError, match="cell size"):
        grid.count_pairs(1.5 * grid.cell_size)


def test_cell_sort_puts_particles_in_cell_order_and_keeps_their_identity():
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, (500, 2))
    pt, grid, pairs, data, h = particle_set(x, dx=0.05)
    grid.reorder()
    cells = grid.cell_of.to_numpy()[:500]
    assert np.all(np.diff(cells) >= 0)
    assert np.allclose(pt.get_by_pid("x"), x)


def test_a_particle_outside_the_grid_raises_with_its_index_and_position():
    x = np.random.default_rng(4).uniform(0, 1, (50, 2))
    pt, grid, pairs, data, h = particle_set(x, dx=0.1)
    pt.x[7] = [50.0, 0.5]
    with pytest.raises(ParticleEscapeError) as e:
        grid.bin(step=12, time=0.5)
    assert e.value.step == 12 and e.value.where["particle"] == 7
    assert "step 12" in str(e.value) and "50.0" in str(e.value)


def test_pair_capacity_overflow_raises_before_writing():
    x = np.random.default_rng(5).uniform(0, 0.2, (200, 2))  # far denser than the lattice
    pt, grid, pairs, data, h = particle_set(x, dx=0.05, per_particle=400)
    from taisph.grid import PairList
    small = PairList(pt, 100, grid.scan, "test")
    with pytest.raises(PairCapacityError, match="max_neighbours"):
        small.build_from_cells(grid, SUPPORT * h)


# the slow suite: four Simulations each (2D about 25 s on 2 cores, 3D about 100 s), so that the default suite
# stays within 5 minutes
@pytest.mark.parametrize("dim,steps", [pytest.param(2, 25, marks=pytest.mark.slow(seconds=40)),
                                       pytest.param(3, 4, marks=pytest.mark.slow(seconds=150))])
def test_the_direct_neighbour_list_gives_the_verlet_list_run_bit_for_bit(dim, steps):
    """Numerics.neighbour_list="direct" walks the pairs within 2h from the cells at r^n and at r* instead of
    filtering them from a candidate list: the same pairs in the same order, so with shifting off a dam break
    runs identically. Shifting, evaluated at r^{n+1}, sees the pairs at r* instead of the candidates at r^n:
    after one step the positions differ by far less than a spacing."""
    from taisph.simulation import Simulation

    def run(steps, **numerics):
        sim = Simulation(scenes.dam_break(dim=dim, dx=0.146 / (16 if dim == 2 else 6), **numerics))
        for _ in range(steps):
            sim.step()
        order = np.argsort(sim.particles.pid.to_numpy()[:sim.n])
        return sim, sim.particles.x.to_numpy()[:sim.n][order], sim.particles.p.to_numpy()[:sim.n][order]

    sim_v, x_v, p_v = run(steps, shifting=0.0)
    sim_d, x_d, p_d = run(steps, shifting=0.0, neighbour_list="direct")
    assert sim_d.candidates is sim_d.pairs and sim_d.pairs.n_pairs == sim_v.pairs.n_pairs
    assert np.array_equal(x_v, x_d) and np.array_equal(p_v, p_d)
    # (the bound was measured with the density source's step, 3.3 times shorter than the projection's)
    _, x_v, _ = run(1, preset="density_source")
    _, x_d, _ = run(1, preset="density_source", neighbour_list="direct")
    assert 0 < np.abs(x_v - x_d).max() < 1e-3 * sim_v.scene.dx


def test_a_padded_build_gives_the_exact_build_pair_for_pair_and_rows_that_outgrow_their_room_are_moved():
    """After the first build, a list is written in one pass into rows sized from each particle's last count
    (grid.ROW_SLACK): the same pairs, in the same order, as counting first. Rows that outgrow their room are
    moved to the end and walked again; where the rooms would not fit the capacity the build counts first.
    All three give the same rows."""
    from taisph.simulation import Simulation

    def rows(pl):
        n = int(pl.pt.rows[None])
        start, count, j = pl.start.to_numpy()[:n], pl.count.to_numpy()[:n], pl.j.to_numpy()
        return [j[a:a + c].tolist() for a, c in zip(start, count)]

    sim = Simulation(scenes.dam_break(dim=2, dx=0.146 / 10))
    for _ in range(5):
        sim.step()
    for pl in (sim.candidates, sim.pairs):
        assert pl.builds["exact"] == 1 and pl.builds["padded"] + pl.builds["repaired"] >= 4
    radius = SUPPORT * sim.h
    pl = sim.pairs
    pl.build_from(sim.candidates, radius)            # at the positions the step ended at
    padded = rows(pl)
    assert sum(map(len, padded)) == pl.n_pairs
    pl.build_from(sim.candidates, radius)            # padded again, from the same positions
    assert rows(pl) == padded and pl.builds["padded"] >= 1
    before = dict(pl.builds)
    pl.last.fill(0)                                  # every row outgrows its room of ROW_SLACK_MIN: moved
    pl.build_from(sim.candidates, radius)
    assert pl.builds["repaired"] == before["repaired"] + 1 and rows(pl) == padded
    pl.last.fill(10 ** 6)                            # rooms beyond the capacity: counted first
    pl.build_from(sim.candidates, radius)
    assert pl.builds["exact"] == before["exact"] + 1 and rows(pl) == padded
    n = int(sim.particles.rows[None])
    assert np.array_equal(pl.start.to_numpy()[1:n], np.cumsum(pl.count.to_numpy()[:n - 1]))
    assert pl.n_pairs == sum(map(len, padded))
