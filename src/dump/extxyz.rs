//! Extended XYZ: our writer and a reader for ours, ASE's and OVITO's files.
//!
//! Frame layout: line 1 is N; line 2 is `key=value` pairs (values in double quotes may hold
//! spaces), of which we use `Lattice="ax ay az bx by bz cx cy cz"` (must be a cube),
//! `Properties=name:type:count:…` (column layout; types S, R, I, L), `Time=` and `cpp=`; then N
//! lines of columns. A file without `Properties` is plain XYZ: `species x y z`.
//!
//! Velocities are read from a column named `velo` (libAtoms/QUIP and OVITO), `vel`,
//! `velocities` or `velocity`; failing that, from `momenta` divided by `masses` (what ASE writes).
//! ASE writes momenta without a masses column when the masses are the element's; we then accept
//! only species `X` (ASE's dummy atom, mass 1), since we carry no table of element masses.
//!
//! We write `species:S:1:pos:R:3:velo:R:3:radius:R:1` with species `X` and radius ½ (so OVITO
//! draws spheres of diameter d), numbers in Rust's shortest round-trip form, so that reading our
//! file gives back exactly the state written. ASE reads it with the velocities in
//! `atoms.arrays["velo"]`.

use std::io::Write;
use std::path::Path;

use glam::DVec3;

use super::{finish_state, Context, Dump, DumpError, Format};
use crate::state::ParticleState;

/// Write one frame of `state` to `out`, with the time and cpp in the comment line when given.
pub fn write(
    out: &mut impl Write,
    state: &ParticleState,
    time: Option<f64>,
    cpp: Option<f64>,
) -> std::io::Result<()> {
    let l = state.box_length;
    writeln!(out, "{}", state.n())?;
    write!(
        out,
        "Lattice=\"{l:e} 0 0 0 {l:e} 0 0 0 {l:e}\" Properties=species:S:1:pos:R:3:velo:R:3:radius:R:1"
    )?;
    if let Some(t) = time {
        write!(out, " Time={t:e}")?;
    }
    if let Some(c) = cpp {
        write!(out, " cpp={c:e}")?;
    }
    writeln!(out, " pbc=\"T T T\"")?;
    for (x, v) in state.positions.iter().zip(&state.velocities) {
        writeln!(
            out,
            "X {:e} {:e} {:e} {:e} {:e} {:e} 0.5",
            x.x, x.y, x.z, v.x, v.y, v.z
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
    let io = |source| DumpError::Io {
        file: path.display().to_string(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut out = std::io::BufWriter::new(file);
    write(&mut out, state, time, cpp).map_err(io)?;
    out.flush().map_err(io)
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
    let species = columns
        .iter()
        .find(|c| c.kind == 'S' && c.name.eq_ignore_ascii_case("species"));

    let mut positions = Vec::with_capacity(n);
    let mut velocities = Vec::with_capacity(n);
    let mut mass: Option<f64> = None;
    let mut first_mass_line = 0;
    for i in 0..n {
        let line_no = i + 3;
        let line = lines.next().ok_or_else(|| {
            cx.err(
                line_no,
                format!("particle {} of {n} (the file ends early)", i + 1),
                "",
            )
        })?;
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
                    let sp = species.map(|s| tokens[s.first]).unwrap_or("");
                    if sp == "X" {
                        1.0
                    } else {
                        return Err(cx.err(
                            line_no,
                            "a masses:R:1 column with the momenta, or species X (ASE's unit-mass dummy atom)",
                            line,
                        ));
                    }
                }
            };
            velocities.push(p / m);
        }
    }
    if momenta.is_some() && vel.is_none() && mass.is_none() {
        mass = Some(1.0);
    }
    let has = vel.is_some() || momenta.is_some();
    let (state, has_velocities) = finish_state(box_length, positions, has.then_some(velocities));
    Ok(Dump {
        state,
        has_velocities,
        mass,
        time,
        cpp,
        format: Format::ExtXyz,
    })
}
