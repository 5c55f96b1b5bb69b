//! The run a dump of ours was taken from, as `key=value` pairs of the extended-XYZ comment line:
//! what `run --from` needs to continue that run (docs/run.md "Restarts"; every key with its unit:
//! docs/output-contract.md "Dumps").
//!
//! ASE puts unknown comment-line keys into `atoms.info` and OVITO into the frame's global
//! attributes, so both still read the file (tests/all/ase.rs runs the real ASE on it). Values
//! are plain numbers (Rust's shortest round-trip form, so that a restart reads back the very bits
//! written) or single words; none is `T` or `F`, which ASE would turn into booleans. A file
//! without these keys (an older dump of ours, ASE's, LAMMPS') gives `None` for each.

use std::io::Write;

use super::{Context, DumpError};

/// The keys, in the order they are written.
pub const KEYS: [&str; 16] = [
    "e",
    "phi",
    "engine",
    "seed",
    "velocity_scale",
    "rescale_every",
    "melt_cpp",
    "tc",
    "queue",
    "hold_shear",
    "softness",
    "steps_per_contact",
    "precision",
    "max_neighbours",
    "ln_velocity_scale",
    "ln_time",
];

/// A key's range in [`RunKeys::check`]: its name, its value, whether it is in range, why not.
type Range = (&'static str, Option<f64>, fn(f64) -> bool, &'static str);

/// The value of `tc` when the TC model is off.
pub const TC_OFF: &str = "off";

/// The run parameters a dump carries besides `Time` and `cpp` (each `None` where the file does
/// not say). Engine names, queues and precisions are kept as written; `run --from` checks them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunKeys {
    /// Restitution coefficient e.
    pub e: Option<f64>,
    /// Solids fraction φ of the scene (exact; the box and N give it to round-off).
    pub phi: Option<f64>,
    /// The engine that ran (`edmd`, `dem-cpu`, `dem-gpu`).
    pub engine: Option<String>,
    /// The seed of the initial state the run started from.
    pub seed: Option<u64>,
    /// The cumulative rescaling factor S at the dump: the dump's velocities are S times the
    /// physical ones (its temperature is near T0), so the physical temperature is T/S².
    pub velocity_scale: Option<f64>,
    /// The scene's `rescale_every` (cpp).
    pub rescale_every: Option<f64>,
    /// The elastic melt the run started with (cpp).
    pub melt_cpp: Option<f64>,
    /// The TC model's time (`Some(None)`: off), edmd.
    pub tc: Option<Option<f64>>,
    /// edmd's event queue (`calendar`, `heap`).
    pub queue: Option<String>,
    /// edmd: the shear hold's |n|² bound (`--hold-shear K2`), written only where the run held
    /// the shear modes, so that `run --from` continues the hold (absent: no hold, or a dump from
    /// before the option).
    pub hold_shear: Option<u32>,
    /// dem: softness ε.
    pub softness: Option<f64>,
    /// dem: steps per contact S.
    pub steps_per_contact: Option<f64>,
    /// dem: float precision (`f32`, `f64`).
    pub precision: Option<String>,
    /// dem: the neighbour-list capacity asked for (`--max-neighbours`), where one was.
    pub max_neighbours: Option<u32>,
    /// ln S: exact where S has left f64's range (then `velocity_scale` is absent; issue 24
    /// item 7).
    pub ln_velocity_scale: Option<f64>,
    /// ln of the physical time (`Time`), likewise; absent at time 0.
    pub ln_time: Option<f64>,
}

impl RunKeys {
    /// Whether the file carries none of the keys (an older or a foreign dump).
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// Refuse what no run can have carried (issue 24 item 8: an edited header): every key in its
    /// range, and the clock consistent, given the file's `cpp` and `Time`. The error names the
    /// key and says why, for the caller to put after the option that gave the file.
    pub fn check(&self, cpp: Option<f64>, time: Option<f64>) -> Result<(), String> {
        let bad = |key: &str, v: f64, why: &str| Err(format!("{key}={v}, {why}"));
        let ranges: [Range; 12] = [
            ("cpp", cpp, |x| x >= 0.0, "but a count of collisions is not negative"),
            ("Time", time, |x| x >= 0.0, "but the time since the melt is not negative"),
            ("e", self.e, |x| x > 0.0 && x <= 1.0, "but a restitution coefficient is in (0, 1]"),
            ("phi", self.phi, |x| x > 0.0 && x < 1.0, "but a solids fraction is in (0, 1)"),
            ("velocity_scale", self.velocity_scale, |x| x > 0.0, "but the factor S between the dump's velocities and the physical ones is positive (0 makes the physical temperature infinite, a negative one runs time backwards)"),
            ("rescale_every", self.rescale_every, |x| x > 0.0, "but the cpp between rescalings is positive"),
            ("melt_cpp", self.melt_cpp, |x| x >= 0.0, "but a melt is not negative"),
            ("tc", self.tc.flatten(), |x| x >= 0.0, "but the TC model's time is not negative"),
            ("softness", self.softness, |x| x > 0.0, "but a softness is positive"),
            ("steps_per_contact", self.steps_per_contact, |x| x > 0.0, "but steps per contact are positive"),
            ("max_neighbours", self.max_neighbours.map(f64::from), |x| x > 0.0, "but a neighbour list holds at least one"),
            ("hold_shear", self.hold_shear.map(f64::from), |x| x > 0.0, "but the shear hold's |n|² bound is at least 1"),
        ];
        for (key, value, ok, why) in ranges {
            match value {
                Some(v) if !ok(v) => return bad(key, v, why),
                _ => {}
            }
        }
        if let (Some(c), Some(t)) = (cpp, time) {
            if (c > 0.0) != (t > 0.0) {
                return Err(format!(
                    "Time={t} at cpp={c}, but time passes with every collision (both are 0 at the start, neither after)"
                ));
            }
        }
        // A logarithm and its plain value, both written, agree to round-off (the plain one is
        // written only where it fits f64, and then its logarithm is its ln exactly).
        let pairs = [
            (
                "ln_velocity_scale",
                self.ln_velocity_scale,
                "velocity_scale",
                self.velocity_scale,
            ),
            ("ln_time", self.ln_time, "Time", time),
        ];
        for (ln_key, ln, key, plain) in pairs {
            if let (Some(l), Some(p)) = (ln, plain) {
                // The plain values passed the ranges above, so p.ln() is a number or −∞ (p = 0).
                if (p.ln() - l).abs() > 1e-12 * l.abs().max(1.0) {
                    return Err(format!(
                        "{ln_key}={l}, but {key}={p} has the logarithm {}: the two say different things",
                        p.ln()
                    ));
                }
            }
        }
        Ok(())
    }

    /// Write the keys that are set, each as ` key=value` (a leading space each).
    pub fn write(&self, out: &mut impl Write) -> std::io::Result<()> {
        let words = |out: &mut dyn Write, key: &str, v: &Option<String>| match v {
            Some(v) => write!(out, " {key}={v}"),
            None => Ok(()),
        };
        // Numbers people read (e, φ, S, …) in plain form, the ones that span decades in
        // scientific form (a plain 1e300 would be 301 digits); both round-trip exactly.
        let plain = |out: &mut dyn Write, key: &str, v: Option<f64>| match v {
            Some(v) => write!(out, " {key}={v}"),
            None => Ok(()),
        };
        plain(out, "e", self.e)?;
        plain(out, "phi", self.phi)?;
        words(out, "engine", &self.engine)?;
        if let Some(s) = self.seed {
            write!(out, " seed={s}")?;
        }
        if let Some(s) = self.velocity_scale {
            write!(out, " velocity_scale={s:e}")?;
        }
        plain(out, "rescale_every", self.rescale_every)?;
        plain(out, "melt_cpp", self.melt_cpp)?;
        match self.tc {
            Some(Some(tc)) => write!(out, " tc={tc:e}")?,
            Some(None) => write!(out, " tc={TC_OFF}")?,
            None => {}
        }
        words(out, "queue", &self.queue)?;
        if let Some(k2) = self.hold_shear {
            write!(out, " hold_shear={k2}")?;
        }
        plain(out, "softness", self.softness)?;
        plain(out, "steps_per_contact", self.steps_per_contact)?;
        words(out, "precision", &self.precision)?;
        if let Some(m) = self.max_neighbours {
            write!(out, " max_neighbours={m}")?;
        }
        plain(out, "ln_velocity_scale", self.ln_velocity_scale)?;
        plain(out, "ln_time", self.ln_time)?;
        Ok(())
    }

    /// Read the keys from the comment line's pairs (`get` finds a key's value); a key present
    /// with a value of the wrong kind is a parse error on line 2.
    pub(crate) fn read<'a>(
        cx: &Context,
        get: impl Fn(&str) -> Option<&'a str>,
    ) -> Result<Self, DumpError> {
        let number = |key: &str| -> Result<Option<f64>, DumpError> {
            get(key)
                .map(|v| cx.float(2, &format!("{key}=<number>"), v))
                .transpose()
        };
        let whole = |key: &str| -> Result<Option<u64>, DumpError> {
            get(key)
                .map(|v| {
                    v.parse::<u64>()
                        .map_err(|_| cx.err(2, format!("{key}=<a whole number ≥ 0>"), v))
                })
                .transpose()
        };
        let word = |key: &str| get(key).map(str::to_string);
        let tc = match get("tc") {
            None => None,
            Some(v) if v.eq_ignore_ascii_case(TC_OFF) => Some(None),
            Some(v) => Some(Some(cx.float(
                2,
                &format!("tc=<number> or tc={TC_OFF}"),
                v,
            )?)),
        };
        let small = |key: &str| -> Result<Option<u32>, DumpError> {
            whole(key)?
                .map(|m| {
                    u32::try_from(m).map_err(|_| {
                        cx.err(
                            2,
                            format!("{key}=<a whole number below 2^32>"),
                            &m.to_string(),
                        )
                    })
                })
                .transpose()
        };
        let max_neighbours = small("max_neighbours")?;
        Ok(Self {
            e: number("e")?,
            phi: number("phi")?,
            engine: word("engine"),
            seed: whole("seed")?,
            velocity_scale: number("velocity_scale")?,
            rescale_every: number("rescale_every")?,
            melt_cpp: number("melt_cpp")?,
            tc,
            queue: word("queue"),
            hold_shear: small("hold_shear")?,
            softness: number("softness")?,
            steps_per_contact: number("steps_per_contact")?,
            precision: word("precision"),
            max_neighbours,
            ln_velocity_scale: number("ln_velocity_scale")?,
            ln_time: number("ln_time")?,
        })
    }
}
