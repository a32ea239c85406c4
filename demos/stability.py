"""The stability suite: where the methods fail, on the CPU in about 30 minutes (2 cores), `--quick` in minutes.

    python demos/stability.py [--out runs/stability] [--quick] [--studies still,courant,shifting,detector]

Studies (docs/stability.md, "The stability suite"):
  still     still water (2D, 0.8 m deep, dx = 0.02 m) for 30 s with both variants, without the artificial
            viscosity and with the divergence detector: largest speed, nearest-neighbour spread, spurious kinetic
            energy, volume drift, bed pressure;
  courant   the 2D dam break (a/dx = 20) to T = 5 with the time step scaled 0.5-5x, both variants: the largest
            effective Courant number max(u dt / h) that survives;
  shifting  the 2D dam break (a/dx = 40) through the impact and splash with and without particle shifting, both
            variants: clumps, speeds, cost per step;
  detector  the free surface by density (Eq. 20, rho < 0.99 rho0) against the divergence of position
            (Lee et al. 2008) on the dam break's splash, scored against a geometric reference surface, and their
            effect on the far-wall pressure and in still water.

Writes DIR/stability.json (every figure), DIR/*.png (the charts) and the run files.
"""
import argparse
import json
import math
import pathlib
import sys
import time

import numpy as np

import taisph
from taisph import stability as S

TS = S.dam_time_scale(9.81)  # T = t sqrt(2g/a) of the dam break
STABLE_T = 3.5  # a time step is stable when the dam break gets through the far-wall impact to this T


def _plain(r: dict) -> dict:
    return {k: v for k, v in r.items() if k not in ("scene",)}


def study_still(out, quick):
    kw = dict(dx=0.1, t_end=0.2, snapshot_every=0.1) if quick == "smoke" else \
        dict(dx=0.05, t_end=3.0, snapshot_every=0.5) if quick else dict(dx=0.02, t_end=30.0)
    if quick == "smoke":   # one run: the study's path end to end
        return [S.still_water(out, variant="corrected", **kw)]
    rows = [S.still_water(out, variant=v, **kw) for v in ("corrected", "standard")]
    rows.append(S.still_water(out, variant="corrected", artificial_viscosity=0.0, tag="_av0", **kw)
                | {"tag": "no artificial viscosity"})
    for label, fs in DETECTORS[1:3]:
        rows.append(S.still_water(out, variant="corrected", tag=f"_{label}", **fs, **kw) | {"tag": label})
    return rows


# the detectors compared: Eq. 20; div r with Lee et al.'s threshold and a tighter one; Eq. 20 with looser ratios
DETECTORS = (("density", dict(free_surface="density")),
             ("divergence1.5", dict(free_surface="divergence")),
             ("divergence1.8", dict(free_surface="divergence", divergence_threshold=1.8)),
             ("density0.97", dict(free_surface="density", free_surface_ratio=0.97)),
             ("density0.95", dict(free_surface="density", free_surface_ratio=0.95)))


def study_courant(out, quick):
    scales = (1.0, 3.0) if quick else (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0)
    n, T_end = (10, 3.5) if quick else (20, 5.0)
    return [r for v in ("corrected", "standard") for r in S.courant_sweep(out, n=n, T_end=T_end, variant=v,
                                                                            scales=scales)]


def study_shifting(out, quick):
    n, T_end = (10, 3.5) if quick else (40, 5.0)
    return [S.dam_break_case(out, n=n, T_end=T_end, variant=v, shifting=a, tag=f"_A{a:g}")
            for v in ("corrected", "standard") for a in (4.0, 0.0)] + \
        [S.dam_break_case(out, n=n, T_end=T_end, shifting=12.0, tag="_A12")]


def study_detector(out, quick):
    n, T_end = (10, 3.5) if quick else (40, 5.0)
    rows = []
    for label, fs in DETECTORS:
        r = S.dam_break_case(out, n=n, T_end=T_end, tag=f"_{label}", **fs)
        r["free_surface"] = label
        r["scores"] = S.detector_scores(taisph.read_run(r["path"]), r["scene"].dx)
        rows.append(r)
    return rows


STUDIES = {"still": study_still, "courant": study_courant, "shifting": study_shifting, "detector": study_detector}


def save(fig, ax, path):
    import matplotlib.pyplot as plt
    ax.title.set_fontsize(8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def charts(results, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import os
    import platform
    b = taisph.backend.current()
    title = f"{platform.machine()} {os.cpu_count()} cores, {b.arch} {b.precision}"
    if "still" in results:
        fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
        for r in results["still"]:
            h = [row for row in r["history"] if math.isfinite(row["volume"])]
            if not h:
                continue
            t = [row["t"] for row in h]
            label = f"{r['variant']}{' / ' + r['tag'] if r.get('tag') else ''}"
            ax[0].semilogy(t, [max(row["kinetic_rel"], 1e-16) for row in h], label=label)
            ax[1].plot(t, [row["nn_spread"] for row in h], label=label)
            ax[2].plot(t, [100 * row["volume_drift"] for row in h], label=label)
        ax[0].set(xlabel="t (s)", ylabel="kinetic energy / (M g d)", title="spurious kinetic energy")
        ax[1].set(xlabel="t (s)", ylabel="std / mean of nearest distance", title="disorder")
        ax[2].set(xlabel="t (s)", ylabel="volume drift (%)", title="sum m/rho")
        ax[0].legend(fontsize=8)
        fig.suptitle(f"Still water, 2D: {title}", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "still_water.png", dpi=110)
        plt.close(fig)
    if "courant" in results:
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for v, m in (("corrected", "o"), ("standard", "s")):
            rs = [r for r in results["courant"] if r["variant"] == v]
            ok = [r for r in rs if r["T_reached"] >= STABLE_T]
            bad = [r for r in rs if r not in ok]
            ax.plot([r["scale"] for r in ok], [r["max_cfl"] for r in ok], m, color="tab:green", label=f"{v}: stable")
            ax.plot([r["scale"] for r in bad], [r["max_cfl"] for r in bad], m, color="tab:red", mfc="none",
                    label=f"{v}: fails")
        ax.set(xlabel="time-step scale (courant 0.2, force factor 0.075 at 1)", ylabel="max u dt / h reached",
               title=f"Dam break a/dx = 20: stable = through the impact to T = {STABLE_T}; {title}")
        save(fig, ax, out / "courant_sweep.png")
    if "shifting" in results:
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for r in results["shifting"]:
            h = r["history"]
            ax.plot([row["t"] * TS for row in h], [100 * row["clumped"] for row in h],
                    label=f"{r['variant']}, A = {r['tag'][2:]}{' (' + r['error'] + ')' if r['error'] else ''}")
        ax.set(xlabel="T = t sqrt(2g/a)", ylabel="fluid closer than dx/2 to a neighbour (%)",
               title=f"Dam break a/dx = {results['shifting'][0]['n']}, shifting on and off: {title}")
        save(fig, ax, out / "shifting.png")
    if "detector" in results:
        fig, ax = plt.subplots(1, 2, figsize=(12, 4))
        for r in results["detector"]:
            sc = r["scores"]
            T = [row["t"] * TS for row in sc]
            ax[0].plot(T, [100 * row["false_surface"] for row in sc], label=f"{r['free_surface']}: interior set p = 0")
            ax[0].plot(T, [100 * row["missed"] for row in sc], "--", label=f"{r['free_surface']}: surface missed")
            run = taisph.read_run(r["path"])
            ax[1].plot(run.t * TS, run.probes["wall"] / 1e3, lw=0.8, label=r["free_surface"])
        ax[0].set(xlabel="T", ylabel="share of the fluid (%)", title="misdetected against the geometric surface")
        ax[1].set(xlabel="T", ylabel="far-wall probe (kPa)", title="effect on the impact pressure")
        for a in ax:
            a.legend(fontsize=7)
        fig.suptitle(f"Free-surface detectors, dam break a/dx = {results['detector'][0]['n']}: {title}", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "free_surface.png", dpi=110)
        plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/stability")
    ap.add_argument("--quick", action="store_true", help="coarse and short: minutes, a smoke test of the suite")
    ap.add_argument("--studies", default=",".join(STUDIES), help=f"comma-separated, of {', '.join(STUDIES)}")
    ap.add_argument("--arch", choices=("auto", "cpu", "cuda"), default="auto")
    ap.add_argument("--smoke", action="store_true", help="the still-water study for 0.2 s at dx = 0.1 m: checks "
                                                         "that the suite runs and charts end to end")
    a = ap.parse_args(argv)
    if a.smoke:
        a.quick, a.studies = "smoke", "still"
    names = [s for s in a.studies.split(",") if s]
    unknown = [s for s in names if s not in STUDIES]
    if unknown:
        ap.error(f"unknown studies {unknown}: choose from {', '.join(STUDIES)}")
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    taisph.init(arch=a.arch)
    results = {}
    path = out / "stability.json"
    if path.exists():  # studies run separately accumulate in one file
        results = json.loads(path.read_text())
    for name in names:
        t0 = time.perf_counter()
        results[name] = [_plain(r) for r in STUDIES[name](out, a.quick)]
        print(f"{name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        for r in results[name]:
            print("  " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                   for k, v in r.items() if k not in ("history", "scores", "path")))
        if name == "shifting":
            results["shifting_cost"] = S.shifting_cost(n=10 if a.quick else 40, steps=10 if a.quick else 40)
            print(f"  shifting cost: {results['shifting_cost']}")
        path.write_text(json.dumps(results, indent=1, default=float))
    charts(results, out)


if __name__ == "__main__":
    main()
