//! A scan folder's plan, `scan.json` (docs/output-contract.md): the engine and every option that
//! changes a replica's result, stored on first use and compared on every resume and merge, so
//! replicas run with another seed, run length, sampling or model are refused instead of silently
//! pooled. A replica line records most of the same fields ([`ScanPlan::recorded_by`]); a field that
//! a plan or a line does not state (written before the field existed) is not compared.

use serde::{Deserialize, Serialize};

use super::line::{present, StoredLine};

/// The file name of the plan inside a scan folder.
pub const PLAN_FILE: &str = "scan.json";

/// The plan, field for field in the file's order. Every field is optional because older folders
/// and lines lack some; a field that may be `null` (`tc` off, the dem options on edmd) is
/// `Some(None)` when it is stated as `null`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ScanPlan {
    /// The engine's name (`--backend`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub engine: Option<String>,
    /// Collisions per particle per replica (`--cpp`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpp: Option<f64>,
    /// cpp between samples (`--sample-every`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_every: Option<f64>,
    /// The scan seed (`--seed`; lines carry their replica seeds instead).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// edmd's TC model (`--tc`).
    #[serde(
        default,
        deserialize_with = "present",
        skip_serializing_if = "Option::is_none"
    )]
    pub tc: Option<Option<f64>>,
    /// dem: `--softness`.
    #[serde(
        default,
        deserialize_with = "present",
        skip_serializing_if = "Option::is_none"
    )]
    pub softness: Option<Option<f64>>,
    /// dem: `--steps-per-contact`.
    #[serde(
        default,
        deserialize_with = "present",
        skip_serializing_if = "Option::is_none"
    )]
    pub steps_per_contact: Option<Option<f64>>,
    /// dem: `--precision`.
    #[serde(
        default,
        deserialize_with = "present",
        skip_serializing_if = "Option::is_none"
    )]
    pub precision: Option<Option<String>>,
    /// dem: `--max-neighbours`.
    #[serde(
        default,
        deserialize_with = "present",
        skip_serializing_if = "Option::is_none"
    )]
    pub max_neighbours: Option<Option<u32>>,
}

/// The first field in which two plans differ.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// The plan's key.
    pub field: &'static str,
    /// The option that sets it.
    pub option: &'static str,
    /// The first plan's value, as JSON.
    pub first: String,
    /// The second plan's value, as JSON.
    pub second: String,
}

/// `Some` difference of one field both plans state.
fn differ<T: PartialEq + Serialize>(
    field: &'static str,
    option: &'static str,
    a: &Option<T>,
    b: &Option<T>,
) -> Option<Difference> {
    let text = |v: &T| serde_json::to_string(v).unwrap_or_default();
    match (a, b) {
        (Some(x), Some(y)) if x != y => Some(Difference {
            field,
            option,
            first: text(x),
            second: text(y),
        }),
        _ => None,
    }
}

impl ScanPlan {
    /// The fields a replica line records (no seed: a line has its replica's seed, checked by
    /// [`super::folder::check_lines`]).
    pub fn recorded_by(line: &StoredLine) -> Self {
        ScanPlan {
            engine: line.engine.clone(),
            cpp: Some(line.cpp_target),
            sample_every: line.scene.and_then(|s| s.sample_every),
            seed: None,
            tc: line.scene.and_then(|s| s.tc),
            softness: line.softness,
            steps_per_contact: line.steps_per_contact,
            precision: line.precision.clone(),
            max_neighbours: line.max_neighbours,
        }
    }

    /// The first field both plans state with other values, in the file's order (the seed last).
    pub fn difference(&self, other: &ScanPlan) -> Option<Difference> {
        let (a, b) = (self, other);
        differ("engine", "--backend", &a.engine, &b.engine)
            .or_else(|| differ("cpp", "--cpp", &a.cpp, &b.cpp))
            .or_else(|| {
                differ(
                    "sample_every",
                    "--sample-every",
                    &a.sample_every,
                    &b.sample_every,
                )
            })
            .or_else(|| differ("tc", "--tc", &a.tc, &b.tc))
            .or_else(|| differ("softness", "--softness", &a.softness, &b.softness))
            .or_else(|| {
                differ(
                    "steps_per_contact",
                    "--steps-per-contact",
                    &a.steps_per_contact,
                    &b.steps_per_contact,
                )
            })
            .or_else(|| differ("precision", "--precision", &a.precision, &b.precision))
            .or_else(|| {
                differ(
                    "max_neighbours",
                    "--max-neighbours",
                    &a.max_neighbours,
                    &b.max_neighbours,
                )
            })
            .or_else(|| differ("seed", "--seed", &a.seed, &b.seed))
    }

    /// The file's text: the plan, pretty-printed, with a final newline.
    pub fn to_text(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edmd() -> ScanPlan {
        ScanPlan {
            engine: Some("edmd".into()),
            cpp: Some(50.0),
            sample_every: Some(10.0),
            seed: Some(7),
            tc: Some(None),
            softness: Some(None),
            steps_per_contact: Some(None),
            precision: Some(None),
            max_neighbours: Some(None),
        }
    }

    #[test]
    fn the_plan_file_keeps_its_keys_and_their_order() {
        assert_eq!(
            edmd().to_text(),
            "{\n  \"engine\": \"edmd\",\n  \"cpp\": 50.0,\n  \"sample_every\": 10.0,\n  \"seed\": 7,\n  \"tc\": null,\n  \"softness\": null,\n  \"steps_per_contact\": null,\n  \"precision\": null,\n  \"max_neighbours\": null\n}\n"
        );
        let back: ScanPlan = serde_json::from_str(&edmd().to_text()).unwrap();
        assert_eq!(back, edmd());
    }

    #[test]
    fn the_first_difference_names_its_option_and_both_values() {
        let mut tc = edmd();
        tc.tc = Some(Some(1e-4));
        let d = edmd().difference(&tc).unwrap();
        assert_eq!((d.field, d.option), ("tc", "--tc"));
        assert_eq!((d.first.as_str(), d.second.as_str()), ("null", "0.0001"));
        // A field one plan does not state (an older folder's) is not compared.
        let older = ScanPlan {
            seed: None,
            ..edmd()
        };
        let mut seeded = edmd();
        seeded.seed = Some(8);
        assert_eq!(older.difference(&seeded), None);
        assert_eq!(edmd().difference(&seeded).unwrap().option, "--seed");
    }
}
