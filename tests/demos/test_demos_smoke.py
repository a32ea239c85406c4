"""Every demo, the wave flume and the peer drivers included, runs end to end for a few steps (`--smoke`) and writes
what it promises. What the demos compute is checked where it is measured: tests/validation, and the quick plate
demo's full outputs in tests/demos/test_plate_impact_demo.py (slow)."""
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DEMOS = ROOT / "demos"


def run_demo(script, *args, cwd, timeout=600):
    res = subprocess.run([sys.executable, str(DEMOS / script), "--smoke", *args], capture_output=True, text=True,
                         timeout=timeout, cwd=cwd)
    assert res.returncode == 0, f"{script} --smoke failed:\n{res.stdout[-2000:]}\n{res.stderr[-3000:]}"
    return res.stdout


def test_hydrostatic_demo(tmp_path):
    out = run_demo("hydrostatic.py", "--arch", "cpu", "--out", str(tmp_path / "h"), cwd=tmp_path)
    assert (tmp_path / "h" / "run.h5").stat().st_size > 0 and "particle-steps/s" in out


def test_wave_flume_demo(tmp_path):
    run_demo("wave_flume.py", "--arch", "cpu", "--out", str(tmp_path / "f"), cwd=tmp_path)
    assert (tmp_path / "f" / "run.h5").stat().st_size > 0


def test_dam_break_wall_demo(tmp_path):
    out = run_demo("dam_break_wall.py", "--arch", "cpu", cwd=tmp_path)
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert rows and rows[0]["error"] is None and rows[0]["steps"] > 0


def test_plate_impact_demo(tmp_path):
    pytest.importorskip("matplotlib", reason="the demo's figures need matplotlib: pip install -e '.[render]'")
    out = tmp_path / "pi"
    run_demo("plate_impact.py", "--arch", "cpu", "--no-render", "--out", str(out), cwd=tmp_path)
    for name in ("corrected.h5", "standard.h5", "summary.json", "summary.md", "fig4_series.png"):
        assert (out / name).stat().st_size > 0, name


@pytest.mark.slow(seconds=40)  # a subprocess with its own compiles: the slow suite keeps the default within 5 min
def test_plate_convergence_demo(tmp_path):
    pytest.importorskip("matplotlib", reason="the table's chart needs matplotlib: pip install -e '.[render]'")
    run_demo("plate_convergence.py", "--arch", "cpu", "--out", str(tmp_path / "c"), cwd=tmp_path)
    table = json.loads((tmp_path / "c" / "convergence.json").read_text())
    assert len(table["rows"]) == 2


@pytest.mark.slow(seconds=40)  # a subprocess with its own compiles: the slow suite keeps the default within 5 min
def test_plate_study_demo(tmp_path):
    pytest.importorskip("dask.distributed", reason="the study runs on Dask: pip install -e .")
    pytest.importorskip("matplotlib", reason="the charts need matplotlib: pip install -e '.[render]'")
    out = json.loads(run_demo("plate_study.py", "--workers", "2", "--out", str(tmp_path / "ps"),
                              cwd=tmp_path).splitlines()[-1])
    assert set(out["verdicts"]) == {"0.125"} and 0.5 < out["verdicts"]["0.125"]["crest_ratio"] < 0.6
    for name in ("summary.md", "uplift_impulse.png", "H0.125/study.csv"):
        assert (tmp_path / "ps" / name).stat().st_size > 0, name


@pytest.mark.slow(seconds=40)  # a subprocess with its own compiles: the slow suite keeps the default within 5 min
def test_study_speedup_demo(tmp_path):
    pytest.importorskip("dask.distributed", reason="the study runs on Dask: pip install -e .")
    run_demo("study_speedup.py", "--out", str(tmp_path / "sp"), cwd=tmp_path)
    result = json.loads((tmp_path / "sp" / "speedup.json").read_text())
    assert result["cases"] == 1 and result["identical"] == 1 and result["wall_study"] > 0


def test_speed_vs_accuracy_demo(tmp_path):
    pytest.importorskip("matplotlib", reason="the charts need matplotlib: pip install -e '.[render]'")
    run_demo("speed_vs_accuracy.py", "--out", str(tmp_path / "s"), cwd=tmp_path)
    assert (tmp_path / "s" / "sweep.csv").read_text().count("\n") >= 2
    assert (tmp_path / "s" / "speed_vs_accuracy.png").stat().st_size > 0


def test_stability_demo(tmp_path):
    pytest.importorskip("matplotlib", reason="the charts need matplotlib: pip install -e '.[render]'")
    run_demo("stability.py", "--arch", "cpu", "--out", str(tmp_path / "st"), cwd=tmp_path)
    assert "still" in json.loads((tmp_path / "st" / "stability.json").read_text())


def test_peer_taisph_driver_and_compare(tmp_path):
    run_demo("peer_dam_break/taisph_dam_break.py", "--out", str(tmp_path / "taisph.json"), cwd=tmp_path)
    result = json.loads((tmp_path / "taisph.json").read_text())
    assert result["error"] is None
    res = subprocess.run([sys.executable, str(DEMOS / "peer_dam_break" / "compare.py"), str(tmp_path / "taisph.json")],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]


@pytest.mark.parametrize("script, package", [("pysph_dam_break.py", "pysph"),
                                             ("dfsph_dam_break.py", "pysplishsplash")])
def test_peer_driver(tmp_path, script, package):
    if importlib.util.find_spec(package) is None:
        pytest.skip(f"{package} is not installed: the peer is run in its own environment (demos/peer_dam_break/README.md)")
    run_demo(f"peer_dam_break/{script}", "--out", str(tmp_path / "peer.json"), cwd=tmp_path)
    assert json.loads((tmp_path / "peer.json").read_text())["error"] is None
