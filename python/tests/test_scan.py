"""granhcs.scan and granhcs.load_scan against `granhcs-gpu scan`: the same folder and report,
resumed when run again, the same refusals naming the keyword; the folder as arrays or frames."""

import json

import numpy as np
import pytest

import granhcs
from conftest import cli_error, load

GRID = dict(e=0.25, phi=0.1, l_over_d=[9, 10], replicas=2, cpp=30, progress=False)


def test_a_scan_writes_the_clis_folder_and_returns_its_report(cli, tmp_path):
    s = granhcs.scan(tmp_path / "py", **GRID)
    code, _, stderr = cli("scan", "--e", "0.25", "--phi", "0.1", "--l-over-d", "9,10", "--replicas", "2", "--cpp", "30", "--out", tmp_path / "cli")
    assert code == 0, stderr
    mine, theirs = load(tmp_path / "py" / "report.json"), load(tmp_path / "cli" / "report.json")
    # The same plan gives the same replicas (edmd is exact), hence the same points.
    assert mine["points"] == theirs["points"]
    assert dict(s.report) == mine
    assert s.markdown == (tmp_path / "py" / "report.md").read_text()
    assert any(f.endswith("replicas.jsonl") for f in s.files)
    assert len(s.replicas) == 4
    lines = [json.loads(l) for l in (tmp_path / "py" / "replicas.jsonl").read_text().splitlines()]
    assert sorted(s.replicas["seed"].tolist()) == sorted(l["seed"] for l in lines)
    assert s.replicas["seed"].dtype == np.uint64 or s.replicas["seed"].dtype == np.int64
    assert set(s.points["mode"]) == {"vortex", "cluster"}
    assert len(s.fractions) == 4  # 2 sizes × 2 modes


def test_running_it_again_resumes_and_runs_nothing_new(tmp_path):
    granhcs.scan(tmp_path, **GRID)
    before = (tmp_path / "replicas.jsonl").read_text()
    # The same plan again runs nothing; more replicas need extend=, as --extend in the CLI.
    same = granhcs.scan(tmp_path, **GRID)
    assert (tmp_path / "replicas.jsonl").read_text() == before and len(same.replicas) == 4
    with pytest.raises(ValueError, match=r"^replicas=: .*add extend="):
        granhcs.scan(tmp_path, **{**GRID, "replicas": 3})
    again = granhcs.scan(tmp_path, **{**GRID, "replicas": 3, "extend": True})
    after = (tmp_path / "replicas.jsonl").read_text()
    assert after.startswith(before) and after.count("\n") == 6
    assert len(again.replicas) == 6


def test_refusals_are_the_clis_naming_the_keyword(cli, tmp_path):
    with pytest.raises(ValueError) as err:
        granhcs.scan(tmp_path / "a", **{**GRID, "replicas": 0})
    assert str(err.value) == "replicas=: must be at least 1"
    _, _, stderr = cli("scan", "--out", tmp_path / "b", "--replicas", "0")
    assert cli_error(stderr) == "--replicas: must be at least 1"
    with pytest.raises(ValueError, match=r"preset="):
        granhcs.scan(tmp_path / "c", preset="paper-fig9", progress=False)
    # A run's folder is not a scan's.
    granhcs.run(backend="edmd", n=100, cpp=20, out=tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match=r"^out=: "):
        granhcs.scan(tmp_path / "run", **GRID)


def test_load_scan_reads_a_folder_as_arrays_or_frames(tmp_path):
    granhcs.scan(tmp_path, **GRID)
    s = granhcs.load_scan(tmp_path, frames=False)
    assert isinstance(s.points["critical"], np.ndarray)
    assert s.points["theory_standard"].dtype == float
    assert list(s.brackets.keys()) == ["e", "phi", "mode", "lower", "upper", "critical", "status"]
    assert "fit_l_half" in s.fits.keys()
    assert s.replicas["vortex_unstable"].dtype == bool
    assert np.all(s.fractions["of"] == 2)
    with pytest.raises(ValueError, match=r"^folder=: .* not a scan folder"):
        granhcs.load_scan(tmp_path / "nothing")
    pd = pytest.importorskip("pandas")
    f = granhcs.load_scan(tmp_path, frames=True)
    assert isinstance(f.points, pd.DataFrame) and len(f.points) == 2
