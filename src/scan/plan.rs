//! A scan folder's plan, `scan.json` (docs/output-contract.md): the engine and every option that
//! changes a replica's result, stored on first use and compared on every resume and merge, so
//! replicas run with another seed, run length, sampling or model are refused instead of silently
//! pooled. A replica line records most of the same fields ([`ScanPlan::recorded_by`]); a field that
//! a plan or a line does not state (written before the field existed) is not compared.
//!
//! The plan also states its layout (issue 24 item 9): the (e, φ) points, each with its sizes and
//! its lines' `plan`. A resume asks the same layout, or with `--extend` more sizes or more
//! replicas ([`layout_change`]); anything else is refused.

use serde::{Deserialize, Serialize};

use super::brackets::Mode;
use super::identity::{line_protocol, Protocol};
use super::line::{json_number, present, Plan, StoredLine};

/// The file name of the plan inside a scan folder.
pub const PLAN_FILE: &str = "scan.json";

/// The plan, field for field in the file's order. Every field is optional (absent: `None`, by
/// the container's `default`) because older folders and lines lack some; a field that may be
/// `null` (`tc` off, the dem options on edmd) is `Some(None)` when it is stated as `null`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ScanPlan {
    /// The engine's name (`--backend`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub engine: Option<String>,
    /// Collisions per particle per replica (`--cpp`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpp: Option<f64>,
    /// cpp between samples (`--sample-every`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_every: Option<f64>,
    /// The scan seed (`--seed`; lines carry their replica seeds instead).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// edmd's TC model (`--tc`).
    #[serde(deserialize_with = "present", skip_serializing_if = "Option::is_none")]
    pub tc: Option<Option<f64>>,
    /// dem: `--softness`.
    #[serde(deserialize_with = "present", skip_serializing_if = "Option::is_none")]
    pub softness: Option<Option<f64>>,
    /// dem: `--steps-per-contact`.
    #[serde(deserialize_with = "present", skip_serializing_if = "Option::is_none")]
    pub steps_per_contact: Option<Option<f64>>,
    /// dem: `--precision`.
    #[serde(deserialize_with = "present", skip_serializing_if = "Option::is_none")]
    pub precision: Option<Option<String>>,
    /// dem: `--max-neighbours`.
    #[serde(deserialize_with = "present", skip_serializing_if = "Option::is_none")]
    pub max_neighbours: Option<Option<u32>>,
    /// edmd's shear hold (`--hold-shear K2`), stated only where it is on: absent is off (every
    /// plan written before it existed held nothing), so a scan without it writes the plan it
    /// always wrote.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hold_shear: Option<u32>,
    /// The protocol digest of the fields above ([`super::identity`]; issue 24 item 4), the key
    /// every replica line carries as `protocol`; a plan written before it has the digest its
    /// fields imply ([`ScanPlan::protocol_digest`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub protocol: Option<String>,
    /// The layout: every (e, φ) point of the scan (all shards'), with its sizes and its lines'
    /// `plan` (issue 24 item 9); absent in plans written before it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<PlanPoint>>,
}

/// One point of a plan's layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanPoint {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// A grid's sizes, ascending (absent for a bisection: its ends are in `plan`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sizes: Option<Vec<f64>>,
    /// What the point's replica lines state as `plan`.
    pub plan: Plan,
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
    /// The fields a replica line records: the seed is the line's `scan_seed` (absent before
    /// issue 24 item 4: then its replica's seed is checked by [`super::folder::check_lines`]),
    /// the protocol the one it states or implies; no layout.
    pub fn recorded_by(line: &StoredLine) -> Self {
        let scene = line.scene.as_ref();
        ScanPlan {
            engine: line.engine.clone(),
            cpp: Some(line.cpp_target),
            sample_every: scene.and_then(|s| s.sample_every),
            seed: line.scan_seed,
            tc: scene.and_then(|s| s.tc),
            softness: line.softness,
            steps_per_contact: line.steps_per_contact,
            precision: line.precision.clone(),
            max_neighbours: line.max_neighbours,
            hold_shear: scene.and_then(|s| s.hold_shear),
            protocol: line_protocol(line),
            points: None,
        }
    }

    /// The protocol digest: the one stated, else the one the fields imply (`None` where they
    /// are not all stated).
    pub fn protocol_digest(&self) -> Option<String> {
        self.protocol
            .clone()
            .or_else(|| Protocol::of_plan(self).map(|p| p.digest()))
    }

    /// The first field both plans state with other values, in the file's order (the seed, then
    /// the protocol digest last: equal fields with another digest mean another version's
    /// defaults). The layout is not compared here ([`layout_change`]).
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
            .or_else(|| {
                // Absent is off, in a plan and in a line alike.
                let k2 = |p: &ScanPlan| Some(p.hold_shear);
                differ("hold_shear", "--hold-shear", &k2(a), &k2(b))
            })
            .or_else(|| differ("seed", "--seed", &a.seed, &b.seed))
            .or_else(|| {
                differ(
                    "protocol",
                    "--out",
                    &a.protocol_digest(),
                    &b.protocol_digest(),
                )
            })
    }

    /// The file's text: the plan, pretty-printed, with a final newline.
    pub fn to_text(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }
}

/// How a call's layout stands to the one a folder holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Layout {
    /// The same points, sizes and replicas (sizes in any order).
    Same,
    /// An extension: more sizes or more replicas, nothing else; each as (the option, in words).
    Extends(Vec<(&'static str, String)>),
}

/// What a folder's layout is known from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Known {
    /// Its scan.json: the whole plan.
    Plan,
    /// Its lines only (a scan.json written before the layout was stored, or none): what has
    /// run. More points or sizes than the lines hold cannot be told from a scan that had not
    /// finished, and are taken as its plan; more replicas than the lines' `plan` states is an
    /// extension.
    Lines,
}

/// The (e, φ) points as JSON, for a message.
fn points_text(points: &[PlanPoint]) -> String {
    let v: Vec<String> = points
        .iter()
        .map(|p| format!("({}, {})", json_number(p.e), json_number(p.phi)))
        .collect();
    format!("[{}]", v.join(", "))
}

fn sizes_text(sizes: &[f64]) -> String {
    let v: Vec<String> = sizes.iter().map(|&l| json_number(l)).collect();
    format!("[{}]", v.join(", "))
}

/// Compare the layout a call asks (`call`) with the one a folder holds (`held`, known from
/// `known`): the same, an extension ([`Layout::Extends`]), or the first difference that is
/// neither, naming its option (a point left out or added, a size left out, fewer replicas,
/// another kind of scan or bisection setting).
pub fn layout_change(
    held: &[PlanPoint],
    call: &[PlanPoint],
    known: Known,
) -> Result<Layout, Difference> {
    let at = |ps: &[PlanPoint], e: f64, phi: f64| {
        ps.iter()
            .position(|p| p.e == e && p.phi == phi)
            .map(|i| ps[i].clone())
    };
    let point_set = |option| Difference {
        field: "points",
        option,
        first: points_text(held),
        second: points_text(call),
    };
    // The option a changed point set is said by: --e when the e values differ, else --phi.
    let es = |ps: &[PlanPoint]| {
        let mut v: Vec<u64> = ps.iter().map(|p| p.e.to_bits()).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let point_option = if es(held) != es(call) { "--e" } else { "--phi" };
    if held.iter().any(|h| at(call, h.e, h.phi).is_none()) {
        return Err(point_set(point_option));
    }
    if known == Known::Plan && call.iter().any(|c| at(held, c.e, c.phi).is_none()) {
        return Err(point_set(point_option));
    }
    let mut more = Vec::new();
    for h in held {
        let Some(c) = at(call, h.e, h.phi) else {
            continue;
        };
        let here = format!("at e = {}, phi = {}", json_number(h.e), json_number(h.phi));
        let differ = |field, option, first: String, second: String| Difference {
            field,
            option,
            first,
            second,
        };
        match (&h.plan, &c.plan) {
            (Plan::Grid { .. }, Plan::Grid { .. }) => {
                let (hs, cs) = (
                    h.sizes.clone().unwrap_or_default(),
                    c.sizes.clone().unwrap_or_default(),
                );
                if hs.iter().any(|l| !cs.contains(l)) {
                    return Err(differ(
                        "sizes",
                        "--l-over-d",
                        format!("{} {here}", sizes_text(&hs)),
                        sizes_text(&cs),
                    ));
                }
                let added: Vec<f64> = cs.iter().copied().filter(|l| !hs.contains(l)).collect();
                if !added.is_empty() && known == Known::Plan {
                    more.push((
                        "--l-over-d",
                        format!("the sizes {} {here}", sizes_text(&added)),
                    ));
                }
            }
            (
                Plan::Bisect {
                    lo,
                    hi,
                    tolerance,
                    early_stop,
                    modes,
                    ..
                },
                Plan::Bisect {
                    lo: clo,
                    hi: chi,
                    tolerance: ctol,
                    early_stop: cearly,
                    modes: cmodes,
                    ..
                },
            ) => {
                // A line written before `--modes` steered by both: what `None` means.
                let both = || Some(vec![Mode::Vortex, Mode::Cluster]);
                let (m, cm) = (modes.clone().or_else(both), cmodes.clone().or_else(both));
                let json = |v: &Option<Vec<Mode>>| serde_json::to_string(v).unwrap_or_default();
                let checks = [
                    (
                        (lo, hi) != (clo, chi),
                        "ends",
                        "--l-over-d",
                        sizes_text(&[*lo, *hi]),
                        sizes_text(&[*clo, *chi]),
                    ),
                    (
                        tolerance != ctol,
                        "tolerance",
                        "--tolerance",
                        tolerance.clone(),
                        ctol.clone(),
                    ),
                    (
                        early_stop != cearly,
                        "early_stop",
                        "--early-stop",
                        early_stop.to_string(),
                        cearly.to_string(),
                    ),
                    (m != cm, "modes", "--modes", json(&m), json(&cm)),
                ];
                if let Some((_, field, option, first, second)) = checks.into_iter().find(|c| c.0) {
                    return Err(differ(field, option, format!("{first} {here}"), second));
                }
            }
            (hp, _) => {
                let kind = |p: &Plan| match p {
                    Plan::Grid { .. } => "a grid",
                    Plan::Bisect { .. } => "a bisection (--bisect)",
                };
                return Err(differ(
                    "kind",
                    "--bisect",
                    format!("{} {here}", kind(hp)),
                    kind(&c.plan).to_string(),
                ));
            }
        }
        let (hr, cr) = (h.plan.replicas(), c.plan.replicas());
        if cr < hr {
            return Err(differ(
                "replicas",
                "--replicas",
                format!("{hr} {here}"),
                cr.to_string(),
            ));
        }
        if cr > hr && !more.iter().any(|m: &(&str, String)| m.0 == "--replicas") {
            more.push(("--replicas", format!("replicas ({hr} → {cr})")));
        }
    }
    Ok(if more.is_empty() {
        Layout::Same
    } else {
        Layout::Extends(more)
    })
}

/// The layout a folder's lines show (what has run): per (e, φ) the sizes run and the `plan` of
/// most replicas among its lines; a point whose lines state no plan (the oldest lines) takes
/// `fallback`'s plan for that point, since nothing can be checked there.
pub fn layout_of_lines(lines: &[StoredLine], fallback: &[PlanPoint]) -> Vec<PlanPoint> {
    // Per point: its sizes and the plan of most replicas its lines state.
    let mut seen: Vec<(f64, f64, Vec<f64>, Option<Plan>)> = Vec::new();
    for v in lines {
        let i = match seen.iter().position(|p| p.0 == v.e && p.1 == v.phi) {
            Some(i) => i,
            None => {
                seen.push((v.e, v.phi, Vec::new(), None));
                seen.len() - 1
            }
        };
        let p = &mut seen[i];
        if !p.2.contains(&v.l_over_d) {
            p.2.push(v.l_over_d);
        }
        if let Some(plan) = &v.plan {
            if p.3.as_ref().is_none_or(|q| plan.replicas() > q.replicas()) {
                p.3 = Some(plan.clone());
            }
        }
    }
    seen.into_iter()
        .map(|(e, phi, mut sizes, plan)| {
            let plan = plan
                .or_else(|| {
                    fallback
                        .iter()
                        .find(|p| p.e == e && p.phi == phi)
                        .map(|p| p.plan.clone())
                })
                .unwrap_or(Plan::Grid { replicas: 0 });
            sizes.sort_by(f64::total_cmp);
            let grid = matches!(plan, Plan::Grid { .. });
            PlanPoint {
                e,
                phi,
                sizes: grid.then_some(sizes),
                plan,
            }
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// An edmd plan as a scan writes it, without layout and digest (also the plan of
    /// [`super::super::identity`]'s tests).
    pub(crate) fn edmd() -> ScanPlan {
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
            hold_shear: None,
            protocol: None,
            points: None,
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

    fn grid(phi: f64, sizes: &[f64], replicas: usize) -> PlanPoint {
        PlanPoint {
            e: 0.25,
            phi,
            sizes: Some(sizes.to_vec()),
            plan: Plan::Grid { replicas },
        }
    }

    #[test]
    fn a_layout_is_the_same_an_extension_or_refused() {
        let held = [grid(0.1, &[14.0, 16.0], 4)];
        let same = layout_change(&held, &[grid(0.1, &[16.0, 14.0], 4)], Known::Plan);
        assert_eq!(same, Ok(Layout::Same));
        let Ok(Layout::Extends(more)) =
            layout_change(&held, &[grid(0.1, &[14.0, 16.0, 18.0], 8)], Known::Plan)
        else {
            panic!("not an extension");
        };
        let options: Vec<&str> = more.iter().map(|m| m.0).collect();
        assert_eq!(options, ["--l-over-d", "--replicas"]);
        assert_eq!(more[1].1, "replicas (4 → 8)");
        let refused = |call: &[PlanPoint], known| layout_change(&held, call, known).unwrap_err();
        assert_eq!(
            refused(&[grid(0.1, &[14.0, 16.0], 2)], Known::Plan).option,
            "--replicas"
        );
        assert_eq!(
            refused(&[grid(0.1, &[14.0], 4)], Known::Plan).option,
            "--l-over-d"
        );
        assert_eq!(
            refused(&[grid(0.2, &[14.0, 16.0], 4)], Known::Plan).option,
            "--phi"
        );
        // A point added is refused against a plan, but not against lines, which only say what
        // has run; more sizes than the lines hold are no extension either, more replicas are.
        let added = [grid(0.1, &[14.0, 16.0], 4), grid(0.2, &[14.0], 4)];
        assert_eq!(refused(&added, Known::Plan).option, "--phi");
        assert_eq!(layout_change(&held, &added, Known::Lines), Ok(Layout::Same));
        let wider = [grid(0.1, &[14.0, 16.0, 18.0], 4)];
        assert_eq!(layout_change(&held, &wider, Known::Lines), Ok(Layout::Same));
        let deeper = [grid(0.1, &[14.0, 16.0], 5)];
        assert!(matches!(
            layout_change(&held, &deeper, Known::Lines),
            Ok(Layout::Extends(_))
        ));
    }

    #[test]
    fn the_lines_layout_is_what_ran_with_the_plan_of_most_replicas() {
        let line = |l: f64, replicas: Option<usize>| {
            let plan = replicas.map_or(String::new(), |r| {
                format!(r#","plan":{{"kind":"grid","replicas":{r}}}"#)
            });
            StoredLine::parse(&format!(
                r#"{{"e":0.25,"phi":0.1,"l_over_d":{l:?},"replica":0,"collapsed":false,"cpp_reached":1.0,"cpp_target":1.0{plan}}}"#
            ))
            .unwrap()
        };
        let lines = [
            line(16.0, Some(2)),
            line(14.0, Some(4)),
            line(16.0, Some(2)),
        ];
        assert_eq!(layout_of_lines(&lines, &[]), [grid(0.1, &[14.0, 16.0], 4)]);
        // Lines without a plan (the oldest) take the call's: nothing to compare there.
        let call = [grid(0.1, &[14.0], 9)];
        assert_eq!(layout_of_lines(&[line(14.0, None)], &call), call);
    }
}
