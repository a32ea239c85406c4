"""Parameter studies on Dask (taisph.studies): bad input refused by name before anything starts; four tiny 2D
cases on a two-worker LocalCluster give the same run files, bit for bit, as the same cases run one by one; a
study run again keeps its complete cases; a case that stops with a named error is recorded and the study goes
on; a worker killed mid-case loses only the steps since the case's checkpoint."""
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

pytest.importorskip("dask.distributed")

from taisph import read_run  # noqa: E402
from taisph.studies import parse_vary, plan, study  # noqa: E402

FIXED = dict(dim=2, dx=0.1, length=0.4, t_end=0.3)   # 2D still water, a few dozen particles, a few dozen steps


def test_vary_takes_lists_and_ranges_and_refuses_what_it_cannot_read():
    assert parse_vary("depth=0.4,0.5") == ("depth", [0.4, 0.5])
    assert parse_vary("preset=projection,zheng2014") == ("preset", ["projection", "zheng2014"])
    assert parse_vary("clearance=0:0.1:0.05") == ("clearance", [0.0, 0.05, 0.1])
    assert parse_vary("clearance=25mm,3.75cm,0.1m") == ("clearance", [0.025, 0.0375, 0.1])
    assert parse_vary("T=1400ms,1.6s") == ("T", [1.4, 1.6])
    for bad, match in (("depth", "NAME=V1,V2"), ("depth=", "NAME=V1,V2"), ("depth=1,,2", "empty value"),
                       ("depth=1,1", "repeated"), ("depth=0:1", "three numbers"), ("depth=1:0:0.1", "STEP > 0")):
        with pytest.raises(ValueError, match=match):
            parse_vary(bad)


def test_bad_vary_is_refused_by_name_before_anything_is_written(tmp_path):
    out = tmp_path / "study"
    with pytest.raises(ValueError, match="hydrostatic has no parameter 'dept'"):
        study("hydrostatic", {"dept": [0.4]}, out=out, fixed=FIXED)
    with pytest.raises(ValueError, match=r"case depth-1 .*depth"):
        study("hydrostatic", {"depth": [0.4, -1]}, out=out, fixed=FIXED)
    with pytest.raises(ValueError, match="scene 'pool' is not known"):
        study("pool", {"depth": [0.4]}, out=out)
    with pytest.raises(ValueError, match="both varied and fixed"):
        study("hydrostatic", {"dx": [0.1]}, out=out, fixed=FIXED)
    assert not out.exists()


def _final(path):
    run = read_run(path)
    return run.final["x"], run.final["p"], run.t


def assert_same_as_one_by_one(tmp_path, vary, study_dir, fixed=FIXED):
    """The hydrostatic cases of `vary`, each run alone through the same case process (no Dask), end with the
    same positions, pressures and times as the study's run files in study_dir/cases, bit for bit."""
    for c in plan("hydrostatic", vary, dict(fixed)):
        js = tmp_path / f"{c['name']}.json"
        js.write_text(c["scene"].to_json())
        h5 = tmp_path / f"{c['name']}.h5"
        subprocess.run([sys.executable, "-m", "taisph.studies", "case", str(js), str(h5)], check=True)
        for a, b in zip(_final(h5), _final(study_dir / "cases" / f"{c['name']}.h5")):
            assert np.array_equal(a, b), c["name"]


# the slow suite (about 40 s on 2 cores), with the study_speedup demo's smoke run; the default keeps the
# named-error study below
@pytest.mark.slow(seconds=60)
def test_four_cases_on_two_workers_match_the_cases_run_one_by_one_and_a_rerun_keeps_them(tmp_path):
    vary = {"depth": [0.2, 0.3], "courant": [0.2, 0.25]}
    rows = study("hydrostatic", vary, out=tmp_path / "s", fixed=FIXED, workers=2, progress=False)
    assert [r["status"] for r in rows] == ["complete"] * 4
    assert all(r["t_reached"] >= FIXED["t_end"] for r in rows)
    table = (tmp_path / "s" / "study.csv").read_text().splitlines()
    assert len(table) == 5 and table[0].startswith("case,depth,courant,status")
    doc = json.loads((tmp_path / "s" / "study.json").read_text())
    assert doc["scene"] == "hydrostatic" and len(doc["cases"]) == 4
    assert_same_as_one_by_one(tmp_path, vary, tmp_path / "s")
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "s" / "cases").glob("*.h5")}
    with pytest.raises(ValueError, match="already holds a study's cases: give resume=True"):
        study("hydrostatic", vary, out=tmp_path / "s", fixed=FIXED, workers=2, progress=False)
    again = study("hydrostatic", vary, out=tmp_path / "s", fixed=FIXED, workers=2, progress=False, resume=True)
    assert [r["kept"] for r in again] == [True] * 4    # not run again
    assert stamp == {p: p.stat().st_mtime_ns for p in (tmp_path / "s" / "cases").glob("*.h5")}


def test_a_case_that_stops_with_a_named_error_is_recorded_and_the_study_goes_on(tmp_path):
    # a speed limit of 1e-9 sqrt(g D): the water's first stir (round-off) stops it with RunawayError
    rows = study("hydrostatic", {"speed_limit": [1e-9, 30.0]}, out=tmp_path, fixed=FIXED, workers=2,
                 progress=False)
    first, second = rows
    assert first["status"] == "error: RunawayError" and "speed_limit" in first["error"]
    assert first["t_reached"] < FIXED["t_end"]
    assert second["status"] == "complete"
    assert "RunawayError" in (tmp_path / "study.csv").read_text()
    again = study("hydrostatic", {"speed_limit": [1e-9, 30.0]}, out=tmp_path, fixed=FIXED, workers=2,
                  progress=False, resume=True)
    assert [r["kept"] for r in again] == [True, True]   # a named error is a result: not run again


@pytest.mark.slow(seconds=90)
def test_a_worker_killed_mid_case_loses_only_the_steps_since_its_checkpoint(tmp_path):
    from dask.distributed import Client, LocalCluster

    fixed = dict(dim=2, dx=0.05, length=0.4, t_end=3.0)
    case = plan("hydrostatic", {"depth": [0.3]}, fixed)[0]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        box = {}
        worker = threading.Thread(target=lambda: box.update(rows=study(
            "hydrostatic", {"depth": [0.3]}, out=tmp_path / "s", fixed=fixed, scheduler=cluster.scheduler_address,
            progress=False)))
        worker.start()
        h5 = tmp_path / "s" / "cases" / f"{case['name']}.h5"
        deadline = time.time() + 60
        while time.time() < deadline:   # wait for the case's second checkpoint, then kill its worker
            try:
                if len(read_run(h5).snapshot_t) >= 2:
                    break
            except (OSError, KeyError, ValueError):
                pass
            time.sleep(0.2)
        else:
            pytest.fail("the case wrote no checkpoint within 60 s")
        for pid in client.run(os.getpid).values():
            os.kill(pid, signal.SIGKILL)
        worker.join(timeout=120)
        assert not worker.is_alive()
    row = box["rows"][0]
    assert row["status"] == "complete" and row["resumed"], row
    straight = tmp_path / "straight.json"
    straight.write_text(case["scene"].to_json())
    subprocess.run([sys.executable, "-m", "taisph.studies", "case", str(straight), str(tmp_path / "straight.h5")],
                   check=True)
    for a, b in zip(_final(tmp_path / "straight.h5"), _final(h5)):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("argv, match", [
    (["--vary", "dept=0.2,0.3"], "no parameter 'dept'"),
    (["--vary", "depth=0.2", "--vary", "depth=0.3"], "given to --vary twice"),
    (["--vary", "depth"], "NAME=V1,V2"),
    (["--vary", "depth=0.2", "--set", "length"], "--set 'length': write NAME=VALUE"),
    ([], "varies at least one parameter"),
])
def test_the_study_command_refuses_bad_input_before_anything_starts(tmp_path, argv, match):
    out = tmp_path / "s"
    p = subprocess.run([sys.executable, "-m", "taisph", "study", "hydrostatic", "--dx", "0.1", "--out", str(out),
                        *argv], capture_output=True, text=True)
    assert p.returncode == 2 and match in p.stderr, p.stderr
    assert not out.exists()


@pytest.mark.slow(seconds=40)
def test_the_study_command_runs_a_study_and_writes_its_table_charts_and_summary(tmp_path):
    out = tmp_path / "s"
    p = subprocess.run([sys.executable, "-m", "taisph", "study", "hydrostatic", "--vary", "depth=0.2,0.3",
                        "--set", "length=0.4", "--dx", "0.1", "--t-end", "0.2", "--out", str(out), "--workers", "2"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "2 cases, 2 complete" in p.stdout and "[study] 2/2 done" in p.stderr
    assert len((out / "study.csv").read_text().splitlines()) == 3
    assert "| depth0.2 | 0.2 | complete |" in (out / "summary.md").read_text()


@pytest.mark.slow(seconds=60)
def test_a_study_runs_unchanged_on_a_scheduler_and_workers_started_from_the_shell(tmp_path):
    """The README's cluster recipe on one machine: `dask scheduler` and `dask worker ADDRESS --nworkers 2
    --nthreads 1` started as their own processes, the study given --scheduler; its run files are those of the
    same cases run one by one, bit for bit."""
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen(dask + ["--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers",
                                       "2", "--nthreads", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        out = tmp_path / "s"
        p = subprocess.run([sys.executable, "-m", "taisph", "study", "hydrostatic", "--vary", "depth=0.2,0.3",
                            "--set", "length=0.4", "--dim", "2", "--dx", "0.1", "--t-end", "0.3", "--out", str(out),
                            "--scheduler", address], capture_output=True, text=True, timeout=240)
        assert p.returncode == 0, p.stderr
        assert "2 cases, 2 complete" in p.stdout
    finally:
        for proc in reversed(procs):
            proc.terminate()
            proc.wait(timeout=30)
    assert_same_as_one_by_one(tmp_path, {"depth": [0.2, 0.3]}, out)
