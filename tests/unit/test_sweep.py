"""The speed-against-accuracy sweep (issue 7): its Pareto front, its CSV and charts, its per-run processes, and
f32 against f64 on one small scene (on the GPU under TAISPH_ARCH=cuda: GPU-f32 against CPU-f64)."""
import json
import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import taisph
from taisph import sweep as S

RHO_G_D = 1000.0 * 9.81 * 0.8


def test_pareto_front_keeps_exactly_the_points_nothing_beats_in_both_cost_and_error():
    cost = [1.0, 2.0, 3.0, 4.0, 2.5, 5.0, np.nan, 0.5]
    error = [0.5, 0.2, 0.3, 0.05, 0.2, 0.05, 0.01, np.nan]
    # 0 (cheapest finite), 1, 3 (lowest error); 2 is beaten by 1, 4 ties 1's error at more cost, 5 ties 3's
    # error at more cost; NaNs are never on the front
    assert S.pareto_front(cost, error).tolist() == [0, 1, 3]
    assert S.pareto_front([], []).tolist() == []


def _row(case, res, variant, wall, error, status="ok"):
    return dict(case=case, resolution=res, variant=variant, status=status, error=error, t_reached=1.0, t_end=1.0,
                particles=1000 * res, steps=10, wall_s=wall, wall_total_s=wall + 5, particle_steps_per_s=1e5,
                cg_iters_mean=30.0, ppe_share=0.5, peak_rss_mb=200.0, arch="cpu", precision="f64", threads=2,
                machine="test")


def test_csv_round_trip_and_charts(tmp_path):
    pytest.importorskip("matplotlib")
    rows = [_row("hydrostatic", r, v, w, e) for r, v, w, e in
            [(1, "corrected", 1.0, 0.05), (2, "corrected", 3.0, 0.02), (2, "f32", 2.0, 0.021)]]
    rows.append(_row("dam_break", 10, "standard", 4.0, math.nan, status="ParticleEscapeError"))
    S.write_csv(tmp_path / "s.csv", rows)
    back = S.read_csv(tmp_path / "s.csv")
    assert [r["variant"] for r in back] == ["corrected", "corrected", "f32", "standard"]
    assert back[1]["wall_s"] == 3.0 and back[0]["error"] == 0.05 and math.isnan(back[3]["error"])
    S.chart(back, tmp_path / "c.png", "title")
    S.iterations_chart(back, tmp_path / "i.png", "title")
    for name in ("c.png", "i.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_sweep_refuses_unknown_cases_and_variants(tmp_path):
    with pytest.raises(ValueError, match="case 'beach' is not known"):
        S.sweep(tmp_path, cases=("beach",))
    with pytest.raises(ValueError, match="variant 'f16' is not known"):
        S.sweep(tmp_path, variants=("f16",))


def test_a_variant_that_is_the_scene_default_is_skipped():
    assert S._is_default("wave_flume", 0.1, "half predictor") and S._is_default("hydrostatic", 0.08, "full predictor")
    assert not S._is_default("wave_flume", 0.1, "full predictor")
    assert not S._is_default("dam_break", 10, "f32") and not S._is_default("dam_break", 10, "corrected")
    # a preset is a variant too: the whole formulation, with the scene's own settings
    assert S._scene("wave_flume", 0.1, S.VARIANTS["density source"]).numerics.preset == "density_source"
    assert not S._is_default("wave_flume", 0.1, "density source") and not S._is_default("hydrostatic", 0.08, "zheng2014")


def _child(case, res, variant, out, arch=None):
    env = dict(os.environ)
    if arch:
        env["TAISPH_ARCH"] = arch
    cmd = [sys.executable, "-m", "taisph.sweep", "run", case, str(res), variant, str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads([ln for ln in proc.stdout.splitlines() if ln.startswith("{")][-1])


@pytest.mark.slow(seconds=25)  # long: the slow suite
def test_f32_agrees_with_cpu_f64_on_still_water(tmp_path):
    """Still water, 2D, dx = 0.08 m, 2 s, each precision in its own process (the sweep's own runner). Stated
    tolerance: pressures within 1e-3 rho g d and positions within 1e-3 dx of the CPU-f64 run (measured on the
    CPU: 7.5e-5 rho g d and 7e-6 dx; the CG tolerance is 1e-6)."""
    ref = _child("hydrostatic", 0.08, "corrected", tmp_path, arch="cpu")
    low = _child("hydrostatic", 0.08, "f32", tmp_path)  # the suite's arch: CUDA under TAISPH_ARCH=cuda
    assert (ref["precision"], low["precision"]) == ("f64", "f32")
    assert ref["status"] == low["status"] == "ok" and ref["steps"] == low["steps"]
    a, b = taisph.read_run(ref["run_file"]), taisph.read_run(low["run_file"])
    assert np.abs(a.final["p"] - b.final["p"]).max() < 1e-3 * RHO_G_D
    assert np.abs(a.final["x"] - b.final["x"]).max() < 1e-3 * 0.08
    assert np.abs(a.probes["bed"] - b.probes["bed"]).max() < 1e-3 * RHO_G_D
    assert S.hydrostatic_error(a) == pytest.approx(S.hydrostatic_error(b), rel=1e-2)
    assert ref["particles"] == low["particles"] > 100 and ref["peak_rss_mb"] > 0


@pytest.mark.slow
def test_quick_sweep_writes_every_output(tmp_path):
    """`python demos/speed_vs_accuracy.py --quick` (about a minute): CSV, both charts and the summary, with the
    dam break's front error against Martin & Moyce under 10 %."""
    demo = pathlib.Path(__file__).resolve().parents[2] / "demos" / "speed_vs_accuracy.py"
    proc = subprocess.run([sys.executable, str(demo), "--quick", "--out", str(tmp_path)], capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = S.read_csv(tmp_path / "sweep.csv")
    assert {r["case"] for r in rows} == {"hydrostatic", "dam_break"}
    assert all(r["status"] == "ok" and r["wall_s"] > 0 and r["particle_steps_per_s"] > 0 for r in rows)
    dam = [r for r in rows if r["case"] == "dam_break"]
    assert all(0 < r["error"] < 0.1 for r in dam)
    for name in ("speed_vs_accuracy.png", "cg_iterations.png", "summary.md"):
        assert (tmp_path / name).stat().st_size > 1000


def test_memory_breakdown_counts_every_particle_field(backend):
    """bench.memory_breakdown adds up the fields' own bytes: a 2D Particles holds 7 vectors, 7 float and 3
    integer scalars, the 2x2 correction matrix and the reorder's scratch, one field per kind of its 9 persistent
    properties (a vector, a float, an integer; the previous pressure only with pressure_guess="extrapolated":
    one more float). The pair list holds pair_room times the pairs counted at the start and three integers a
    particle (its rows' starts and counts and each particle's last count, taisph.grid); the direct neighbour
    list has no candidate list."""
    from taisph import scenes
    from taisph.bench import memory_breakdown
    from taisph.simulation import Simulation

    fb = 8 if backend.fp64 else 4
    sim = Simulation(scenes.hydrostatic(dim=2, dx=0.08, t_end=1.0))
    per = memory_breakdown(sim)
    own = 7 * 2 * fb + 6 * fb + 3 * 4 + 4 * fb
    scratch = 2 * fb + fb + 4  # shared by x, v, face, x_rest; by p, rho_ref, rho_open; by kind, pid
    assert per["particles"] == pytest.approx(own + scratch + 8 / sim.n)   # and the counters n and rows
    extra = Simulation(scenes.hydrostatic(dim=2, dx=0.08, t_end=1.0, pressure_guess="extrapolated"))
    assert memory_breakdown(extra)["particles"] == pytest.approx(per["particles"] + fb)
    counted = sim.grid.count_pairs(2 * sim.h)  # the particles as they start: nothing has moved yet
    assert sim.pairs.pair_capacity == math.ceil(1.2 * counted) + 64
    # j; count and start (capacity + 1 each), the last counts by pid (a padded build's rooms); three counters
    assert per["pair_list"] == pytest.approx(4 * (math.ceil(1.2 * counted) + 64) / sim.n + 12 + 24 / sim.n)
    assert per["candidate_list"] > per["pair_list"]
    assert per["total"] == pytest.approx(sum(v for k, v in per.items() if k != "total"))
    direct = memory_breakdown(Simulation(scenes.hydrostatic(dim=2, dx=0.08, t_end=1.0, neighbour_list="direct")))
    assert direct["candidate_list"] == 0 and direct["pair_list"] == pytest.approx(per["pair_list"])
    assert direct["total"] == pytest.approx(per["total"] - per["candidate_list"])


@pytest.mark.slow(seconds=60)  # one 3D benchmark process (kernel compilation dominates)
def test_bench_profile_lists_the_step_kernels_on_stderr_and_keeps_stdout_json():
    """`python -m taisph bench --profile --json`: Taichi's kernel table for the timed steps goes to stderr, naming
    the CG matvec, the assembly and the cell walk with their launch counts; stdout keeps one JSON object a case."""
    cmd = [sys.executable, "-m", "taisph", "bench", "--json", "--profile", "--sizes", "3000", "--steps", "2",
           "--arch", "cpu"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600,
                         env=dict(os.environ, TI_SKIP_VERSION_CHECK="ON"))
    assert res.returncode == 0, res.stderr[-2000:]
    rows = [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]
    assert len(rows) == 1 and rows[0]["steps"] == 2
    assert "kernel profile over 2 steps" in res.stderr
    table = {line.split("]")[-1].strip(): line for line in res.stderr.splitlines() if "x |" in line}
    names = " ".join(table)
    for kernel in ("_matvec_dot", "assemble", "_cells_pass", "correction"):
        assert kernel in names, (kernel, names[:500])
    # every CG iteration (of both solves of the projection) launches the matvec once: the table covers the two
    # timed steps exactly (not the
    # warm-up, not the bench's own CG-iteration timing after them)
    matvec = next(line for name, line in table.items() if name.startswith("_matvec_dot") and "range_for" in name)
    launches = int(matvec.split("x |")[0].split()[-1])
    per_step = rows[0]["cg_iters_mean"] + rows[0]["density_cg_mean"]   # the pressure and the density solves
    assert launches == round(2 * per_step) > 0, (launches, rows[0]["cg_iters_mean"], rows[0]["density_cg_mean"])
    assert "kernel profile" not in res.stdout


def test_the_launch_counter_counts_a_steps_launches_and_host_reads_and_a_cg_iterations_apart():
    """bench.LaunchCounter over one step of a small tank: the CG's iterations are those the step reports (both
    solves of the projection). From the host (PressureSolver.device_loop False) each iteration is the loop's 3
    launches (matvec, update, direction) and 3 host reads (two returned dot products and the residual norm);
    on the device (cg.DeviceLoop, the default on CUDA) one launch an iteration and one read every DEVICE_CHECK_EVERY,
    with at most a few launches and reads a solve besides. The rest of the step is counted apart, and the
    class's methods are back once the counter exits."""
    from taisph.bench import LaunchCounter
    from taisph.cg import DEVICE_CHECK_EVERY, ConjugateGradient
    from taisph.simulation import Simulation
    from util import small_tank
    sim = Simulation(small_tank(t_end=1.0))
    sim.step()
    sim.ppe.device_loop = False
    with LaunchCounter(sim.ppe) as c:
        st = sim.step()
    f = c.figures(1)
    assert c.cg_iterations == st["cg_iters"] + st["density_cg"] > 0
    assert f["launches_per_cg_iteration"] == 3 and f["host_reads_per_cg_iteration"] == 3
    assert f["launches_per_step_outside_cg"] > 10 and f["host_reads_per_step_outside_cg"] > 0
    assert f["launches_per_step"] == f["launches_per_step_outside_cg"] + 3 * c.cg_iterations
    assert "_iterate" not in vars(sim.ppe) and sim.ppe._iterate.__func__ is ConjugateGradient._iterate
    sim.ppe.device_loop = True
    with LaunchCounter(sim.ppe) as d:
        st = sim.step()
    solves, k = 2, DEVICE_CHECK_EVERY
    assert d.cg_iterations == st["cg_iters"] + st["density_cg"] > 0
    assert d.cg_iterations <= d.cg_launches <= d.cg_iterations + solves * (2 * k + 2)
    assert d.cg_reads <= d.cg_iterations / k + 2 * solves
    assert d.launches - d.cg_launches == c.launches - c.cg_launches   # the rest of the step is the same
    assert c.launches == f["launches_per_step"]   # the first counter stopped counting when it exited
