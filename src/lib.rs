//! granhcs-gpu: freely cooling granular gases, their critical lengths for vortices and clusters,
//! and the kinetic theory they are compared with.
//!
//! Module map (see ARCHITECTURE.md):
//! - [`theory`]: Enskog Navier–Stokes transport coefficients (standard and modified Sonine),
//!   critical lengths, growth rates of the linearised equations (with a 3×3 complex eigenvalue
//!   solver), Haff's cooling rate, and the SVG/PNG figure of the critical lengths.
//! - [`spectra`]: Fourier spectra of mass and momentum (direct sums and the mesh method).
//! - [`dem`]: the soft-sphere engine: contact law, calibration, the CPU kernels (dem-cpu) and,
//!   with feature `gpu`, the same kernels in WGSL (dem-gpu, with batches of replicas and the mode
//!   sums of the spectra on the device).
//! - [`state`]: the particle state every engine and observer shares, and seeded initial states.
//! - `gpu` (feature `gpu`): adapter choice, device, compute kernels in `shaders/`.
//! - [`edmd`]: event-driven hard spheres, the exact reference engine, and its all-pairs control.
//! - [`protocol`]: the run protocol (melt, rescaling, cpp clock, observers) and its result files.
//! - [`pair_correlation`]: g(r) and its contact value against Carnahan–Starling χ.
//! - [`finite_k`]: transport at finite k from the particles' currents: C⊥(k, t) and the
//!   longitudinal block, ν(k), the heat and sound modes (`granhcs-gpu transport`).
//! - [`pictures`]: the paper's Figs. 1–2 from any state (velocity field, slab, spectra).
//! - [`plot`]: the figures' shared drawing (output, axes and ticks, legends, bracket marks, the
//!   bundled font).
//! - [`mod@bench`]: the engines timed side by side, and the speed–accuracy trade.
//! - [`cli`]: the command line.
//! - [`detector`]: the instability detector of the paper, one state machine per field.
//! - [`dump`]: particle dumps, extended XYZ (read and write) and LAMMPS text dumps (read).
//! - [`error`]: the input error shared by all modules.
//! - [`folder`]: output folders: which one a command may write, its lock, the leftovers of an
//!   interrupted write removed.
//! - [`atomic`]: whole files written through a temporary name and a rename; whole-line appends;
//!   the test-only write-failure hook.
//! - [`cells`]: the one rule for every cell grid's size (cells per side, O(N) cells).
//! - [`ranges`]: the accepted ranges of e and φ, checked by the CLI and scene files alike.

pub mod atomic;
pub mod bench;
pub mod cells;
pub mod cli;
pub mod dem;
pub mod detector;
pub mod dump;
pub mod edmd;
pub mod engine;
pub mod error;
pub mod finite_k;
pub mod folder;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod growth_fit;
pub mod machine;
pub mod pair_correlation;
pub mod pictures;
pub mod plot;
pub mod precision;
pub mod protocol;
pub mod ranges;
pub mod scan;
pub mod spectra;
pub mod state;
pub mod stats;
pub mod theory;
