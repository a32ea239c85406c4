"""demos/plate_impact.py --quick end to end: every output exists and is sane (issue 5). A slow test (a minute
on 2 cores): the default suite runs every demo's --smoke (tests/demos/test_demos_smoke.py)."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow(seconds=150)
def test_quick_demo_writes_every_output(tmp_path):
    pytest.importorskip("matplotlib", reason="the demo's figures need matplotlib: pip install -e '.[render]'")
    out = tmp_path / "pi"
    cmd = [sys.executable, str(ROOT / "demos" / "plate_impact.py"), "--quick", "--out", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    for v in ("corrected", "standard"):
        assert (out / f"{v}.h5").stat().st_size > 0
        assert list((out / "vtk" / v).glob("*.pvd")) and list((out / "vtk" / v).glob("*.vtp"))
    for fig in ("fig4_series.png", "fig7_isolines.png", "fig8_significant.png"):
        assert (out / fig).stat().st_size > 10_000
    summary = json.loads((out / "summary.json").read_text())
    assert "Significant peak pressure" in (out / "summary.md").read_text()
    import taisph
    for v in ("corrected", "standard"):
        c = summary["costs"][v]
        run = taisph.read_run(out / f"{v}.h5")
        assert c["particles"] == len(run.final["kind"]) > 5_000 and c["steps"] > 100 and c["particle_steps_per_s"] > 0
        assert run.attrs["status"] == "complete"
        for name, series in run.probes.items():
            assert np.all(np.isfinite(series)), name
        assert np.all(np.isfinite(run.forces["uplift_z"]))
        s = summary["summaries"][v]
        assert len(s["sensors"]) == 15
        # the plate is 1.2 m from the paddle, so the run holds one whole impact of the full-height wave
        assert s["windows"] >= 1 and np.isfinite(s["uplift_significant"]) and s["uplift_significant"] > 0
        assert any(np.isfinite(e["sensor"]["significant"]) for e in s["sensors"].values())
    assert "nan" not in (out / "summary.md").read_text()   # a missing figure reads '-'
    # the resolution table from run files (two variants at one dx here: its smoke test, not a convergence)
    conv = tmp_path / "conv"
    res = subprocess.run([sys.executable, str(ROOT / "demos" / "plate_convergence.py"), "--runs",
                          str(out / "corrected.h5"), str(out / "standard.h5"), "--out", str(conv)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    table = json.loads((conv / "convergence.json").read_text())
    assert [r["variant"] for r in table["rows"]] == ["corrected", "standard"]
    for r, v in zip(table["rows"], ("corrected", "standard")):
        assert r["plate_significant"] == pytest.approx(summary["summaries"][v]["plate_significant"])
        assert r["wall_s"] == pytest.approx(summary["costs"][v]["wall_s"])
    assert set(table["verdict"].values()) == {"too few"}   # one wave: no standard errors
    assert (conv / "convergence.png").stat().st_size > 10_000 and "nan" not in (conv / "convergence.md").read_text()
    pics = sorted((out / "renders").glob("*.png")) if (out / "renders").exists() else []
    how = summary["renders"].get("how", "")
    if how.startswith("skipped"):
        pytest.skip(f"renders: {how}")
    assert len(pics) == 12, pics   # 3 times x 2 fields x 2 views
