//! Extended XYZ: our writer and a reader for ours, ASE's and OVITO's files.
//!
//! Frame layout: line 1 is N; line 2 is `key=value` pairs (values in double quotes may hold
//! spaces), of which we use `Lattice="ax ay az bx by bz cx cy cz"` (must be a cube),
//! `Properties=name:type:count:…` (column layout; types S, R, I, L), `Time=`, `cpp=` and the run
//! keys of [`super::run_keys`]; then N lines of columns. A file without `Properties` is plain XYZ: `species x y z`.
//!
//! Velocities are read from a column named `velo` (libAtoms/QUIP and OVITO), `vel`,
//! `velocities` or `velocity`; failing that, from `momenta` divided by the masses (what ASE
//! writes). The masses are the `masses` column; without one (ASE leaves it out when the masses
//! are the elements'), each species' standard atomic weight as ASE takes it ([`element_mass`]),
//! or 1 for a species that is no element (ASE's dummy `X` is 1 too), and the [`Dump`]'s notes say
//! which. A `radius` column must be ½ (lengths are in diameters).
//!
//! We write `species:S:1:pos:R:3:velo:R:3:momenta:R:3:masses:R:1:radius:R:1` with species `X`,
//! mass 1 and radius ½, numbers in Rust's shortest round-trip form, so that reading our file
//! gives back exactly the state written. OVITO maps `velo` to its Velocity and `radius` to its
//! Radius (spheres of diameter d); ASE maps `momenta` and `masses` to the atoms' momenta and
//! masses, so `get_velocities()` gives the velocities (it ignores `velo`).

use std::io::Write;
use std::path::Path;

use glam::DVec3;

use super::{finish_state, Context, Dump, DumpError, Format, RunKeys};
use crate::state::ParticleState;

/// Write one frame of `state` to `out`, with the time and cpp in the comment line when given.
pub fn write(
    out: &mut impl Write,
    state: &ParticleState,
    time: Option<f64>,
    cpp: Option<f64>,
) -> std::io::Result<()> {
    write_with_run(out, state, time, cpp, &RunKeys::default())
}

/// [`write`], with the run the state was taken from (`run`'s keys after `cpp`).
pub fn write_with_run(
    out: &mut impl Write,
    state: &ParticleState,
    time: Option<f64>,
    cpp: Option<f64>,
    run: &RunKeys,
) -> std::io::Result<()> {
    let l = state.box_length;
    writeln!(out, "{}", state.n())?;
    write!(
        out,
        "Lattice=\"{l:e} 0 0 0 {l:e} 0 0 0 {l:e}\" Properties=species:S:1:pos:R:3:velo:R:3:momenta:R:3:masses:R:1:radius:R:1"
    )?;
    if let Some(t) = time {
        write!(out, " Time={t:e}")?;
    }
    if let Some(c) = cpp {
        write!(out, " cpp={c:e}")?;
    }
    run.write(out)?;
    writeln!(out, " pbc=\"T T T\"")?;
    // Unit mass: the momenta are the velocities.
    for (x, v) in state.positions.iter().zip(&state.velocities) {
        writeln!(
            out,
            "X {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} 1 0.5",
            x.x, x.y, x.z, v.x, v.y, v.z, v.x, v.y, v.z
        )?;
    }
    Ok(())
}

/// Write one frame of `state` to the file `path` (created or truncated).
pub fn write_file(
    path: &Path,
    state: &ParticleState,
    time: Option<f64>,
    cpp: Option<f64>,
) -> Result<(), DumpError> {
    write_file_with_run(path, state, time, cpp, &RunKeys::default())
}

/// [`write_file`], with the run the state was taken from ([`write_with_run`]).
pub fn write_file_with_run(
    path: &Path,
    state: &ParticleState,
    time: Option<f64>,
    cpp: Option<f64>,
    run: &RunKeys,
) -> Result<(), DumpError> {
    let io = |source| DumpError::Io {
        file: path.display().to_string(),
        source,
    };
    // Whole or not at all: a dump is what `run --from` restarts from.
    crate::atomic::write_with(path, |mut out| {
        write_with_run(&mut out, state, time, cpp, run)
    })
    .map_err(io)
}

/// Split the comment line into (key, value) pairs; a bare key gets an empty value. Returns the
/// column of an unterminated quote as an error.
fn key_values(line: &str) -> Result<Vec<(String, String)>, usize> {
    let chars: Vec<char> = line.chars().collect();
    let mut pairs = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        if chars[i].is_whitespace() {
            i += 1;
            continue;
        }
        let mut key = String::new();
        while i < chars.len() && !chars[i].is_whitespace() && chars[i] != '=' {
            key.push(chars[i]);
            i += 1;
        }
        let mut value = String::new();
        if i < chars.len() && chars[i] == '=' {
            i += 1;
            if i < chars.len() && (chars[i] == '"' || chars[i] == '{') {
                let close = if chars[i] == '"' { '"' } else { '}' };
                let start = i;
                i += 1;
                loop {
                    if i >= chars.len() {
                        return Err(start + 1);
                    }
                    if chars[i] == '\\' && i + 1 < chars.len() {
                        value.push(chars[i + 1]);
                        i += 2;
                        continue;
                    }
                    if chars[i] == close {
                        i += 1;
                        break;
                    }
                    value.push(chars[i]);
                    i += 1;
                }
            } else {
                while i < chars.len() && !chars[i].is_whitespace() {
                    value.push(chars[i]);
                    i += 1;
                }
            }
        }
        pairs.push((key, value));
    }
    Ok(pairs)
}

/// One `name:type:count` entry of `Properties`, with its first column.
struct Column {
    name: String,
    kind: char,
    count: usize,
    first: usize,
}

fn parse_properties(cx: &Context, spec: &str) -> Result<Vec<Column>, DumpError> {
    let parts: Vec<&str> = spec.split(':').collect();
    let expected = "Properties=name:type:count:… with types S, R, I or L and counts ≥ 1";
    if parts.len() % 3 != 0 || parts.is_empty() {
        return Err(cx.err(2, expected, spec));
    }
    let mut columns = Vec::new();
    let mut first = 0;
    for triple in parts.chunks(3) {
        let kind = match triple[1] {
            "S" | "R" | "I" | "L" => triple[1].chars().next().unwrap_or('S'),
            _ => return Err(cx.err(2, expected, spec)),
        };
        let count: usize = match triple[2].parse() {
            Ok(c) if c >= 1 => c,
            _ => return Err(cx.err(2, expected, spec)),
        };
        columns.push(Column {
            name: triple[0].to_string(),
            kind,
            count,
            first,
        });
        first += count;
    }
    Ok(columns)
}

/// Find a real column by (case-insensitive) name with `count` components.
fn find<'a>(columns: &'a [Column], names: &[&str], count: usize) -> Option<&'a Column> {
    columns.iter().find(|c| {
        c.kind == 'R' && c.count == count && names.iter().any(|n| c.name.eq_ignore_ascii_case(n))
    })
}

/// Parse the first frame of an extended XYZ text.
pub(crate) fn parse(text: &str, file: &str, box_override: Option<f64>) -> Result<Dump, DumpError> {
    let cx = Context { file };
    let mut lines = text.lines();
    let first = lines.next().unwrap_or("");
    let n: usize = first
        .trim()
        .parse()
        .map_err(|_| cx.err(1, "the number of particles (a whole number)", first))?;
    let comment = lines.next().ok_or_else(|| {
        cx.err(
            2,
            "a comment line (extended XYZ: Lattice=… Properties=…)",
            "",
        )
    })?;
    let pairs = key_values(comment).map_err(|col| {
        cx.err(
            2,
            format!("a closing quote for the value opened at column {col}"),
            comment,
        )
    })?;
    let get = |key: &str| {
        pairs
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(key))
            .map(|(_, v)| v.as_str())
    };

    let mut box_length = None;
    if let Some(lattice) = get("Lattice") {
        let cube = "Lattice=\"L 0 0 0 L 0 0 0 L\" (a cubic box: the program simulates cubes)";
        let nums: Vec<f64> = lattice
            .split_whitespace()
            .map(|t| t.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| cx.err(2, cube, lattice))?;
        if nums.len() != 9 {
            return Err(cx.err(2, cube, lattice));
        }
        let l = nums[0];
        let tol = 1e-9 * l.abs();
        let diagonal = [0, 4, 8].iter().all(|&i| (nums[i] - l).abs() <= tol);
        let off = [1, 2, 3, 5, 6, 7].iter().all(|&i| nums[i].abs() <= tol);
        if !(l.is_finite() && l > 0.0 && diagonal && off) {
            return Err(cx.err(2, cube, lattice));
        }
        box_length = Some(l);
    }
    let box_length = match box_override.or(box_length) {
        Some(l) => l,
        None => {
            return Err(DumpError::NoBox {
                file: file.to_string(),
            })
        }
    };
    let number = |key: &str| -> Result<Option<f64>, DumpError> {
        match get(key) {
            None => Ok(None),
            Some(v) => cx.float(2, &format!("{key}=<number>"), v).map(Some),
        }
    };
    let time = number("Time")?;
    let cpp = number("cpp")?;
    let run = RunKeys::read(&cx, get)?;

    let columns = match get("Properties") {
        Some(spec) => parse_properties(&cx, spec)?,
        None => parse_properties(&cx, "species:S:1:pos:R:3")?,
    };
    let width: usize = columns.iter().map(|c| c.count).sum();
    let pos = find(&columns, &["pos", "positions"], 3)
        .ok_or_else(|| cx.err(2, "a position column pos:R:3 in Properties", comment))?;
    let vel = find(&columns, &["velo", "vel", "velocities", "velocity"], 3);
    let momenta = find(&columns, &["momenta"], 3);
    let masses = find(&columns, &["masses", "mass"], 1);
    let radii = find(&columns, &["radius", "radii"], 1);
    let species = columns
        .iter()
        .find(|c| c.kind == 'S' && c.name.eq_ignore_ascii_case("species"));

    let mut positions = Vec::with_capacity(n);
    let mut velocities = Vec::with_capacity(n);
    let mut mass: Option<f64> = None;
    let mut first_mass_line = 0;
    // The mass taken from the species when there is no masses column: (species, mass, line).
    let mut species_mass: Option<(String, f64, usize)> = None;
    for i in 0..n {
        let line_no = i + 3;
        let line = lines
            .next()
            .ok_or_else(|| cx.ends_early(line_no, "particle", i, n))?;
        let tokens: Vec<&str> = line.split_whitespace().collect();
        if tokens.len() < width {
            return Err(cx.err(line_no, format!("{width} columns as Properties says"), line));
        }
        let vec3 = |c: &Column, what: &str| -> Result<DVec3, DumpError> {
            Ok(DVec3::new(
                cx.float(line_no, what, tokens[c.first])?,
                cx.float(line_no, what, tokens[c.first + 1])?,
                cx.float(line_no, what, tokens[c.first + 2])?,
            ))
        };
        positions.push(vec3(pos, "a position component")?);
        if let Some(c) = radii {
            let token = tokens[c.first];
            cx.unit_radius(line_no, cx.float(line_no, "a radius", token)?, token)?;
        }
        let m = match masses {
            Some(c) => {
                let m = cx.float(line_no, "a mass", tokens[c.first])?;
                if m <= 0.0 {
                    return Err(cx.err(line_no, "a positive mass", tokens[c.first]));
                }
                Some(m)
            }
            None => None,
        };
        if let Some(m) = m {
            match mass {
                None => {
                    mass = Some(m);
                    first_mass_line = line_no;
                }
                Some(m0) if (m - m0).abs() > 1e-12 * m0 => {
                    return Err(cx.err(
                        line_no,
                        format!(
                            "the mass {m0} of line {first_mass_line} (monodisperse spheres only)"
                        ),
                        line,
                    ))
                }
                Some(_) => {}
            }
        }
        if let Some(c) = vel {
            velocities.push(vec3(c, "a velocity component")?);
        } else if let Some(c) = momenta {
            let p = vec3(c, "a momentum component")?;
            let m = match m {
                Some(m) => m,
                None => {
                    let sp = species.map(|s| tokens[s.first]).unwrap_or("X");
                    let m = element_mass(sp).unwrap_or(1.0);
                    match species_mass {
                        None => species_mass = Some((sp.to_string(), m, line_no)),
                        Some((ref s0, m0, l0)) if m != m0 => {
                            return Err(cx.err(
                                line_no,
                                format!(
                                    "the mass {m0} of species {s0} on line {l0} (monodisperse spheres only; species {sp} weighs {m})"
                                ),
                                line,
                            ))
                        }
                        Some(_) => {}
                    }
                    m
                }
            };
            velocities.push(p / m);
        }
    }
    let mut notes = Vec::new();
    if let (Some((sp, m, _)), None) = (&species_mass, vel) {
        mass = Some(*m);
        notes.push(if element_mass(sp).is_some() {
            format!("{file}: no masses column: the mass of the momenta is species {sp}'s standard atomic weight {m} (as ASE takes it)")
        } else {
            format!("{file}: no masses column: species '{sp}' is no element, so the momenta are taken as of mass 1 (as ASE does)")
        });
    }
    let has = vel.is_some() || momenta.is_some();
    let (state, has_velocities) = finish_state(box_length, positions, has.then_some(velocities));
    Ok(Dump {
        state,
        has_velocities,
        mass,
        time,
        cpp,
        run,
        format: Format::ExtXyz,
        notes,
    })
}

/// The standard atomic weight of an element symbol (case as written: `Ar`, not `AR`), in u: the
/// IUPAC 2016 values as ASE's `ase.data.atomic_masses_iupac2016` gives them (ASE's default), so
/// momenta ASE wrote are divided by the mass ASE multiplied them by. `None` for anything else
/// (ASE's dummy `X` included, which ASE gives mass 1).
pub fn element_mass(symbol: &str) -> Option<f64> {
    ELEMENT_MASSES
        .iter()
        .find(|(s, _)| *s == symbol)
        .map(|(_, m)| *m)
}

/// (symbol, standard atomic weight) for Z = 1..=118 (IUPAC 2016, as in ASE 3.30's
/// `atomic_masses_iupac2016`; the mass number of the most stable isotope where no standard weight
/// exists).
#[rustfmt::skip]
const ELEMENT_MASSES: [(&str, f64); 118] = [
    ("H", 1.008), ("He", 4.002602), ("Li", 6.94), ("Be", 9.0121831), ("B", 10.81), ("C", 12.011),
    ("N", 14.007), ("O", 15.999), ("F", 18.998403163), ("Ne", 20.1797), ("Na", 22.98976928),
    ("Mg", 24.305), ("Al", 26.9815385), ("Si", 28.085), ("P", 30.973761998), ("S", 32.06),
    ("Cl", 35.45), ("Ar", 39.948), ("K", 39.0983), ("Ca", 40.078), ("Sc", 44.955908),
    ("Ti", 47.867), ("V", 50.9415), ("Cr", 51.9961), ("Mn", 54.938044), ("Fe", 55.845),
    ("Co", 58.933194), ("Ni", 58.6934), ("Cu", 63.546), ("Zn", 65.38), ("Ga", 69.723),
    ("Ge", 72.63), ("As", 74.921595), ("Se", 78.971), ("Br", 79.904), ("Kr", 83.798),
    ("Rb", 85.4678), ("Sr", 87.62), ("Y", 88.90584), ("Zr", 91.224), ("Nb", 92.90637),
    ("Mo", 95.95), ("Tc", 97.90721), ("Ru", 101.07), ("Rh", 102.9055), ("Pd", 106.42),
    ("Ag", 107.8682), ("Cd", 112.414), ("In", 114.818), ("Sn", 118.71), ("Sb", 121.76),
    ("Te", 127.6), ("I", 126.90447), ("Xe", 131.293), ("Cs", 132.90545196), ("Ba", 137.327),
    ("La", 138.90547), ("Ce", 140.116), ("Pr", 140.90766), ("Nd", 144.242), ("Pm", 144.91276),
    ("Sm", 150.36), ("Eu", 151.964), ("Gd", 157.25), ("Tb", 158.92535), ("Dy", 162.5),
    ("Ho", 164.93033), ("Er", 167.259), ("Tm", 168.93422), ("Yb", 173.054), ("Lu", 174.9668),
    ("Hf", 178.49), ("Ta", 180.94788), ("W", 183.84), ("Re", 186.207), ("Os", 190.23),
    ("Ir", 192.217), ("Pt", 195.084), ("Au", 196.966569), ("Hg", 200.592), ("Tl", 204.38),
    ("Pb", 207.2), ("Bi", 208.9804), ("Po", 208.98243), ("At", 209.98715), ("Rn", 222.01758),
    ("Fr", 223.01974), ("Ra", 226.02541), ("Ac", 227.02775), ("Th", 232.0377), ("Pa", 231.03588),
    ("U", 238.02891), ("Np", 237.04817), ("Pu", 244.06421), ("Am", 243.06138), ("Cm", 247.07035),
    ("Bk", 247.07031), ("Cf", 251.07959), ("Es", 252.083), ("Fm", 257.09511), ("Md", 258.09843),
    ("No", 259.101), ("Lr", 262.11), ("Rf", 267.122), ("Db", 268.126), ("Sg", 271.134),
    ("Bh", 270.133), ("Hs", 269.1338), ("Mt", 278.156), ("Ds", 281.165), ("Rg", 281.166),
    ("Cn", 285.177), ("Nh", 286.182), ("Fl", 289.19), ("Mc", 289.194), ("Lv", 293.204),
    ("Ts", 293.208), ("Og", 294.214),
];
