//! `granhcs-gpu spectra FILE`: the mass and momentum spectra R(s), P(s) (and P⊥) of any particle
//! dump, ours or another program's (docs/output-contract.md), as a table or JSON, with optional pictures.

use std::fmt::Write as _;
use std::path::PathBuf;

use serde::Serialize;

use crate::cli::args::{check_output_file, parse_number};
use crate::dump::{self, DumpError, Format as DumpFormat};
use crate::error::InputError;
use crate::pictures;
use crate::spectra::{self, mesh, Method, Window, MAX_SHELLS};

/// Options of `spectra`.
#[derive(Debug, clap::Args)]
pub struct SpectraArgs {
    /// The particle dump: extended XYZ (ours, ASE's with momenta and masses, OVITO's; plain XYZ
    /// needs --box) or a LAMMPS text dump (`dump … custom … id x y z vx vy vz`). The first frame
    /// is used.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,

    /// Box side L in units of d (> 0); overrides the file's box, and is required when the file
    /// has none [default: the file's Lattice or box bounds].
    #[arg(long = "box", value_name = "L", allow_hyphen_values = true)]
    pub box_length: Option<String>,

    /// Number of shells S (1..=32): shell s holds the modes with 2π(s−1)/L < |k| ≤ 2πs/L. The
    /// default 8 shows the growth with k that a homogeneous gas has (paper Figs. 1c, 2d); the
    /// detector reads shells 1–3.
    #[arg(long, value_name = "S", default_value_t = 8)]
    pub shells: usize,

    /// Output on stdout: an aligned table, or JSON {"n", "box", "R", "P", "modes_per_shell", …}
    /// (R and P for m = the file's mass, 1 if it gives none; P and P_transverse are null when the
    /// file has no velocities).
    #[arg(long, value_enum, default_value_t = OutputFormat::Table)]
    pub format: OutputFormat,

    /// How to compute the amplitudes: auto (the mesh where its estimated cost is under half the
    /// direct sum's, i.e. N ≳ 10⁵ at S = 4), direct (exact), or mesh (TSC window on a (16·S)³
    /// grid, rounded up to a power of two; relative error ≈ 10⁻⁴).
    #[arg(long, value_enum, default_value_t = MethodChoice::Auto)]
    pub method: MethodChoice,

    /// Draw R(k) and P(k), normalised at k = 4π/L, into FILE.svg or FILE.png; its folder must
    /// exist [default: no plot].
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,

    /// Write the paper's pictures (velocity field in cells of L/5, the particles of a slab L/10
    /// thick, the spectra) as SVG and PNG into DIR, created if missing (its parent must exist)
    /// [default: none].
    #[arg(long, value_name = "DIR")]
    pub pictures: Option<PathBuf>,
}

/// `--format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputFormat {
    /// Aligned columns.
    Table,
    /// One JSON object.
    Json,
}

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodChoice {
    /// By N and S (`spectra::choose_method`).
    Auto,
    /// Phase-table direct sum (exact).
    Direct,
    /// Grid + FFT with the TSC window.
    Mesh,
}

/// The JSON output: the docs/output-contract.md keys first, extensions after.
#[derive(Debug, Serialize)]
struct Output {
    n: usize,
    #[serde(rename = "box")]
    box_length: f64,
    #[serde(rename = "R")]
    r: Vec<f64>,
    #[serde(rename = "P")]
    p: Option<Vec<f64>>,
    modes_per_shell: Vec<usize>,
    #[serde(rename = "P_transverse")]
    p_transverse: Option<Vec<f64>>,
    /// k = 2πs/L in 1/d for each shell's outer radius.
    k: Vec<f64>,
    mass: f64,
    method: String,
    file: String,
    format: &'static str,
    time: Option<f64>,
    cpp: Option<f64>,
}

/// `--shells`: 1 to [`MAX_SHELLS`] (the CLI and the Python package's `spectra(shells=)`).
pub fn check_shells(shells: usize) -> Result<(), InputError> {
    if shells == 0 || shells > MAX_SHELLS {
        return Err(InputError::new(
            "--shells",
            format!("{shells} is outside the allowed range 1..={MAX_SHELLS}"),
        ));
    }
    Ok(())
}

impl MethodChoice {
    /// The method this choice stands for at `n` particles and `shells` shells.
    pub fn method(self, n: usize, shells: usize) -> Method {
        match self {
            MethodChoice::Auto => spectra::choose_method(n, shells),
            MethodChoice::Direct => Method::Direct,
            MethodChoice::Mesh => Method::Mesh {
                window: Window::Tsc,
                grid: mesh::default_grid(shells),
            },
        }
    }
}

/// The method as the JSON's `method` says it ("direct", "mesh tsc 32^3").
pub fn method_name(method: Method) -> String {
    match method {
        Method::Mesh { window, grid } => format!("mesh {window:?} {grid}^3").to_lowercase(),
        _ => "direct".to_string(),
    }
}

/// Run `spectra`.
pub fn run(args: SpectraArgs) -> anyhow::Result<()> {
    let box_length = match &args.box_length {
        Some(text) => {
            let l = parse_number("--box", text)?;
            if l <= 0.0 {
                return Err(InputError::new("--box", format!("box side {l} must be > 0")).into());
            }
            Some(l)
        }
        None => None,
    };
    check_shells(args.shells)?;
    if let Some(plot) = &args.plot {
        check_output_file("--plot", plot)?;
        let ext = plot
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !matches!(ext.as_deref(), Some("svg") | Some("png")) {
            return Err(InputError::new(
                "--plot",
                format!("'{}' must end in .svg or .png", plot.display()),
            )
            .into());
        }
    }
    if let Some(dir) = &args.pictures {
        check_output_file("--pictures", dir)?;
        if dir.exists() && !dir.is_dir() {
            return Err(InputError::new(
                "--pictures",
                format!("'{}' exists and is not a folder", dir.display()),
            )
            .into());
        }
    }
    if !args.file.is_file() {
        return Err(InputError::new(
            "FILE",
            format!("'{}' is not a readable file", args.file.display()),
        )
        .into());
    }

    // Every reading failure is bad input (exit 2): the file is what the user must change.
    let d = dump::read_dump(&args.file, box_length).map_err(|e| match e {
        DumpError::NoBox { .. } => InputError::new("--box", e.to_string()),
        other => InputError::new("FILE", other.to_string()),
    })?;
    if d.state.n() == 0 {
        return Err(InputError::new(
            "FILE",
            format!(
                "'{}' holds no particles: the spectra need at least one",
                args.file.display()
            ),
        )
        .into());
    }
    for note in &d.notes {
        eprintln!("note: {note}");
    }
    let method = args.method.method(d.state.n(), args.shells);
    let mass = d.mass.unwrap_or(1.0);
    let spec = spectra::spectra(&d.state, args.shells, method)?.scaled_to_mass(mass);
    let method_name = method_name(method);

    let mut written = Vec::new();
    if let Some(plot) = &args.plot {
        pictures::spectra_plot(plot, &spec, d.state.box_length, d.has_velocities)?;
        written.push(plot.clone());
    }
    if let Some(dir) = &args.pictures {
        std::fs::create_dir_all(dir).map_err(|e| {
            InputError::new(
                "--pictures",
                format!("cannot create '{}': {e}", dir.display()),
            )
        })?;
        written.extend(pictures::write_all(dir, &d.state, &spec, d.has_velocities)?);
    }
    if !d.has_velocities {
        eprintln!(
            "warning: {} has no velocities (or momenta): P and P_transverse are not reported",
            args.file.display()
        );
    }

    let l = d.state.box_length;
    let k: Vec<f64> = (1..=args.shells)
        .map(|s| 2.0 * std::f64::consts::PI * s as f64 / l)
        .collect();
    let text = match args.format {
        OutputFormat::Json => {
            let out = Output {
                n: d.state.n(),
                box_length: l,
                r: spec.r.clone(),
                p: d.has_velocities.then(|| spec.p.clone()),
                modes_per_shell: spec.modes_per_shell.clone(),
                p_transverse: d.has_velocities.then(|| spec.p_transverse.clone()),
                k,
                mass,
                method: method_name,
                file: args.file.display().to_string(),
                format: match d.format {
                    DumpFormat::ExtXyz => "extxyz",
                    DumpFormat::Lammps => "lammps",
                },
                time: d.time,
                cpp: d.cpp,
            };
            serde_json::to_string_pretty(&out)? + "\n"
        }
        OutputFormat::Table => {
            let mut t = String::new();
            writeln!(
                t,
                "# {}: N = {}, L/d = {l}, m = {mass}, method {method_name}",
                args.file.display(),
                d.state.n()
            )?;
            writeln!(
                t,
                "{:>5} {:>10} {:>6} {:>16} {:>16} {:>16}",
                "shell", "k*d", "modes", "R", "P", "P_transverse"
            )?;
            for (s, k_s) in k.iter().enumerate() {
                let p = |v: f64| {
                    if d.has_velocities {
                        format!("{v:16.8e}")
                    } else {
                        format!("{:>16}", "-")
                    }
                };
                writeln!(
                    t,
                    "{:>5} {:>10.5} {:>6} {:16.8e} {} {}",
                    s + 1,
                    k_s,
                    spec.modes_per_shell[s],
                    spec.r[s],
                    p(spec.p[s]),
                    p(spec.p_transverse[s])
                )?;
            }
            t
        }
    };
    super::write_stdout(&text)?;
    super::wrote::say_wrote(&written);
    Ok(())
}
