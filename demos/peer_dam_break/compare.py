#!/usr/bin/env python3
"""Print the comparison table from the results JSONs: python3 compare.py taisph_n34.json dfsph_n34.json"""
import json
import sys

rows = [("fluid particles", "fluid_particles", "{:,}"), ("total particles", "total_particles", "{:,}"),
        ("steps", "steps", "{:,}"), ("t_final (s)", "t_final", "{:.4f}"),
        ("loop wall (s)", "loop_wall_s", "{:.1f}"), ("raw run wall incl. set-up/compile (s)", "loop_wall_raw_s", "{:.1f}"),
        ("median step (s)", "median_step_wall_s", "{:.3f}"),
        ("wall per simulated s (s)", "wall_per_sim_s", "{:.0f}"),
        ("loop CPU time (s)", "loop_cpu_s", "{:.1f}"), ("CPU per simulated s (s)", "cpu_per_sim_s", "{:.0f}"),
        ("us per fluid particle-step", "us_per_particle_step", "{:.2f}"),
        ("us per total particle-step", "us_per_total_particle_step", "{:.2f}"),
        ("peak RSS (MiB)", "peak_rss_mib", "{:.0f}")]
runs = [json.load(open(p)) for p in sys.argv[1:]]
print("| quantity | " + " | ".join(r["code"].split(" (")[0] + f" n={r['setup']['n']}" for r in runs) + " |")
print("|---" * (len(runs) + 1) + "|")
for label, key, fmt in rows:
    vals = []
    for r in runs:
        v = r.get(key)
        if v is None and key == "us_per_total_particle_step":
            v = r["us_per_particle_step"]
        vals.append(fmt.format(v) if v is not None else "-")
    print(f"| {label} | " + " | ".join(vals) + " |")
for kind in ("errors_unshifted", "errors_shifted"):
    print(f"| front error {kind.split('_')[1]} RMS / max (%) | " + " | ".join(
        f"{100 * r[kind]['rms']:.1f} / {100 * r[kind]['max_abs']:.1f}" for r in runs) + " |")
    print(f"| ... at T_ref {runs[0][kind]['T_ref']} (%) | " + " | ".join(
        str([round(100 * e, 1) for e in r[kind]["errors"]]) for r in runs) + " |")
for r in runs:
    for kind in ("errors_unshifted_from_column_face", "errors_shifted_from_column_face", "errors_unshifted_rawmax"):
        if kind in r:
            print(f"{r['code'].split(' (')[0]}: {kind}: RMS {100 * r[kind]['rms']:.1f}% max {100 * r[kind]['max_abs']:.1f}% "
                  f"{[round(100 * e, 1) for e in r[kind]['errors']]}")
if len(runs) == 2:
    print(f"ratio wall per simulated s, {runs[0]['code'].split(' (')[0]} / {runs[1]['code'].split(' (')[0]}: "
          f"{runs[0]['wall_per_sim_s'] / runs[1]['wall_per_sim_s']:.2f}")
    if all(r.get("cpu_per_sim_s") for r in runs):
        print(f"ratio CPU time per simulated s: {runs[0]['cpu_per_sim_s'] / runs[1]['cpu_per_sim_s']:.2f}")
