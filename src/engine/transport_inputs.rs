//! Kept `transport` boxes read back as the theory's inputs, the one reader of transport.json
//! (docs/output-contract.md, `transport`) for both of its users: `transport --thresholds DIR`
//! ([`super::transport::thresholds`]) and a scan's report (`merge --transport DIR…`; issue 26
//! item 3). Each file is read through the typed subset below into the theory's [`BoxTransport`]
//! (its box, cooling rate, η* and κ*C_p − μ* per shell with their 95% intervals), grouped by
//! (e, φ).
//!
//! The one rule: a box whose lowest shear mode did not decay is above its vortex threshold, not a
//! stationary state, and none of its numbers is an input (it is listed as left out); elastic
//! boxes (e = 1) have no threshold and are skipped.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::InputError;
use crate::theory::measured_transport::{BoxTransport, Measured, ShellTransport};

/// The boxes of one (e, φ), in file-name order.
#[derive(Debug, Clone, PartialEq)]
pub struct PointBoxes {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// The boxes used (file name, what it measured).
    pub boxes: Vec<(String, BoxTransport)>,
    /// The boxes left out because their lowest shear mode grew (file name, L/d).
    pub left_out_growing: Vec<(String, f64)>,
}

/// An estimate with its 95% interval, as transport.json writes it.
#[derive(Debug, Clone, Copy, Deserialize)]
struct Estimate {
    value: f64,
    ci95: [f64; 2],
}

impl From<Estimate> for Measured {
    fn from(m: Estimate) -> Self {
        Measured {
            value: m.value,
            lo: m.ci95[0],
            hi: m.ci95[1],
        }
    }
}

/// The scene keys read.
#[derive(Debug, Clone, Copy, Deserialize)]
struct Scene {
    e: f64,
    phi: f64,
}

/// One |n|² shell (a `groups` entry).
#[derive(Debug, Clone, Deserialize)]
struct Group {
    k2: f64,
    k: f64,
    #[serde(default)]
    shear_decayed: Option<bool>,
    #[serde(default)]
    eta_star: Option<Estimate>,
    #[serde(default)]
    heat_combination: Option<Estimate>,
}

/// The part of transport.json read here.
#[derive(Debug, Clone, Deserialize)]
struct TransportFile {
    scene: Scene,
    cooling_rate: Estimate,
    groups: Vec<Group>,
}

/// The .json files of `path` (a folder: its .json files in name order; a file: itself).
fn files_of(path: &Path, option: &str) -> Result<Vec<PathBuf>, InputError> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| InputError::new(option, format!("{}: {e}", path.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    Ok(files)
}

/// The boxes of `paths` (folders of kept transport.json files, or the files), per (e, φ) in
/// ascending order, every cooling-state point that has a file (its `boxes` empty where all of
/// them grew). A .json file that is not a transport.json (`command` other than `transport`, or
/// not JSON) is skipped; a transport.json of another version (a key missing) is refused, naming
/// the file; so is a set of paths that holds no cooling-state transport.json at all. The errors
/// name `option`, the flag that gave the paths.
pub fn read(paths: &[PathBuf], option: &str) -> Result<Vec<PointBoxes>, InputError> {
    let mut out: Vec<PointBoxes> = Vec::new();
    for path in paths {
        for f in files_of(path, option)? {
            let text = std::fs::read_to_string(&f)
                .map_err(|e| InputError::new(option, format!("{}: {e}", f.display())))?;
            let Ok(value) = serde_json::from_str::<serde_json::Value>(&text) else {
                continue; // not JSON: not ours to read
            };
            if value.get("command").and_then(|c| c.as_str()) != Some("transport") {
                continue;
            }
            let t: TransportFile = serde_json::from_value(value).map_err(|e| {
                InputError::new(
                    option,
                    format!(
                        "{}: not a transport.json of this version ({e})",
                        f.display()
                    ),
                )
            })?;
            let Some(g0) = t.groups.first() else { continue };
            if t.scene.e >= 1.0 {
                continue; // the elastic gas has no threshold
            }
            let b = BoxTransport {
                l: 2.0 * std::f64::consts::PI * g0.k2.sqrt() / g0.k,
                cooling_rate: t.cooling_rate.into(),
                shells: t
                    .groups
                    .iter()
                    .map(|g| ShellTransport {
                        k: g.k,
                        eta: g.eta_star.map(Measured::from),
                        heat: g.heat_combination.map(Measured::from),
                    })
                    .collect(),
            };
            let name = f
                .file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned());
            let (e, phi) = (t.scene.e, t.scene.phi);
            let at = match out.iter().position(|p| p.e == e && p.phi == phi) {
                Some(i) => i,
                None => {
                    out.push(PointBoxes {
                        e,
                        phi,
                        boxes: Vec::new(),
                        left_out_growing: Vec::new(),
                    });
                    out.len() - 1
                }
            };
            // Above its vortex threshold (its lowest shear mode grew): not an input.
            if g0.shear_decayed == Some(true) {
                out[at].boxes.push((name, b));
            } else {
                out[at].left_out_growing.push((name, b.l));
            }
        }
    }
    if out.is_empty() && !paths.is_empty() {
        let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
        return Err(InputError::new(
            option,
            format!(
                "{} holds no transport.json of a cooling state (e < 1)",
                names.join(", ")
            ),
        ));
    }
    out.sort_by(|a, b| a.e.total_cmp(&b.e).then(a.phi.total_cmp(&b.phi)));
    Ok(out)
}
