"""What the two dam-break drivers share: the reference, the command line and the front error. Plain Python
(the DFSPH driver runs in SPlisHSPlasH's own environment, without taisph)."""
import argparse
import json
import os

G = 9.81
# Martin & Moyce (1952), n^2 = 2, a = 2.25 in: (T, Z) from the repository's tests/data (its README cites it).
MM_CSV = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "data",
                      "mm_surge_n2_2_a2p25in_pysph.csv")
with open(MM_CSV) as _f:
    MM = [tuple(float(v) for v in line.split(",")[:2]) for line in _f.read().splitlines()[1:] if line]


def base_parser(doc: str, out_default: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=34, help="particle layers across the column width a (a/dx)")
    p.add_argument("--a", type=float, default=0.146, help="column width a (m)")
    p.add_argument("--threads", type=int, default=1, help="CPU threads")
    p.add_argument("--t-end", type=float, default=0.26, help="simulated time (s)")
    p.add_argument("--out", default=out_default, help="results JSON")
    p.add_argument("--ref", default=None, help="reference CSV (T,Z with a header row); default: Martin & Moyce")
    p.add_argument("--shift", type=float, default=0.2, help="gate shift in T for the shifted error")
    p.add_argument("--smoke", action="store_true", help="a/dx = 8 for 0.02 s: checks that the driver runs and "
                                                        "writes its results end to end (its figures mean nothing)")
    return p


def finish(args):
    """The parsed arguments, with --smoke's size in place of --n and --t-end."""
    if args.smoke:
        args.n, args.t_end = 8, 0.02
    return args


def front_errors(np, T, Z, ref, shift, lo=1.0, hi=3.0):
    """Relative front error Z_sim(T - shift) / Z_ref(T) - 1 at the reference points in lo <= T <= hi."""
    m = (ref[:, 0] >= lo) & (ref[:, 0] <= hi) & (ref[:, 0] - shift <= T[-1]) & (ref[:, 0] - shift >= T[0])
    if not m.any():
        return {"T_ref": [], "Z_ref": [], "errors": [], "rms": float("nan"), "max_abs": float("nan")}
    e = np.interp(ref[m, 0] - shift, T, Z) / ref[m, 1] - 1
    return {"T_ref": ref[m, 0].tolist(), "Z_ref": ref[m, 1].tolist(), "errors": e.tolist(),
            "rms": float(np.sqrt(np.mean(e ** 2))), "max_abs": float(np.abs(e).max())}


def surge_front(np, x, y, d, r, band_spacings=2.0, max_gap=2):
    """taisph's SurgeFront rule (origin x = 0, the back wall's face; bed at y = 0)."""
    m = y < band_spacings * d
    xs = x[m]
    xs = xs[xs >= 0]
    if xs.size == 0:
        return 0.0, 0.0
    b = np.floor(xs / d).astype(np.int64)
    occ = np.unique(b)
    raw = float(xs.max() + r)
    if occ[0] > max_gap:
        return 0.0, raw
    cut = np.nonzero(np.diff(occ) - 1 > max_gap)[0]
    last = occ[cut[0]] if len(cut) else occ[-1]
    return float(xs[b == last].max() + r), raw


def loop_total(np, per_step):
    """A stepping loop's total from per-step times, the first step (which carries compilation or set-up) counted
    at the median step's cost."""
    per_step = np.asarray(per_step, float)
    return float(per_step[1:].sum() + np.median(per_step))


def write_results(out, path, tag):
    """Write the results JSON and print its one-line summary ("[tag] done: ...")."""
    with open(os.path.abspath(path), "w") as f:
        json.dump(out, f, indent=1)
    eu, es = out["errors_unshifted"], out["errors_shifted"]
    cpu = f", CPU {out['loop_cpu_s']:.1f} s" if out.get("loop_cpu_s") is not None else ""
    print(f"[{tag}] done: {out['steps']} steps to t={out['t_final']:.4f}, loop {out['loop_wall_s']:.1f} s (raw "
          f"{out['loop_wall_raw_s']:.1f}){cpu}, {out['us_per_particle_step']:.2f} us/fluid-particle-step, peak "
          f"{out['peak_rss_mib']:.0f} MiB; front error vs M&M 1<=T<=3: unshifted RMS {100 * eu['rms']:.1f}% max "
          f"{100 * eu['max_abs']:.1f}%, shifted RMS {100 * es['rms']:.1f}% max {100 * es['max_abs']:.1f}% -> "
          f"{path}", flush=True)
