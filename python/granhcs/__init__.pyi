"""Type hints of granhcs (the program's units: lengths in d, masses in m, temperatures in T0,
velocities in sqrt(T0/m), time in d/sqrt(T0/m), run lengths in collisions per particle, cpp)."""

from os import PathLike
from typing import Any, Callable, Iterable, Iterator, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str
GIT_REV: str

Values = Union[float, Sequence[float], npt.NDArray[np.floating], str]
"""A number, a sequence or array of numbers, or the CLI's "start:stop:step"."""
Path = Union[str, PathLike]

def has_gpu() -> bool:
    """Whether this build has dem-gpu (the `gpu` feature)."""

class Record(dict):
    """A JSON object of docs/output-contract.md, its keys also attributes."""
    def __getattr__(self, name: str) -> Any: ...

class Table:
    """Named numpy columns; `rows` as Records; `to_pandas()`."""
    rows: list[Record]
    columns: list[str]
    def __init__(self, rows: list[dict], columns: Optional[list[str]] = ...) -> None: ...
    def __getitem__(self, key: str) -> np.ndarray: ...
    def __contains__(self, key: str) -> bool: ...
    def __len__(self) -> int: ...
    def __iter__(self) -> Iterator[Record]: ...
    def keys(self) -> list[str]: ...
    def to_pandas(self) -> Any: ...

class Theory(Table):
    """Rows of `theory --format json`: e, phi, sonine, chi, a2, zeta0, eta, kappa, mu, cp, g,
    l_vortex and l_cluster (in d; nan: stable at every L), haff_rate (per cpp), extras."""

def theory(
    e: Values = ...,
    phi: Values = ...,
    sonine: str = "both",
    k: Optional[Values] = None,
    cooling_rate: Optional[Values] = None,
    *,
    l_over_d: Optional[float] = None,
    zeta_scope: Optional[str] = None,
) -> Theory:
    """Kinetic theory at every (e, φ) (e outermost): e in (0, 1], φ in (0, 0.494); k in units
    of 2π/L with l_over_d (L in d); cooling_rate: measured −d ln T/d cpp."""

class State:
    """N unit spheres (d = 1, m = 1) in a periodic cube of side `box` (d)."""
    positions: npt.NDArray[np.float64]
    """(N, 3), in d, wrapped into [0, L)."""
    velocities: npt.NDArray[np.float64]
    """(N, 3), in sqrt(T0/m)."""
    box: float
    """The cube's side L, in d."""
    time: Optional[float]
    cpp: Optional[float]
    def __init__(self, positions: npt.ArrayLike, velocities: Optional[npt.ArrayLike] = None, box: float = 1.0) -> None: ...
    @property
    def n(self) -> int: ...
    @property
    def phi(self) -> float: ...
    @property
    def temperature(self) -> float:
        """m⟨V²⟩/3 relative to the mean velocity, in T0."""
    def to_extxyz(self) -> str: ...
    @classmethod
    def from_extxyz(cls, text: str, name: str = ...) -> State: ...
    @classmethod
    def from_ase(cls, atoms: Any) -> State:
        """From an ase.Atoms with a cubic periodic cell (lengths as d, velocities as sqrt(T0/m))."""
    def to_ase(self) -> Any:
        """An ase.Atoms: species X, masses 1, the cube, velocities set."""

class Spectra(Record):
    """R(s), P(s), P⊥(s) over shells s = 1..S; k = 2πs/L (1/d); n, box (d), mass (m), method, cpp."""
    R: npt.NDArray[np.float64]
    P: Optional[npt.NDArray[np.float64]]
    P_transverse: Optional[npt.NDArray[np.float64]]
    k: npt.NDArray[np.float64]
    modes_per_shell: list[int]
    cpp: Optional[float]

def spectra(
    positions: npt.ArrayLike,
    velocities: Optional[npt.ArrayLike] = None,
    box: Optional[float] = None,
    shells: int = 8,
    method: str = "auto",
    mass: float = 1.0,
    cpp: Optional[float] = None,
) -> Spectra:
    """One snapshot's spectra: positions (N, 3) in d, velocities in sqrt(T0/m), box = L in d."""

class Detection(Record):
    """`vortex` and `cluster`: unstable, onset_cpp (cpp), mean_pct_diff (%), shell."""
    vortex: Record
    cluster: Record

def detect(spectra_series: Iterable[Any], cpp: Optional[npt.ArrayLike] = None) -> Detection:
    """The paper's detector over Spectra (or (cpp, spectra) pairs) in increasing cpp."""

class RunResult(Record):
    """result.json's keys as attributes, plus timeseries (numpy columns of timeseries.csv),
    state (the final State), verdict, lines, written."""
    timeseries: Record
    state: State
    verdict: str
    lines: list[str]
    written: list[str]
    cpp_reached: float
    collapsed: bool
    vortex: Record
    cluster: Record
    scene: Record

def run(
    scene: Optional[Path] = None,
    *,
    observe: Optional[Callable[[dict], None]] = None,
    progress: Union[None, bool, Callable[[float, float, float], None]] = None,
    start: Optional[State] = None,
    verbose: bool = False,
    **options: Any,
) -> Union[RunResult, list[RunResult]]:
    """One simulation as `granhcs-gpu run`; options are its flags (n=, cpp=, out=, ...)."""

class run_iter:
    """run() as an iterator over its samples; `.result` once exhausted; `.close()` stops it."""
    result: Optional[Union[RunResult, list[RunResult]]]
    def __init__(self, scene: Optional[Path] = None, **options: Any) -> None: ...
    def __iter__(self) -> run_iter: ...
    def __next__(self) -> dict: ...
    def close(self) -> None: ...

class Scan:
    """A scan folder: report (report.json), replicas, points, fractions, brackets, fits
    (Tables or pandas DataFrames; lengths in d), markdown, files."""
    folder: str
    report: Optional[Record]
    replicas: Any
    points: Any
    fractions: Any
    brackets: Any
    fits: Any
    markdown: Optional[str]
    files: list[str]
    def __init__(self, folder: Path, frames: Optional[bool] = None) -> None: ...

def load_scan(folder: Path, frames: Optional[bool] = None) -> Scan:
    """A scan folder as arrays, or pandas DataFrames when pandas is installed."""

def scan(
    out: Path,
    *,
    progress: Union[None, bool, Callable[[int, int], None]] = None,
    frames: Optional[bool] = None,
    verbose: bool = False,
    **options: Any,
) -> Scan:
    """A replica scan as `granhcs-gpu scan --out OUT`; options are its flags (e=, phi=, ...)."""
