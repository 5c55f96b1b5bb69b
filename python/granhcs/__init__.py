"""granhcs: freely cooling granular gases from Python.

The same library as the ``granhcs-gpu`` command line (kinetic theory, the edmd / dem-cpu /
dem-gpu engines, replica scans, the paper's instability detector), called in process:

- :func:`theory` -- the rows of ``granhcs-gpu theory --format json``;
- :func:`run` / :func:`run_iter` -- one simulation, as ``granhcs-gpu run``;
- :func:`scan` / :func:`load_scan` -- replica scans and their folders, as ``granhcs-gpu scan``;
- :func:`spectra` / :func:`detect` -- the spectra of one snapshot and the detector over a time
  series, for any trajectory (LAMMPS, HOOMD-blue, ...);
- :class:`State` -- a particle state, with the ASE round trip in memory.

Units are the program's: lengths in particle diameters d, masses in particle masses m,
temperatures in the initial temperature T0 (velocities in sqrt(T0/m)), time in d/sqrt(T0/m),
run lengths in collisions per particle (cpp). A cubic periodic box is given by its side L (in d).

Keywords are the CLI's options with ``_`` for ``-`` (``l_over_d=`` is ``--l-over-d``,
``from_=`` is ``--from``); a bad one raises :class:`ValueError` with the CLI's reason, naming the
keyword. See docs/python.md.
"""

from __future__ import annotations

import json
import math
import os
import queue
import tempfile
import threading
import warnings
from typing import Any, Callable, Iterable, Iterator, Optional

import numpy as np

from . import _native

__all__ = [
    "theory",
    "run",
    "run_iter",
    "scan",
    "load_scan",
    "spectra",
    "detect",
    "State",
    "Record",
    "Table",
    "Theory",
    "RunResult",
    "Spectra",
    "Detection",
    "Scan",
    "has_gpu",
    "__version__",
]

__version__, GIT_REV = _native.version()


def has_gpu() -> bool:
    """Whether this build has the ``gpu`` feature (the dem-gpu engine through wgpu)."""
    return _native.has_gpu()


# --------------------------------------------------------------------------------------------
# Keywords as the command line they stand for


def _text(value: Any) -> str:
    """A keyword's value as the CLI reads it: numbers in their shortest round-trip form, lists
    and arrays as comma lists, paths as paths, strings (ranges such as "0.05:0.15:0.05") as
    given."""
    if isinstance(value, (str, bytes)):
        return value.decode() if isinstance(value, bytes) else value
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (list, tuple, np.ndarray)):
        return ",".join(_text(v) for v in np.asarray(value, dtype=object).ravel())
    return str(value)


def _argv(command: str, options: dict) -> list:
    items = []
    for key, value in options.items():
        if value is None:
            continue
        if isinstance(value, (bool, np.bool_)):
            items.append((key, bool(value)))
        else:
            items.append((key, _text(value)))
    return _native.argv(command, items)


def _warn(lines: Iterable[str]) -> None:
    for line in lines:
        warnings.warn(line.removeprefix("warning: "), stacklevel=3)


# --------------------------------------------------------------------------------------------
# Plain containers


class Record(dict):
    """A JSON object with its keys also as attributes (``r.cpp_reached`` is ``r["cpp_reached"]``);
    nested objects are Records too. The keys are those of docs/output-contract.md, unrenamed."""

    def __init__(self, data: dict = ()):
        super().__init__()
        for k, v in dict(data).items():
            self[k] = _wrap(v)

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    def __dir__(self):
        return list(super().__dir__()) + [k for k in self if k.isidentifier()]


def _wrap(v: Any) -> Any:
    if isinstance(v, dict) and not isinstance(v, Record):
        return Record(v)
    if isinstance(v, list):
        return [_wrap(x) for x in v]
    return v


def _column(values: list) -> np.ndarray:
    """A column as numpy: integers as int64 (uint64 for seeds past 2⁶³), other numbers as
    float64 (null → nan), booleans as bool, else objects."""
    if values and all(isinstance(v, bool) for v in values):
        return np.array(values, dtype=bool)
    if values and all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        for dtype in (np.int64, np.uint64):
            try:
                return np.array(values, dtype=dtype)
            except OverflowError:
                pass
        return np.array(values, dtype=object)
    if all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in values):
        return np.array([math.nan if v is None else float(v) for v in values], dtype=float)
    return np.array(values, dtype=object)


class Table:
    """Named columns of equal length as numpy arrays (``t["l_vortex"]``), in the order the
    program writes them; ``t.rows`` the same as dicts; ``t.to_pandas()`` a DataFrame."""

    def __init__(self, rows: list, columns: Optional[list] = None):
        self.rows = [Record(r) for r in rows]
        if columns is None:
            columns = []
            for r in rows:
                for k in r:
                    if k not in columns:
                        columns.append(k)
        self.columns = list(columns)
        self._arrays = {c: _column([r.get(c) for r in rows]) for c in self.columns}

    def __getitem__(self, key: str) -> np.ndarray:
        return self._arrays[key]

    def __contains__(self, key: str) -> bool:
        return key in self._arrays

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[Record]:
        return iter(self.rows)

    def keys(self) -> list:
        return list(self.columns)

    def to_pandas(self):
        """A pandas DataFrame of the table (needs pandas)."""
        import pandas as pd

        return pd.DataFrame({c: self._arrays[c] for c in self.columns})

    def __repr__(self) -> str:
        return f"Table({len(self)} rows: {', '.join(self.columns)})"


# --------------------------------------------------------------------------------------------
# theory


class Theory(Table):
    """The rows of ``granhcs-gpu theory --format json``: one per (e, φ, variant) with e outermost,
    then φ, then the variant (standard before modified), and per cooling rate when given.
    Columns e, phi, sonine, chi, a2, zeta0, eta, kappa, mu, cp, g, l_vortex, l_cluster (in d;
    nan where stable at every L), haff_rate (−d ln T/d cpp), then the extras."""


def theory(
    e: Any = (0.25, 0.4),
    phi: Any = "0.05:0.15:0.05",
    sonine: str = "both",
    k: Any = None,
    cooling_rate: Any = None,
    *,
    l_over_d: Optional[float] = None,
    zeta_scope: Optional[str] = None,
) -> Theory:
    """Kinetic theory at every (e, φ): transport coefficients, critical lengths L_vortex/d and
    L_cluster/d, growth rates.

    e, phi: a number, a sequence or numpy array, or the CLI's range text "start:stop:step"
    (e in (0, 1], φ in (0, 0.494)). sonine: "standard", "modified" or "both".
    k: wavenumbers in units of 2π/L (needs ``l_over_d``, L in d): adds ``growth_rates`` per
    collision per particle. cooling_rate: measured −d ln T/d cpp (each > 0): ζ0* scaled to it.
    Bad values raise ValueError naming the keyword; φ above 0.3 warns, as the CLI does."""
    argv = _argv(
        "theory",
        {
            "e": e,
            "phi": phi,
            "sonine": sonine,
            "k": k,
            "l_over_d": l_over_d,
            "cooling_rate": cooling_rate,
            "zeta_scope": zeta_scope,
        },
    )
    text, warns = _native.theory(argv)
    _warn(warns)
    return Theory(json.loads(text))


# --------------------------------------------------------------------------------------------
# State and the ASE round trip


def _vectors(a: Any, what: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{what}: shape {arr.shape}, not (N, 3)")
    return arr


def _from_bytes(b: Optional[bytes]) -> Optional[np.ndarray]:
    if b is None:
        return None
    return np.frombuffer(b, dtype="<f8").reshape(-1, 3).copy()


class State:
    """N unit spheres (d = 1, m = 1) in a periodic cube of side ``box`` (in d): ``positions``
    (N, 3) in d, wrapped into [0, L); ``velocities`` (N, 3) in sqrt(T0/m)."""

    def __init__(self, positions: Any, velocities: Any = None, box: float = 1.0):
        self.positions = _vectors(positions, "positions")
        self.velocities = (
            np.zeros_like(self.positions)
            if velocities is None
            else _vectors(velocities, "velocities")
        )
        if self.velocities.shape != self.positions.shape:
            raise ValueError(
                f"velocities: shape {self.velocities.shape}, and positions has {self.positions.shape}"
            )
        self.box = float(box)
        self.time: Optional[float] = None
        self.cpp: Optional[float] = None

    @property
    def n(self) -> int:
        """Number of particles."""
        return len(self.positions)

    @property
    def phi(self) -> float:
        """Solids fraction φ = Nπd³/(6L³)."""
        return self.n * math.pi / (6.0 * self.box**3)

    @property
    def temperature(self) -> float:
        """Granular temperature m⟨V²⟩/3 (V relative to the mean velocity), in T0."""
        v = self.velocities - self.velocities.mean(axis=0)
        return float((v * v).sum() / (3.0 * self.n))

    def to_extxyz(self) -> str:
        """The state as the program's extended XYZ (species X, m = 1, radius ½), the text its
        dumps hold."""
        return _native.write_extxyz(
            self.positions.tobytes(), self.velocities.tobytes(), self.box, self.time, self.cpp
        )

    @classmethod
    def from_extxyz(cls, text: str, name: str = "<text>") -> "State":
        """A state from extended-XYZ text, read as ``spectra`` and ``run --from`` read files
        (ours, ASE's, OVITO's): the box must be a cube; velocities from a velocity column or
        momenta / masses; masses must be equal (not kept: the program's particles have m = 1)."""
        n, box, pos, vel, _mass, time, cpp, notes = _native.read_extxyz(text, name)
        for note in notes:
            warnings.warn(note, stacklevel=2)
        s = cls(_from_bytes(pos), _from_bytes(vel), box)
        s.time, s.cpp = time, cpp
        return s

    @classmethod
    def from_ase(cls, atoms) -> "State":
        """A state from an ``ase.Atoms`` (cubic periodic cell; lengths taken as d, velocities
        ``atoms.get_velocities()`` as sqrt(T0/m)): read by the program's extended-XYZ reader
        from the text of the atoms' cell, species, positions, momenta and masses written at full
        precision, so it is read (and refused) exactly as the file ASE would write, without
        ASE's eight decimals."""
        cell = np.asarray(atoms.cell.array, dtype=float)
        if not cell.any():
            raise ValueError("atoms: no cell: a periodic cubic cell (in d) is needed")
        num = lambda x: repr(float(x))  # noqa: E731
        symbols = atoms.get_chemical_symbols()
        pos = atoms.get_positions()
        masses = atoms.get_masses()
        props = "species:S:1:pos:R:3"
        momenta = atoms.get_momenta() if atoms.has("momenta") else None
        if momenta is not None:
            props += ":momenta:R:3"
        props += ":masses:R:1"
        lines = [
            str(len(atoms)),
            f'Lattice="{" ".join(num(x) for x in cell.ravel())}" Properties={props} pbc="T T T"',
        ]
        for i in range(len(atoms)):
            cols = [symbols[i], *(num(x) for x in pos[i])]
            if momenta is not None:
                cols += [num(x) for x in momenta[i]]
            cols.append(num(masses[i]))
            lines.append(" ".join(cols))
        return cls.from_extxyz("\n".join(lines) + "\n", "atoms")

    def to_ase(self):
        """An ``ase.Atoms`` (species X, masses 1, cubic periodic cell of side L, velocities set):
        what ASE reads from the program's dumps, built in memory."""
        import io

        import ase.io

        return ase.io.read(io.StringIO(self.to_extxyz()), format="extxyz")

    def __repr__(self) -> str:
        return f"State(n={self.n}, box={self.box}, phi={self.phi:.4g})"


# --------------------------------------------------------------------------------------------
# spectra and the detector


class Spectra(Record):
    """The shell spectra of one state, as ``granhcs-gpu spectra --format json``: ``R``, ``P``,
    ``P_transverse`` (numpy arrays over shells s = 1..S; P and P_transverse None without
    velocities), ``k`` (2πs/L, in 1/d), ``modes_per_shell``, ``n``, ``box``, ``mass``, ``method``,
    and ``cpp`` when given (for :func:`detect`)."""


def spectra(
    positions: Any,
    velocities: Any = None,
    box: float = None,
    shells: int = 8,
    method: str = "auto",
    mass: float = 1.0,
    cpp: Optional[float] = None,
) -> Spectra:
    """R(s), P(s), P⊥(s) of one snapshot: positions (N, 3) in d, velocities (N, 3) in
    sqrt(T0/m) or None, a cubic box of side ``box`` (in d). ``shells`` 1..=MAX as the CLI's
    --shells, ``method`` "auto", "direct" or "mesh", ``mass`` the particles' mass (the sums scale
    with m²). ``cpp`` is kept for :func:`detect`."""
    if box is None:
        raise ValueError("box=: the cube's side L (in d) is needed")
    pos = _vectors(positions, "positions")
    vel = None if velocities is None else _vectors(velocities, "velocities").tobytes()
    out = json.loads(
        _native.spectra(pos.tobytes(), vel, float(box), int(shells), str(method), float(mass))
    )
    for key in ("R", "P", "P_transverse", "k"):
        if out[key] is not None:
            out[key] = np.array(out[key], dtype=float)
    s = Spectra(out)
    s["cpp"] = None if cpp is None else float(cpp)
    return s


class Detection(Record):
    """The detector's verdicts, as result.json's ``vortex`` and ``cluster``: each with
    ``unstable``, ``onset_cpp``, ``mean_pct_diff``, ``shell``."""


def detect(spectra_series: Iterable, cpp: Any = None) -> Detection:
    """The paper's detector over a time series of spectra, fed in order as a run feeds it:
    vortices from P(1) > P(2), clusters from R(1) > R(2) or R(2) > R(3), each after three
    consecutive excited samples.

    ``spectra_series``: :class:`Spectra` (or dicts with ``R`` and ``P``) or ``(cpp, spectra)``
    pairs; ``cpp``: the samples' cpp when the items do not carry it (increasing)."""
    items = list(spectra_series)
    cpps, rs, ps = [], [], []
    for i, item in enumerate(items):
        c = None
        if isinstance(item, tuple) and len(item) == 2:
            c, item = item
        elif isinstance(item, dict):
            c = item.get("cpp")
        if cpp is not None:
            c = np.asarray(cpp, dtype=float)[i]
        if c is None:
            raise ValueError(
                f"spectra_series: sample {i} has no cpp: give cpp= or spectra(..., cpp=)"
            )
        if item.get("P") is None:
            raise ValueError(
                f"spectra_series: sample {i} has no P (spectra without velocities): the vortex detector needs it"
            )
        cpps.append(float(c))
        rs.append([float(x) for x in item["R"]])
        ps.append([float(x) for x in item["P"]])
    if cpp is not None and len(np.asarray(cpp)) != len(items):
        raise ValueError(f"cpp=: {len(np.asarray(cpp))} values for {len(items)} samples")
    return Detection(json.loads(_native.detect(cpps, rs, ps)))


# --------------------------------------------------------------------------------------------
# run


class RunResult(Record):
    """One run: every key of result.json as an attribute (``cpp_reached``, ``collapsed``,
    ``vortex``, ``cluster``, ``scene``, ...), plus

    - ``timeseries``: the columns of timeseries.csv as numpy arrays (``cpp``, ``time``,
      ``temperature`` (physical, in T0), ``a2``, ``R1``..``P4``, ...);
    - ``state``: the final :class:`State` (velocities rescaled to T ≈ T0);
    - ``verdict``: the CLI's verdict in words; ``lines``: its status lines;
      ``written``: the files written (empty without ``out=``)."""


def _progress_callback(progress: Any):
    """(callback, close) for progress=: None/True: tqdm when installed; False: none; a
    callable: itself."""
    if progress is False:
        return None, lambda: None
    if callable(progress):
        return progress, lambda: None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None, lambda: None
    bar = {}

    def update(cpp: float, target: float, rate: float) -> None:
        if "bar" not in bar:
            bar["bar"] = tqdm(total=target, unit="cpp", leave=False)
        b = bar["bar"]
        b.n = min(cpp, target)
        b.set_postfix_str(f"{rate:.2e} collisions/s", refresh=False)
        b.refresh()

    def close() -> None:
        if "bar" in bar:
            bar["bar"].close()

    return update, close


def run(
    scene: Any = None,
    *,
    observe: Optional[Callable[[dict], None]] = None,
    progress: Any = None,
    start: Optional[State] = None,
    verbose: bool = False,
    **options: Any,
):
    """One simulation, as ``granhcs-gpu run [SCENE] --option value ...``.

    Every option of the CLI is a keyword (``backend``, ``e``, ``phi``, ``n``, ``l_over_d``,
    ``cpp``, ``sample_every``, ``seed``, ``out``, ``force``, ``from_``, ``dump_every``,
    ``pictures``, ``tc``, ``no_spectra``, ``melt_cpp``, ``softness``, ``steps_per_contact``,
    ``precision``, ``adapter``, ``max_neighbours``, ``replicas``, ...), checked by the same code
    with the same refusals (ValueError naming the keyword). Without ``out=`` nothing is written.

    ``start``: a :class:`State` to start from (as ``from_=`` a dump of it: no melt).
    ``observe(sample)``: called at every sample with a dict (replica, index, cpp, time,
    temperature, a2, collisions, ln_time, ln_temperature). ``progress``: a tqdm bar when tqdm is
    installed (None), off (False) or ``callable(cpp, target_cpp, collisions_per_s)``.
    ``verbose``: print the CLI's status lines and verdict.

    The GIL is released while the engines run; Ctrl-C (or an exception in a callback) stops
    the run at the next sample and is raised here, leaving in ``out`` what the CLI leaves
    (timeseries.csv up to that sample, no result.json).

    Returns a :class:`RunResult`, or a list of them with ``replicas`` > 1."""
    tmp = None
    try:
        if start is not None:
            if options.get("from_") is not None:
                raise ValueError("start=: give start= or from_=, not both")
            tmp = tempfile.NamedTemporaryFile("w", suffix=".xyz", delete=False)
            tmp.write(start.to_extxyz())
            tmp.close()
            options["from_"] = tmp.name
        opts = dict(options)
        if scene is not None:
            opts["scene"] = scene
        argv = _argv("run", opts)
        callback, close = _progress_callback(progress)
        try:
            lines, warns, replicas, written = _native.run(argv, observe, callback)
        finally:
            close()
    finally:
        if tmp is not None:
            os.unlink(tmp.name)
    _warn(warns)
    results = []
    for text, verdict, columns, rows, box, pos, vel in replicas:
        r = RunResult(json.loads(text))
        data = np.frombuffer(rows, dtype="<f8").reshape(-1, len(columns))
        r["timeseries"] = Record({c: data[:, i].copy() for i, c in enumerate(columns)})
        r["state"] = State(_from_bytes(pos), _from_bytes(vel), box)
        r["verdict"] = verdict
        r["lines"] = list(lines)
        r["written"] = list(written)
        results.append(r)
    if verbose:
        for line in lines:
            print(line)
        for r in results:
            print(f"verdict: {r.verdict}")
    return results[0] if len(results) == 1 else results


class run_iter:
    """:func:`run` as an iterator over its samples (dicts as ``observe`` gets them), for live
    plots: ``it = granhcs.run_iter(n=300, cpp=50); for s in it: ...; it.result``. The run goes
    on a thread (the GIL is released while engines run); Ctrl-C while iterating stops it."""

    def __init__(self, scene: Any = None, **options: Any):
        self.result = None
        self._queue: "queue.Queue" = queue.Queue()
        self._stop = threading.Event()
        self._error: Optional[BaseException] = None
        self._done = object()
        options.setdefault("progress", False)

        def observe(sample: dict) -> None:
            if self._stop.is_set():
                raise KeyboardInterrupt("run_iter stopped")
            self._queue.put(sample)

        def work() -> None:
            try:
                self.result = run(scene, observe=observe, **options)
            except BaseException as e:  # handed to the iterating thread
                self._error = e
            finally:
                self._queue.put(self._done)

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()

    def __iter__(self) -> "run_iter":
        return self

    def __next__(self) -> dict:
        try:
            item = self._queue.get()
        except KeyboardInterrupt:
            self.close()
            raise
        if item is self._done:
            self._thread.join()
            if self._error is not None:
                raise self._error
            raise StopIteration
        return item

    def close(self) -> None:
        """Stop the run at its next sample and wait for it."""
        self._stop.set()
        self._thread.join()


# --------------------------------------------------------------------------------------------
# scan and its folders


class Scan:
    """A scan folder read back: ``report`` (report.json as a :class:`Record`), and tables
    (numpy columns, or pandas DataFrames with ``frames=True``):

    - ``replicas``: one row per replicas.jsonl line (e, phi, l_over_d, replica, seed, n,
      collapsed, cpp_reached, vortex_unstable, vortex_onset_cpp, cluster_unstable, ...);
    - ``points``: one row per (e, φ, mode) of the report: the bracket ``lower``/``upper`` and
      ``critical`` (d), ``status``, the theories ``theory_standard``/``theory_modified`` (d), the
      logistic L½ fit ``fit_l_half``, ``fit_l_half_lower95``, ``fit_l_half_upper95``,
      ``fit_width`` (d), ``replicas``;
    - ``fractions``: one row per (e, φ, mode, L/d): ``unstable`` of ``of``, ``ci95_lower``,
      ``ci95_upper``;
    - ``brackets`` and ``fits``: the points' bracket and fit columns alone.

    ``markdown`` (report.md) and ``files`` are set when :func:`scan` made it."""

    def __init__(self, folder: Any, frames: Optional[bool] = None):
        self.folder = os.fspath(folder)
        report_path = os.path.join(self.folder, "report.json")
        lines_path = os.path.join(self.folder, "replicas.jsonl")
        if not os.path.isfile(report_path) and not os.path.isfile(lines_path):
            raise ValueError(
                f"folder=: '{self.folder}' holds neither report.json nor replicas.jsonl: not a scan folder"
            )
        self.report = Record(_read_json(report_path)) if os.path.isfile(report_path) else None
        lines = []
        if os.path.isfile(lines_path):
            with open(lines_path) as f:
                lines = [json.loads(l) for l in f if l.strip()]
        md = os.path.join(self.folder, "report.md")
        self.markdown = open(md).read() if os.path.isfile(md) else None
        self.files: list = []
        if frames is None:
            try:
                import pandas  # noqa: F401

                frames = True
            except ImportError:
                frames = False
        conv = (lambda t: t.to_pandas()) if frames else (lambda t: t)
        self.replicas = conv(Table([_flatten_line(l) for l in lines]))
        points = (self.report or {}).get("points", [])
        self.points = conv(Table([_point_row(p) for p in points]))
        self.fractions = conv(
            Table(
                [
                    {
                        "e": p["e"],
                        "phi": p["phi"],
                        "mode": p["mode"],
                        "l_over_d": f["l_over_d"],
                        "unstable": f["unstable"],
                        "of": f["of"],
                        "ci95_lower": f["ci95"][0],
                        "ci95_upper": f["ci95"][1],
                        "excluded": f["excluded"],
                        "complete": f["complete"],
                    }
                    for p in points
                    for f in p.get("fractions", [])
                ],
                [
                    "e",
                    "phi",
                    "mode",
                    "l_over_d",
                    "unstable",
                    "of",
                    "ci95_lower",
                    "ci95_upper",
                    "excluded",
                    "complete",
                ],
            )
        )
        rows = [_point_row(p) for p in points]
        keep = lambda names: Table(  # noqa: E731
            [{k: r[k] for k in names} for r in rows], names
        )
        self.brackets = conv(keep(["e", "phi", "mode", "lower", "upper", "critical", "status"]))
        self.fits = conv(
            keep(
                [
                    "e",
                    "phi",
                    "mode",
                    "fit_l_half",
                    "fit_l_half_lower95",
                    "fit_l_half_upper95",
                    "fit_width",
                ]
            )
        )

    def __repr__(self) -> str:
        return f"Scan({self.folder!r}: {len(self.replicas)} replicas, {len(self.points)} points)"


def _read_json(path: str) -> dict:
    with open(path) as f:
        return json.load(f)


def _flatten_line(line: dict) -> dict:
    row = {}
    for k, v in line.items():
        if isinstance(v, dict):
            if k in ("vortex", "cluster"):
                for kk, vv in v.items():
                    row[f"{k}_{kk}"] = vv
        elif not isinstance(v, list):
            row[k] = v
    return row


def _point_row(p: dict) -> dict:
    fit = p.get("fit") or {}
    theory_ = p.get("theory") or {}
    return {
        "e": p["e"],
        "phi": p["phi"],
        "mode": p["mode"],
        "lower": p.get("lower"),
        "upper": p.get("upper"),
        "critical": p.get("critical"),
        "status": p.get("status"),
        "theory_standard": theory_.get("standard"),
        "theory_modified": theory_.get("modified"),
        "fit_l_half": fit.get("l_half"),
        "fit_l_half_lower95": fit.get("l_half_lower95"),
        "fit_l_half_upper95": fit.get("l_half_upper95"),
        "fit_width": fit.get("width"),
        "replicas": p.get("replicas"),
        "runs": p.get("runs"),
    }


def load_scan(folder: Any, frames: Optional[bool] = None) -> Scan:
    """A scan folder (replicas.jsonl, report.json) as a :class:`Scan`: tables of numpy arrays,
    or pandas DataFrames when pandas is installed (``frames=None``) or asked for (``True``)."""
    return Scan(folder, frames)


def scan(out: Any, *, progress: Any = None, frames: Optional[bool] = None, verbose: bool = False, **options: Any) -> Scan:
    """A replica scan, as ``granhcs-gpu scan --out OUT --option value ...``: the same plan,
    folder (resumable: run it again with the same plan to go on; ``extend=True`` to add sizes or
    replicas, as ``--extend``), report and refusals. Keywords are scan's options
    (``e``, ``phi``, ``l_over_d`` as numbers, sequences or "start:stop:step"; ``preset``,
    ``replicas``, ``backend``, ``bisect``, ``tolerance``, ``modes``, ``early_stop``, ``seed``,
    ``cpp``, ``sample_every``, ``shard``, ``jobs``, ``tc``, ``extend``, ``no_time_limit``, ``keep_spectra``, the
    dem options).
    ``progress``: a tqdm bar of replicas when tqdm is installed (None), off (False) or
    ``callable(done, total)``. Returns the folder as :func:`load_scan` reads it, with
    ``markdown`` (what the CLI prints) and ``files``."""
    opts = dict(options)
    opts["out"] = out
    argv = _argv("scan", opts)
    callback, close = None, lambda: None
    if callable(progress):
        callback = progress
    elif progress is not False:
        try:
            from tqdm.auto import tqdm

            bar = {}

            def callback(done: int, total: int) -> None:
                if "bar" not in bar or bar["bar"].total != total:
                    if "bar" in bar:
                        bar["bar"].close()
                    bar["bar"] = tqdm(total=total, unit="replica", leave=False)
                bar["bar"].n = done
                bar["bar"].refresh()

            def close() -> None:
                if "bar" in bar:
                    bar["bar"].close()

        except ImportError:
            pass
    try:
        _report, markdown, files, lines, notices = _native.scan(argv, callback)
    finally:
        close()
    _warn(n for n in notices if n.startswith("warning: "))
    if verbose:
        for line in lines:
            print(line)
        print(markdown)
    s = Scan(out, frames)
    s.markdown = markdown
    s.files = list(files)
    s.lines = list(lines)
    s.notices = list(notices)
    return s
