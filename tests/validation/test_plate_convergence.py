"""demos/plate_convergence.py: the changes between resolutions, the verdict and the input checks (the tables
themselves are made from the quick demo's run files in test_demo_plate_impact.py)."""
import importlib.util
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("plate_convergence", ROOT / "demos" / "plate_convergence.py")
conv = importlib.util.module_from_spec(spec)
spec.loader.exec_module(conv)


def rows(values, errors):
    """Rows of one figure (every figure of the table the same) at dx 0.1, 0.08, 0.05 m."""
    out = []
    for dx, v, e in zip((0.1, 0.08, 0.05), values, errors):
        r = dict(dx=dx)
        for key, err, *_ in conv.FIGURES:
            r[key], r[err] = v, e
        out.append(r)
    return out


def test_a_figure_that_settles_converges_and_one_that_keeps_growing_does_not():
    settling = rows([700.0, 680.0, 705.0], [30.0, 30.0, 30.0])   # scatter about one value
    pairs = conv.changes(settling)
    assert pairs[0]["plate_significant"]["change"] == pytest.approx(-20 / 700)
    assert pairs[1]["plate_significant"]["z"] == pytest.approx(25 / math.hypot(30, 30))
    assert set(conv.verdicts(pairs, settling).values()) == {"converging"}
    growing = rows([600.0, 700.0, 850.0], [30.0, 30.0, 30.0])   # last step 3.5 errors
    assert set(conv.verdicts(conv.changes(growing), growing).values()) == {"not converged"}
    one_wave = rows([600.0, 700.0], [math.nan, math.nan])
    assert set(conv.verdicts(conv.changes(one_wave), one_wave).values()) == {"too few"}


def test_a_trend_that_hides_each_step_inside_the_errors_is_not_converged():
    """dx^-1/2 with 8 % errors at four resolutions: every step (+10-16 %) is within two combined errors, but
    the power of dx over all four, -0.5 +- 0.16, is not 0."""
    trend = []
    for dx in (0.1, 0.08, 0.0666667, 0.05):
        r = dict(dx=dx)
        for key, err, *_ in conv.FIGURES:
            r[key] = 700.0 * (dx / 0.1) ** -0.5
            r[err] = 0.08 * r[key]
        trend.append(r)
    pairs = conv.changes(trend)
    assert all(abs(p["plate_significant"]["z"]) < 2 for p in pairs)
    assert set(conv.verdicts(pairs, trend).values()) == {"not converged"}
    assert set(conv.verdicts(pairs).values()) == {"converging"}   # the last step alone cannot tell


@pytest.mark.parametrize("argv, message", [
    (["--dx", "0.07", "0.05"], "--dx 0.07: dx=0.07 does not divide the depth 0.8 m"),
    (["--dx", "0.05"], "at least two resolutions"),
    (["--runs", "no_such.h5", "other.h5"], "no such run file"),
    (["--dx", "0.1", "0.05", "--t-end", "0"], "positive time"),
])
def test_bad_input_is_refused_before_any_run(argv, message, capsys):
    with pytest.raises(SystemExit):
        conv.parse(argv)
    assert message in capsys.readouterr().err


def test_dx_exponent_recovers_a_power_law_and_its_error():
    """Figures exactly proportional to dx^-0.5 give q = -0.5; the error of q follows the figures' errors
    (halving them halves it); two resolutions give none."""
    def law(q, rel):
        out = []
        for dx in (0.1, 0.08, 0.0666667, 0.05):
            v = 100.0 * dx ** q
            out.append(dict(dx=dx, v=v, e=rel * v))
        return out
    q, se = conv.dx_exponent(law(-0.5, 0.05), "v", "e")
    assert q == pytest.approx(-0.5, abs=1e-12) and se > 0
    assert conv.dx_exponent(law(-0.5, 0.025), "v", "e")[1] == pytest.approx(se / 2)
    assert conv.dx_exponent(law(0.0, 0.05), "v", "e")[0] == pytest.approx(0.0, abs=1e-12)
    # se from the spread of log dx: 1 / sqrt(sum w (x - mean)^2) with w = 1 / 0.05^2
    x = [math.log(d) for d in (0.1, 0.08, 0.0666667, 0.05)]
    m = sum(x) / 4
    assert se == pytest.approx(0.05 / math.sqrt(sum((xi - m) ** 2 for xi in x)))
    assert all(math.isnan(v) for v in conv.dx_exponent(law(-0.5, 0.05)[:2], "v", "e"))


def test_each_resolution_is_a_plate_impact_run_that_its_parser_accepts(tmp_path, monkeypatch):
    """--dx mode hands each dx to demos/plate_impact.py: the command it builds must parse there, with the
    corrected variant only, no renders, and the preconditioner, threads and time asked for."""
    spec2 = importlib.util.spec_from_file_location("plate_demo", ROOT / "demos" / "plate_impact.py")
    demo = importlib.util.module_from_spec(spec2)
    spec2.loader.exec_module(demo)
    calls = []
    monkeypatch.setattr(conv.subprocess, "run", lambda cmd, check: calls.append(cmd))
    a, _ = conv.parse(["--dx", "0.1", "0.08", "--t-end", "19.2", "--threads", "1", "--out", str(tmp_path)])
    path = conv.make_run(a, 0.08, tmp_path)
    assert path == tmp_path / "dx0.0800" / "corrected.h5"
    cmd = calls[0]
    assert cmd[1].endswith("plate_impact.py")
    b, _ = demo.parse(cmd[2:])
    assert (b.dx, b.t_end, b.variants, b.no_render, b.preconditioner, b.threads) == \
        (0.08, 19.2, ["corrected"], True, "multilevel", 1)
    assert Path(b.out) == tmp_path / "dx0.0800"
