"""granhcs.run against `granhcs-gpu run`: the same result keys and numbers, the same files with
out=, the same refusals naming the keyword; callbacks, the iterator, Ctrl-C, the GIL."""

import _thread
import os
import threading
import time

import numpy as np
import pytest

import granhcs
from conftest import cli_error, load

SMALL = dict(backend="edmd", e=0.4, phi=0.05, n=200, cpp=30, seed=5, progress=False)


def test_a_run_returns_result_json_keys_time_series_and_the_final_state(cli, tmp_path):
    r = granhcs.run(**SMALL)
    assert r.written == []
    code, _, stderr = cli("run", "--backend", "edmd", "--e", "0.4", "--phi", "0.05", "--n", "200", "--cpp", "30", "--seed", "5", "--out", tmp_path)
    assert code == 0, stderr
    theirs = load(tmp_path / "result.json")
    mine = {k: v for k, v in r.items() if k not in ("timeseries", "state", "verdict", "lines", "written")}
    assert list(mine) == list(theirs)
    # edmd is exact: the same seed gives the same collisions, times and verdicts.
    for key in ("n", "cpp_reached", "collisions", "melt_collisions", "time", "vortex", "cluster", "haff_rate_measured", "scene", "collapsed"):
        assert mine[key] == theirs[key], key
    ts = r.timeseries
    header = (tmp_path / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert list(ts) == header
    csv = np.genfromtxt(tmp_path / "timeseries.csv", delimiter=",", skip_header=1)
    np.testing.assert_array_equal(ts["cpp"], csv[:, 0])
    np.testing.assert_array_equal(ts["temperature"], csv[:, 2])
    assert ts["cpp"][0] == 0 and ts["cpp"][-1] >= 30 and len(ts["cpp"]) == 4
    assert r.state.n == 200 and r.state.positions.shape == (200, 3)
    # Rescaled to T0 every cpp, cooled since the last rescaling.
    assert 0.5 < r.state.temperature <= 1.0 + 1e-9
    assert r.verdict and r.cpp_reached >= 30


def test_out_writes_what_the_cli_writes(tmp_path):
    r = granhcs.run(out=tmp_path / "o", **SMALL)
    files = sorted(os.listdir(tmp_path / "o"))
    assert "result.json" in files and "timeseries.csv" in files
    assert load(tmp_path / "o" / "result.json")["collisions"] == r.collisions
    assert any(w.endswith("result.json") for w in r.written)
    # The folder guard: a second run into it is refused, as the CLI refuses it; force= replaces.
    with pytest.raises(ValueError, match=r"^out=: "):
        granhcs.run(out=tmp_path / "o", **SMALL)
    granhcs.run(out=tmp_path / "o", force=True, **SMALL)


@pytest.mark.parametrize(
    "kwargs, expected, cli_args",
    [
        (dict(n=0), "n=: 0 particles: at least 2 are needed", ["--n", "0"]),
        (
            dict(replicas=2),
            "replicas=: needs out=DIR for DIR/replica-000/… and DIR/replicas.jsonl",
            ["--replicas", "2"],
        ),
        (
            dict(force=True),
            "force=True: replaces the out= folder whole, and no out= was given: drop force=True or give out=DIR",
            ["--force"],
        ),
        (dict(e=1.5), "e=: restitution 1.5 is outside the allowed range (0, 1]", ["--e", "1.5"]),
        (
            dict(cpp=5),
            "cpp=: cpp=5 is shorter than one sample interval (sample_every=10, the default or the scene's): the only sample would be the one at cpp 0, and a verdict needs more; give sample_every=5 or less, or a longer cpp=",
            ["--cpp", "5"],
        ),
    ],
)
def test_refusals_are_the_clis_naming_the_keyword(cli, kwargs, expected, cli_args):
    with pytest.raises(ValueError) as err:
        granhcs.run(backend="edmd", progress=False, **kwargs)
    assert str(err.value) == expected
    # The CLI says the same reason with its options: the keyword table undone gives its line.
    _, _, stderr = cli("run", "--backend", "edmd", *cli_args)
    theirs = cli_error(stderr)
    undone = (
        expected.replace("force=True", "--force")
        .replace("out=DIR", "--out DIR")
        .replace("out=", "--out")
        .replace("sample_every=", "--sample-every ")
        .replace("cpp=5", "--cpp 5")
        .replace("cpp=", "--cpp")
    )
    for k in ("n", "replicas", "e"):
        undone = undone.replace(f"{k}=:", f"--{k}:")
    assert undone == theirs


def test_keywords_clap_refuses_are_named_as_typed():
    with pytest.raises(ValueError, match=r"unexpected argument 'foo=' found"):
        granhcs.run(foo=1, progress=False)
    with pytest.raises(ValueError, match=r"'n=<N>' cannot be used with 'l_over_d=<L_OVER_D>'"):
        granhcs.run(n=100, l_over_d=8, progress=False)
    with pytest.raises(ValueError, match=r"backend="):
        granhcs.run(backend="warp", progress=False)


def test_observe_sees_every_sample_and_progress_is_called():
    seen, ticks = [], []
    r = granhcs.run(observe=seen.append, **{**SMALL, "progress": lambda c, t, rate: ticks.append((c, t))})
    assert [s["cpp"] for s in seen] == list(r.timeseries["cpp"])
    assert [s["temperature"] for s in seen] == list(r.timeseries["temperature"])
    assert ticks and ticks[-1][1] == 30


def test_an_exception_in_observe_stops_the_run_and_leaves_what_the_cli_leaves(tmp_path):
    def stop(sample):
        if sample["cpp"] >= 10:
            raise RuntimeError("enough")

    with pytest.raises(RuntimeError, match="enough"):
        granhcs.run(out=tmp_path, observe=stop, **SMALL)
    assert not (tmp_path / "result.json").exists()
    rows = (tmp_path / "timeseries.csv").read_text().splitlines()
    assert len(rows) >= 2  # the header and the samples before the stop


def test_ctrl_c_stops_the_run_with_keyboard_interrupt(tmp_path):
    def interrupt(sample):
        if sample["cpp"] >= 10:
            _thread.interrupt_main()  # a SIGINT as Ctrl-C sends it, seen at the next sample

    with pytest.raises(KeyboardInterrupt):
        granhcs.run(out=tmp_path, observe=interrupt, **SMALL)
    assert not (tmp_path / "result.json").exists()
    assert (tmp_path / "timeseries.csv").exists()


def test_run_iter_yields_the_samples_then_holds_the_result():
    it = granhcs.run_iter(**SMALL)
    samples = list(it)
    assert it.result is not None
    assert [s["cpp"] for s in samples] == list(it.result.timeseries["cpp"])
    # Stopped part way: the run ends at its next sample.
    it = granhcs.run_iter(**{**SMALL, "cpp": 200})
    next(it)
    it.close()
    assert it.result is None


def test_the_gil_is_released_while_the_engine_runs():
    count = [0]
    done = threading.Event()

    def spin():
        while not done.is_set():
            count[0] += 1
            time.sleep(0.001)

    t = threading.Thread(target=spin)
    t.start()
    started = time.perf_counter()
    granhcs.run(**{**SMALL, "n": 300, "cpp": 100, "no_spectra": True})
    wall = time.perf_counter() - started
    done.set()
    t.join()
    # A thread that sleeps 1 ms per loop runs hundreds of times a second when the GIL is free.
    assert count[0] > 20 * wall, (count[0], wall)


def test_replicas_give_one_result_each(tmp_path):
    rs = granhcs.run(replicas=2, out=tmp_path, **SMALL)
    assert [r.seed for r in rs] == [5, 6]
    assert (tmp_path / "replicas.jsonl").read_text().count("\n") == 2


def test_a_scene_file_with_keywords_over_it(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text("e = 0.4\nphi = 0.05\nn = 150\ncpp = 20\nseed = 9\n")
    r = granhcs.run(scene, backend="edmd", progress=False)
    assert (r.n, r.seed, r.cpp_reached >= 20) == (150, 9, True)
    r = granhcs.run(scene, backend="edmd", progress=False, seed=4)
    assert r.seed == 4
    with pytest.raises(ValueError, match=r"cannot read the scene file"):
        granhcs.run(tmp_path / "missing.toml", progress=False)
    assert granhcs.__version__ and isinstance(granhcs.has_gpu(), bool)


def test_progress_is_a_tqdm_bar_when_tqdm_is_installed(capsys):
    pytest.importorskip("tqdm")
    granhcs.run(**{**SMALL, "progress": None})
    assert "cpp" in capsys.readouterr().err
    granhcs.run(**SMALL)  # progress=False: no bar
    assert capsys.readouterr().err == ""
