//! The identity of a scan's replicas (issue 24 items 4 and 16): every replica line carries its
//! scan's seed (`scan_seed`) and a protocol digest (`protocol`), so a folder is checkable line by
//! line without its scan.json, and a line written before these keys existed gets the same digest
//! derived from its own keys ([`Protocol::of_line`]) or from its folder's scan.json
//! ([`Protocol::of_plan`]).

use serde::Serialize;

use super::line::StoredLine;
use super::plan::ScanPlan;
use crate::protocol::Scene;

/// Everything besides a replica's own coordinates that determines its trajectory and its
/// verdicts; its canonical JSON (these fields in this order, compact, numbers in serde_json's
/// shortest round-trip form) is what [`Protocol::digest`] hashes.
///
/// In: the engine and its options (the dem setting, `--max-neighbours`, edmd's `--tc` and
/// event queue), the run length, the sampling (the detector and the growth fits read the
/// samples), and the scene keys a scan does not expose but a replica runs with (the elastic
/// melt, the rescaling interval), so that a version with other defaults is not pooled.
///
/// Out, each for a reason:
/// - e, φ, L/d, the replica index and its seed: the line's own coordinates, stated by every line
///   (the seed is checked against `scan_seed` by [`super::grid::replica_seed`]);
/// - the scan seed: its own key `scan_seed`, so that a refusal can say which seed;
/// - the sizes, the replica count and a bisection's ends, tolerance, early stop and modes: they
///   choose which replicas run, not what one replica is, and `--extend` changes the first two
///   (the line's `plan` states them);
/// - the adapter, `--jobs`, `--shard`, the version and git revision: where and how it ran, so
///   shards run on other machines and a resume by a newer build stay one scan.
/// - `--keep-spectra`: it stores what the replica's detector read, without changing the run, so a
///   folder resumed with or without it is one scan (`detect` counts the lines without spectra).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Protocol {
    /// The engine's name.
    pub engine: String,
    /// cpp after the melt (`--cpp`).
    pub cpp: f64,
    /// cpp between samples (`--sample-every`).
    pub sample_every: f64,
    /// The elastic melt's cpp (the scene's `melt_cpp`).
    pub melt_cpp: f64,
    /// The scene's `rescale_every`.
    pub rescale_every: f64,
    /// edmd's event queue (`None` on the dem engines, which have none).
    pub queue: Option<String>,
    /// edmd's TC model (`--tc`; `None`: off, and on the dem engines).
    pub tc: Option<f64>,
    /// dem: `--softness` (`None` on edmd).
    pub softness: Option<f64>,
    /// dem: `--steps-per-contact`.
    pub steps_per_contact: Option<f64>,
    /// dem: `--precision`.
    pub precision: Option<String>,
    /// dem: `--max-neighbours` (`None`: the engine's default).
    pub max_neighbours: Option<u32>,
    /// edmd's shear hold (`--hold-shear K2`): another protocol. Left out of the canonical JSON
    /// where off, so every digest of a scan without it is the one it always was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hold_shear: Option<u32>,
}

/// FNV-1a, 64 bits: a short hash that is the same on every platform and release (std's
/// `DefaultHasher` promises neither).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The queue's name as the scene writes it (`"calendar"`).
fn queue_name(engine: &str, queue: Option<&str>) -> Option<String> {
    (engine == "edmd").then(|| queue.unwrap_or_default().to_string())
}

impl Protocol {
    /// The protocol of a scan plan, with the scene keys the scan leaves at their defaults (as
    /// the runner's scenes do); `None` where the plan does not state a field (a plan written
    /// before the field existed).
    pub fn of_plan(plan: &ScanPlan) -> Option<Self> {
        let engine = plan.engine.clone()?;
        let scene = Scene::default();
        let queue = serde_json::to_value(scene.queue).ok();
        Some(Protocol {
            queue: queue_name(&engine, queue.as_ref().and_then(|q| q.as_str())),
            cpp: plan.cpp?,
            sample_every: plan.sample_every?,
            melt_cpp: scene.melt_cpp,
            rescale_every: scene.rescale_every,
            tc: plan.tc?,
            softness: plan.softness?,
            steps_per_contact: plan.steps_per_contact?,
            precision: plan.precision.clone()?,
            max_neighbours: plan.max_neighbours?,
            hold_shear: plan.hold_shear,
            engine,
        })
    }

    /// The protocol a replica line states in its own keys (every line since the scene was
    /// recorded in it; an edmd line has no dem keys, which then are `None`, as in
    /// [`Protocol::of_plan`]); `None` where a line lacks one.
    pub fn of_line(line: &StoredLine) -> Option<Self> {
        let engine = line.engine.clone()?;
        let scene = line.scene.as_ref()?;
        let dem = engine != "edmd";
        // A dem line states its options (`null` or a value); an edmd line states none.
        let stated = |present: bool| if dem { present } else { true };
        if !stated(
            line.softness.is_some()
                && line.steps_per_contact.is_some()
                && line.precision.is_some()
                && line.max_neighbours.is_some(),
        ) {
            return None;
        }
        Some(Protocol {
            queue: queue_name(&engine, Some(scene.queue.as_deref()?)),
            cpp: line.cpp_target,
            sample_every: scene.sample_every?,
            melt_cpp: scene.melt_cpp?,
            rescale_every: scene.rescale_every?,
            tc: scene.tc?,
            softness: line.softness.flatten(),
            steps_per_contact: line.steps_per_contact.flatten(),
            precision: line.precision.clone().flatten(),
            max_neighbours: line.max_neighbours.flatten(),
            hold_shear: scene.hold_shear,
            engine,
        })
    }

    /// The digest: FNV-1a 64 of the canonical JSON, as 16 lower-case hex digits.
    pub fn digest(&self) -> String {
        let text = serde_json::to_string(self).unwrap_or_default();
        format!("{:016x}", fnv1a64(text.as_bytes()))
    }
}

/// A line's protocol digest: the one it states, else the one its keys imply (a line written
/// before `protocol` existed); `None` where neither is known.
pub fn line_protocol(line: &StoredLine) -> Option<String> {
    line.protocol
        .clone()
        .or_else(|| Protocol::of_line(line).map(|p| p.digest()))
}

#[cfg(test)]
mod tests {
    use super::super::plan::tests::edmd;
    use super::*;

    #[test]
    fn fnv1a64_is_the_published_function() {
        // The FNV test vectors (Fowler, Noll, Vo: "FNV-1a 64", the empty string and "a").
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn the_digest_is_stable_and_names_the_physics_only() {
        let p = Protocol::of_plan(&edmd()).unwrap();
        // Pinned: a change of the canonical form would split every existing scan in two.
        assert_eq!(
            serde_json::to_string(&p).unwrap(),
            r#"{"engine":"edmd","cpp":50.0,"sample_every":10.0,"melt_cpp":10.0,"rescale_every":1.0,"queue":"calendar","tc":null,"softness":null,"steps_per_contact":null,"precision":null,"max_neighbours":null}"#
        );
        assert_eq!(p.digest().len(), 16);
        assert_eq!(p.digest(), Protocol::of_plan(&edmd()).unwrap().digest());
        // The seed is not in it (it has its own key); the run length is.
        let other_seed = ScanPlan {
            seed: Some(8),
            ..edmd()
        };
        assert_eq!(Protocol::of_plan(&other_seed).unwrap().digest(), p.digest());
        let longer = ScanPlan {
            cpp: Some(60.0),
            ..edmd()
        };
        assert_ne!(Protocol::of_plan(&longer).unwrap().digest(), p.digest());
        // A plan that does not state a field has no digest.
        let older = ScanPlan { tc: None, ..edmd() };
        assert_eq!(Protocol::of_plan(&older), None);
    }

    #[test]
    fn a_line_without_the_keys_implies_its_plans_digest() {
        let line = StoredLine::parse(
            r#"{"engine":"edmd","e":0.25,"phi":0.05,"l_over_d":10.0,"replica":0,"collapsed":false,"cpp_reached":50.0,"cpp_target":50.0,"scene":{"sample_every":10.0,"rescale_every":1.0,"melt_cpp":10.0,"tc":null,"queue":"calendar"}}"#,
        )
        .unwrap();
        let from_plan = Protocol::of_plan(&edmd()).unwrap().digest();
        assert_eq!(line_protocol(&line), Some(from_plan.clone()));
        // A dem line that lacks its dem keys implies nothing.
        let dem = StoredLine::parse(&line.text.replace("\"edmd\"", "\"dem-cpu\"")).unwrap();
        assert_eq!(line_protocol(&dem), None);
        // A stated digest is taken as stated.
        let text = &line.text[..line.text.len() - 1];
        let stated = StoredLine::parse(&format!(r#"{text},"protocol":"00"}}"#)).unwrap();
        assert_eq!(line_protocol(&stated).as_deref(), Some("00"));
    }
}
