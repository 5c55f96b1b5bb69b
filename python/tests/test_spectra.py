"""granhcs.spectra on one snapshot against `granhcs-gpu spectra --format json` on the same state
written as a file, and granhcs.detect against the detector inside a run."""

import json
import math

import numpy as np
import pytest

import granhcs
from conftest import cli_error


def a_state(n=200, box=10.0, seed=3):
    rng = np.random.default_rng(seed)
    return rng.uniform(0, box, (n, 3)), rng.normal(0, 1, (n, 3)), box


def test_the_spectra_are_the_cli_spectra_of_the_same_state(cli, tmp_path):
    pos, vel, box = a_state()
    s = granhcs.spectra(pos, vel, box, shells=4, method="direct")
    f = tmp_path / "state.xyz"
    f.write_text(granhcs.State(pos, vel, box).to_extxyz())
    code, out, _ = cli("spectra", f, "--shells", "4", "--method", "direct", "--format", "json")
    assert code == 0
    theirs = json.loads(out)
    for key in ("R", "P", "P_transverse", "k"):
        assert list(s[key]) == theirs[key], key
    assert s.modes_per_shell == theirs["modes_per_shell"]
    assert (s.n, s.box, s.method, s.mass) == (theirs["n"], theirs["box"], theirs["method"], 1.0)


def test_positions_outside_the_box_are_wrapped_and_mass_scales_as_its_square():
    pos, vel, box = a_state(n=100)
    a = granhcs.spectra(pos, vel, box, shells=3, method="direct")
    b = granhcs.spectra(pos + 3 * box, vel, box, shells=3, method="direct")
    np.testing.assert_allclose(a.R, b.R, rtol=1e-9)
    c = granhcs.spectra(pos, vel, box, shells=3, method="direct", mass=2.0)
    np.testing.assert_allclose(c.P, 4 * a.P, rtol=1e-12)
    # Without velocities there is no P.
    d = granhcs.spectra(pos, None, box, shells=3)
    assert d.P is None and d.P_transverse is None and len(d.R) == 3


def test_bad_input_names_the_keyword(cli, tmp_path):
    pos, vel, box = a_state(n=50)
    with pytest.raises(ValueError) as err:
        granhcs.spectra(pos, vel, box, shells=0)
    f = tmp_path / "s.xyz"
    f.write_text(granhcs.State(pos, vel, box).to_extxyz())
    _, _, stderr = cli("spectra", f, "--shells", "0")
    assert "--" + str(err.value).replace("shells=", "shells", 1) == cli_error(stderr)
    with pytest.raises(ValueError, match=r"^box=: box side -1 must be > 0"):
        granhcs.spectra(pos, vel, -1.0)
    with pytest.raises(ValueError, match=r"^box="):
        granhcs.spectra(pos, vel)
    with pytest.raises(ValueError, match=r"^method="):
        granhcs.spectra(pos, vel, box, method="fast")
    with pytest.raises(ValueError, match=r"^velocities"):
        granhcs.spectra(pos, vel[:10], box)
    with pytest.raises(ValueError, match=r"^positions"):
        granhcs.spectra(pos[:, :2], None, box)
    with pytest.raises(ValueError, match=r"^positions: no particles"):
        granhcs.spectra(np.zeros((0, 3)), None, box)


def test_detect_follows_the_papers_rule_on_a_made_up_series():
    # P(1) > P(2) from the third sample on: excited three times in a row at cpp 20, 30, 40.
    series = []
    for i, c in enumerate([0, 10, 20, 30, 40, 50]):
        p = [1.0, 2.0, 1.0, 1.0] if i < 2 else [3.0, 1.0, 1.0, 1.0]
        series.append((float(c), {"R": [1.0, 2.0, 3.0, 4.0], "P": p}))
    d = granhcs.detect(series)
    assert d.vortex.unstable is True and d.vortex.onset_cpp == 40.0 and d.vortex.shell == 1
    assert d.vortex.mean_pct_diff == pytest.approx(200.0)
    assert d.cluster.unstable is False and d.cluster.onset_cpp is None
    # cpp= for items without one; refusals.
    items = [s for _, s in series]
    assert granhcs.detect(items, cpp=[0, 10, 20, 30, 40, 50]) == d
    with pytest.raises(ValueError, match="no cpp"):
        granhcs.detect(items)
    with pytest.raises(ValueError, match="time order"):
        granhcs.detect(items, cpp=[0, 10, 5, 30, 40, 50])
    with pytest.raises(ValueError, match="no P"):
        granhcs.detect([{"R": [1, 2, 3], "P": None, "cpp": 0.0}])


def test_detect_over_a_runs_time_series_gives_the_runs_verdicts():
    r = granhcs.run(backend="edmd", e=0.25, phi=0.1, n=300, cpp=60, seed=2, progress=False)
    ts = r.timeseries
    series = [
        (ts["cpp"][i], {"R": [ts[f"R{s}"][i] for s in range(1, 5)], "P": [ts[f"P{s}"][i] for s in range(1, 5)]})
        for i in range(len(ts["cpp"]))
    ]
    d = granhcs.detect(series)
    keys = ("unstable", "onset_cpp", "mean_pct_diff", "shell")
    for mode in ("vortex", "cluster"):
        assert {k: d[mode][k] for k in keys} == {k: r[mode][k] for k in keys}, mode
