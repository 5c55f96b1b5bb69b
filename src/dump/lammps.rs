//! Reader for LAMMPS text dumps (`dump ID group custom N file id x y z vx vy vz`, and the other
//! styles that share the layout), first frame only.
//!
//! Layout (LAMMPS manual, `dump` command): sections headed `ITEM: TIMESTEP`, optionally
//! `ITEM: UNITS` and `ITEM: TIME`, `ITEM: NUMBER OF ATOMS`, `ITEM: BOX BOUNDS` + three `lo hi`
//! lines (a triclinic box adds `xy xz yz` to the header and a third number per line), and
//! `ITEM: ATOMS` followed by the column names and N lines. Atoms may be in any order: we sort
//! them by `id` when that column is present. Positions come from `x y z`, `xu yu zu`
//! (unwrapped) or `xs ys zs`/`xsu ysu zsu` (scaled by the box); velocities from `vx vy vz`;
//! an optional `mass` column must be the same for every atom.

use glam::DVec3;

use super::{finish_state, Context, Dump, DumpError, Format};

/// Parse the first frame of a LAMMPS text dump.
pub(crate) fn parse(text: &str, file: &str, box_override: Option<f64>) -> Result<Dump, DumpError> {
    let cx = Context { file };
    let lines: Vec<&str> = text.lines().collect();
    let line = |i: usize| lines.get(i).copied().unwrap_or("");
    let mut i = 0;
    let mut n: Option<usize> = None;
    let mut time = None;
    let mut bounds: Option<[(f64, f64); 3]> = None;
    let mut timestep_seen = false;
    loop {
        // Skip blank lines between sections.
        while i < lines.len() && line(i).trim().is_empty() {
            i += 1;
        }
        if i >= lines.len() {
            return Err(cx.err(i + 1, "an 'ITEM: ATOMS …' section", "end of file"));
        }
        let header = line(i).trim();
        let Some(item) = header.strip_prefix("ITEM:") else {
            return Err(cx.err(i + 1, "a section header 'ITEM: …'", header));
        };
        let item = item.trim();
        if item == "TIMESTEP" {
            if timestep_seen {
                return Err(cx.err(
                    i + 1,
                    "an 'ITEM: ATOMS …' section before the next frame",
                    header,
                ));
            }
            timestep_seen = true;
            cx.float(i + 2, "the timestep", line(i + 1).trim())?;
            i += 2;
        } else if item == "TIME" {
            time = Some(cx.float(i + 2, "the time", line(i + 1).trim())?);
            i += 2;
        } else if item == "UNITS" {
            i += 2;
        } else if item == "NUMBER OF ATOMS" {
            let t = line(i + 1).trim();
            n = Some(
                t.parse()
                    .map_err(|_| cx.err(i + 2, "the number of atoms (a whole number)", t))?,
            );
            i += 2;
        } else if let Some(rest) = item.strip_prefix("BOX BOUNDS") {
            let triclinic = rest.split_whitespace().any(|w| w == "xy");
            if rest.split_whitespace().any(|w| w == "abc") {
                return Err(cx.err(i + 1, "an orthogonal box (BOX BOUNDS pp pp pp)", header));
            }
            let mut b = [(0.0, 0.0); 3];
            for (axis, slot) in b.iter_mut().enumerate() {
                let l = line(i + 1 + axis);
                let t: Vec<&str> = l.split_whitespace().collect();
                let need = if triclinic { 3 } else { 2 };
                if t.len() < need {
                    return Err(cx.err(
                        i + 2 + axis,
                        format!(
                            "{need} numbers: lo hi{}",
                            if triclinic { " tilt" } else { "" }
                        ),
                        l,
                    ));
                }
                let lo = cx.float(i + 2 + axis, "the box bound lo", t[0])?;
                let hi = cx.float(i + 2 + axis, "the box bound hi", t[1])?;
                if triclinic {
                    let tilt = cx.float(i + 2 + axis, "a tilt factor", t[2])?;
                    if tilt != 0.0 {
                        return Err(cx.err(
                            i + 2 + axis,
                            "a zero tilt (the program simulates cubes)",
                            l,
                        ));
                    }
                }
                *slot = (lo, hi);
            }
            bounds = Some(b);
            i += 4;
        } else if let Some(rest) = item.strip_prefix("ATOMS") {
            let names: Vec<&str> = rest.split_whitespace().collect();
            let atoms_header = i + 1;
            let n = n.ok_or_else(|| {
                cx.err(
                    atoms_header,
                    "'ITEM: NUMBER OF ATOMS' before 'ITEM: ATOMS'",
                    header,
                )
            })?;
            let col = |want: &[&str]| want.iter().find_map(|w| names.iter().position(|c| c == w));
            let (pos_cols, scaled) = if let Some(c) = [["x", "y", "z"], ["xu", "yu", "zu"]]
                .iter()
                .find_map(|set| Some([col(&[set[0]])?, col(&[set[1]])?, col(&[set[2]])?]))
            {
                (c, false)
            } else if let Some(c) = [["xs", "ys", "zs"], ["xsu", "ysu", "zsu"]]
                .iter()
                .find_map(|set| Some([col(&[set[0]])?, col(&[set[1]])?, col(&[set[2]])?]))
            {
                (c, true)
            } else {
                return Err(cx.err(
                    atoms_header,
                    "position columns x y z (or xu yu zu, xs ys zs)",
                    header,
                ));
            };
            let vel_cols = match (col(&["vx"]), col(&["vy"]), col(&["vz"])) {
                (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                _ => None,
            };
            let id_col = col(&["id"]);
            let mass_col = col(&["mass"]);
            let radius_col = col(&["radius"]);
            let diameter_col = col(&["diameter"]);

            let b = bounds.ok_or_else(|| {
                cx.err(
                    atoms_header,
                    "'ITEM: BOX BOUNDS' before 'ITEM: ATOMS'",
                    header,
                )
            })?;
            let sides = [b[0].1 - b[0].0, b[1].1 - b[1].0, b[2].1 - b[2].0];
            let cubic = sides
                .iter()
                .all(|&s| s > 0.0 && (s - sides[0]).abs() <= 1e-9 * sides[0]);
            if box_override.is_none() && !cubic {
                return Err(cx.err(
                    atoms_header - 3,
                    "a cubic box (equal hi − lo on all three axes)",
                    &format!("sides {} {} {}", sides[0], sides[1], sides[2]),
                ));
            }
            let box_length = box_override.unwrap_or(sides[0]);

            let mut atoms: Vec<(i64, DVec3, DVec3)> = Vec::with_capacity(n);
            let mut mass: Option<f64> = None;
            for k in 0..n {
                let line_no = atoms_header + 1 + k;
                let l = lines
                    .get(line_no - 1)
                    .copied()
                    .ok_or_else(|| cx.ends_early(line_no, "atom", k, n))?;
                let t: Vec<&str> = l.split_whitespace().collect();
                if t.len() < names.len() {
                    return Err(cx.err(
                        line_no,
                        format!("{} columns ({})", names.len(), names.join(" ")),
                        l,
                    ));
                }
                let f = |c: usize, what: &str| cx.float(line_no, what, t[c]);
                let mut x = DVec3::new(
                    f(pos_cols[0], "x")?,
                    f(pos_cols[1], "y")?,
                    f(pos_cols[2], "z")?,
                );
                if scaled {
                    x = DVec3::new(x.x * sides[0], x.y * sides[1], x.z * sides[2]);
                } else {
                    x -= DVec3::new(b[0].0, b[1].0, b[2].0);
                }
                if let Some(c) = radius_col {
                    cx.unit_radius(line_no, f(c, "the radius")?, t[c])?;
                }
                if let Some(c) = diameter_col {
                    cx.unit_radius(line_no, 0.5 * f(c, "the diameter")?, t[c])?;
                }
                let v = match vel_cols {
                    Some(c) => DVec3::new(f(c[0], "vx")?, f(c[1], "vy")?, f(c[2], "vz")?),
                    None => DVec3::ZERO,
                };
                let id = match id_col {
                    Some(c) => t[c]
                        .parse::<i64>()
                        .map_err(|_| cx.err(line_no, "an integer atom id", t[c]))?,
                    None => k as i64,
                };
                if let Some(c) = mass_col {
                    let m = f(c, "the mass")?;
                    match mass {
                        None if m > 0.0 => mass = Some(m),
                        None => return Err(cx.err(line_no, "a positive mass", t[c])),
                        Some(m0) if (m - m0).abs() > 1e-12 * m0 => {
                            return Err(cx.err(
                                line_no,
                                format!(
                                    "the mass {m0} of the first atom (monodisperse spheres only)"
                                ),
                                l,
                            ))
                        }
                        Some(_) => {}
                    }
                }
                atoms.push((id, x, v));
            }
            atoms.sort_by_key(|a| a.0);
            if let Some(w) = atoms.windows(2).find(|w| w[0].0 == w[1].0) {
                return Err(cx.err(
                    atoms_header,
                    "distinct atom ids",
                    &format!("id {} twice", w[0].0),
                ));
            }
            let positions = atoms.iter().map(|a| a.1).collect();
            let velocities = vel_cols.map(|_| atoms.iter().map(|a| a.2).collect());
            let (state, has_velocities) = finish_state(box_length, positions, velocities);
            return Ok(Dump {
                state,
                has_velocities,
                mass,
                time,
                cpp: None,
                // LAMMPS writes no run keys, and we write no LAMMPS dumps (docs/run.md).
                run: super::RunKeys::default(),
                format: Format::Lammps,
                notes: Vec::new(),
            });
        } else {
            // Unknown sections (future LAMMPS items) have one value line; skip it.
            i += 2;
        }
    }
}
