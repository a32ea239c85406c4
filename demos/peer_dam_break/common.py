"""What the two dam-break drivers share: the reference, the command line and the front error. Plain Python
(the DFSPH driver runs in SPlisHSPlasH's own environment, without taisph)."""
import argparse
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
    return p


def front_errors(np, T, Z, ref, shift, lo=1.0, hi=3.0):
    """Relative front error Z_sim(T - shift) / Z_ref(T) - 1 at the reference points in lo <= T <= hi."""
    m = (ref[:, 0] >= lo) & (ref[:, 0] <= hi) & (ref[:, 0] - shift <= T[-1]) & (ref[:, 0] - shift >= T[0])
    if not m.any():
        return {"T_ref": [], "Z_ref": [], "errors": [], "rms": float("nan"), "max_abs": float("nan")}
    e = np.interp(ref[m, 0] - shift, T, Z) / ref[m, 1] - 1
    return {"T_ref": ref[m, 0].tolist(), "Z_ref": ref[m, 1].tolist(), "errors": e.tolist(),
            "rms": float(np.sqrt(np.mean(e ** 2))), "max_abs": float(np.abs(e).max())}
