"""Still water in a tank: the pressure against rho g (d - z), written to a run file.

    python demos/hydrostatic.py [--dim 2] [--dx 0.02] [--t-end 5] [--variant corrected] [--out runs/hydrostatic]

Prints the bed probe and the RMS error of p(z) along the centre line, both relative to rho g d, and the largest
particle speed relative to sqrt(g d). A 2D run at the defaults takes about 20 s on a 2-core CPU.
"""
import argparse
import math
import pathlib
import sys

import numpy as np

import taisph
from taisph import scenes


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2)
    ap.add_argument("--dx", type=float, default=0.02, help="particle spacing (m); depth is 0.8 m")
    ap.add_argument("--t-end", type=float, default=5.0, help="simulated time (s)")
    ap.add_argument("--variant", choices=tuple(taisph.VARIANTS), default="corrected")
    ap.add_argument("--arch", choices=("auto", "cpu", "cuda"), default="auto")
    ap.add_argument("--out", default="runs/hydrostatic", help="output directory")
    ap.add_argument("--smoke", action="store_true", help="a few steps at a coarse spacing: checks that the demo runs end to end (its figures mean nothing)")
    a = ap.parse_args(argv)
    if a.smoke:
        a.dx, a.t_end = 0.1, 0.05
    taisph.init(arch=a.arch)
    kw = dict(length=0.16, width=0.16) if a.dim == 3 else {}
    scene = scenes.hydrostatic(dim=a.dim, dx=a.dx, t_end=a.t_end, variant=a.variant, **kw)
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    sim = taisph.Simulation(scene)
    print(f"{sim.n:,} particles ({sim.data.n_fluid:,} fluid), dx = {scene.dx} m, {scene.numerics.variant}")
    sim.run(out=out / "run.h5", progress=True)
    run = taisph.read_run(out / "run.h5")
    d, g, rho = scene.fluid[0].hi[-1], scene.material.g, scene.material.rho0
    st = run.final
    fluid = st["kind"] == 0
    x, p = st["x"][fluid], st["p"][fluid]
    centre = 0.5 * np.array(scene.tank.size[:-1])
    line = np.all(np.abs(x[:, :-1] - centre) < 0.75 * scene.dx, axis=1)
    rms = math.sqrt(np.mean((p[line] - rho * g * (d - x[line, -1])) ** 2)) / (rho * g * d)
    late = run.t > 0.5 * scene.t_end
    print(f"bed probe {run.probes['bed'][late].mean() / (rho * g * d):.4f} of rho g d (mean over the second half); "
          f"RMS p(z) error {rms:.4f} of rho g d; largest speed "
          f"{run.steps['max_speed'][late].max() / math.sqrt(g * d):.5f} of sqrt(g d)")
    print(f"{run.steps['elapsed_step'].sum():.1f} s wall, {len(run.t)} steps, "
          f"{sim.n * len(run.t) / run.steps['elapsed_step'].sum():.3g} particle-steps/s -> {out / 'run.h5'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
