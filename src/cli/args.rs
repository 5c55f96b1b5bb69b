//! Parsers and validators for values shared by several subcommands: number lists, paths (the
//! ranges of e and φ are [`crate::ranges`]'s, shared with scene files).
//!
//! A LIST is `0.25`, `0.25,0.4` or `start:stop:step` (stop included when it lies on the grid,
//! within a relative 1e-9 of a step, so `0.05:0.15:0.05` gives three values despite round-off), each
//! value rounded to the decimals typed (so the grid holds 0.12, not 0.12000000000000001).

use std::path::Path;

use crate::error::InputError;

/// The most values one LIST may expand to: beyond this a typo (a step of 1e-9) is far likelier
/// than intent, and the work would not finish.
pub const MAX_LIST_LEN: usize = 100_000;

/// Parse one finite number given for `option`.
pub fn parse_number(option: &str, text: &str) -> Result<f64, InputError> {
    let trimmed = text.trim();
    let value: f64 = trimmed
        .parse()
        .map_err(|_| InputError::new(option, format!("'{trimmed}' is not a number")))?;
    if !value.is_finite() {
        return Err(InputError::new(
            option,
            format!("'{trimmed}' is not a finite number (NaN and inf are not allowed)"),
        ));
    }
    Ok(value)
}

/// Parse a LIST (`x`, `x,y,…` or `start:stop:step`) given for `option`.
pub fn parse_list(option: &str, text: &str) -> Result<Vec<f64>, InputError> {
    let text = text.trim();
    if text.is_empty() {
        return Err(InputError::new(
            option,
            "empty list: give a value, a comma list or start:stop:step",
        ));
    }
    if text.contains(':') {
        let parts: Vec<&str> = text.split(':').collect();
        if parts.len() != 3 {
            return Err(InputError::new(
                option,
                format!("'{text}' is not a range: write start:stop:step, e.g. 0.05:0.15:0.05"),
            ));
        }
        let start = parse_number(option, parts[0])?;
        let stop = parse_number(option, parts[1])?;
        let step = parse_number(option, parts[2])?;
        let values = expand_range(option, start, stop, step)?;
        // start + i·step carries binary round-off (0.05 + 0.07 = 0.12000000000000001): round each
        // value to the decimals the user typed, so the grid holds the numbers of the command line.
        return Ok(match (typed_decimals(parts[0]), typed_decimals(parts[2])) {
            (Some(a), Some(b)) => values
                .into_iter()
                .map(|v| round_to_decimals(v, a.max(b)))
                .collect(),
            _ => values,
        });
    }
    text.split(',')
        .map(|part| {
            if part.trim().is_empty() {
                Err(InputError::new(
                    option,
                    format!("'{text}' has an empty entry between commas"),
                ))
            } else {
                parse_number(option, part)
            }
        })
        .collect()
}

/// Expand `start:stop:step` into its values, stop included when it is on the grid.
fn expand_range(option: &str, start: f64, stop: f64, step: f64) -> Result<Vec<f64>, InputError> {
    if step <= 0.0 {
        return Err(InputError::new(
            option,
            format!("range step must be positive, got {step}"),
        ));
    }
    if stop < start {
        return Err(InputError::new(
            option,
            format!("reversed range: stop {stop} is below start {start}"),
        ));
    }
    let intervals = (stop - start) / step;
    if intervals + 1.0 > MAX_LIST_LEN as f64 {
        return Err(InputError::new(
            option,
            format!(
                "range {start}:{stop}:{step} has {:.0} values, more than {MAX_LIST_LEN}: use a larger step",
                intervals.floor() + 1.0
            ),
        ));
    }
    let count = (intervals + 1e-9).floor() as usize + 1;
    // Values are start + i·step (not a running sum) so round-off does not accumulate.
    Ok((0..count).map(|i| start + i as f64 * step).collect())
}

/// The decimals a number was typed with (`0.05` → 2, `1e-4` → 4, `2.5e3` → 0); `None` beyond 17,
/// where no decimal rounding can be exact.
fn typed_decimals(text: &str) -> Option<usize> {
    let t = text.trim().to_ascii_lowercase();
    let (mantissa, exponent) = match t.split_once('e') {
        Some((m, x)) => (m.to_string(), x.parse::<i64>().ok()?),
        None => (t.clone(), 0),
    };
    let after_point = mantissa.split_once('.').map_or(0, |(_, f)| f.len()) as i64;
    let d = (after_point - exponent).max(0);
    (d <= 17).then_some(d as usize)
}

/// `v` rounded to `decimals` decimal places (the nearest double to that decimal number).
fn round_to_decimals(v: f64, decimals: usize) -> f64 {
    format!("{v:.decimals$}").parse().unwrap_or(v)
}

/// Check that an output file can be created: its folder must exist.
pub fn check_output_file(option: &str, path: &Path) -> Result<(), InputError> {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => return Ok(()),
    };
    if !parent.is_dir() {
        return Err(InputError::new(
            option,
            format!(
                "the folder '{}' of '{}' does not exist: create it or choose another path",
                parent.display(),
                path.display()
            ),
        ));
    }
    Ok(())
}

/// `x` with `decimals` decimals, never `-0.000…`: a value that rounds to zero is written as zero
/// whatever its sign (a measured cooling rate of −2·10⁻⁷ at e = 1 is no cooling, not a negative
/// one; issue 27 item 4).
pub fn fixed(x: f64, decimals: usize) -> String {
    let text = format!("{x:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => text,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_value_that_rounds_to_zero_is_written_without_a_sign() {
        assert_eq!(super::fixed(-2e-7, 4), "0.0000");
        assert_eq!(super::fixed(-0.0, 5), "0.00000");
        assert_eq!(super::fixed(-0.00006, 4), "-0.0001");
        assert_eq!(super::fixed(0.32308, 3), "0.323");
    }

    use super::*;

    #[test]
    fn a_range_includes_its_stop_despite_round_off() {
        let v = parse_list("--phi", "0.05:0.15:0.05").unwrap();
        assert_eq!(v.len(), 3);
        assert!((v[2] - 0.15).abs() < 1e-15);
    }

    #[test]
    fn a_range_gives_the_decimals_typed() {
        // 0.05 + 0.07 is 0.12000000000000001 in binary: the grid must hold the 0.12 typed.
        assert_eq!(
            parse_list("--e", "0.05:0.12:0.07").unwrap(),
            vec![0.05, 0.12]
        );
        let phis = parse_list("--phi", "0.01:0.45:0.01").unwrap();
        assert_eq!(phis.len(), 45);
        for (i, phi) in phis.iter().enumerate() {
            let typed: f64 = format!("0.{:02}", i + 1).parse().unwrap();
            assert_eq!(*phi, typed, "value {i}");
        }
        assert_eq!(
            parse_list("--x", "1e-4:3e-4:1e-4").unwrap(),
            vec![1e-4, 2e-4, 3e-4]
        );
    }

    #[test]
    fn lists_and_single_values_parse() {
        assert_eq!(parse_list("--e", "0.25").unwrap(), vec![0.25]);
        assert_eq!(parse_list("--e", "0.25, 0.4").unwrap(), vec![0.25, 0.4]);
    }

    #[test]
    fn malformed_lists_name_the_option() {
        for bad in [
            "", "0.2,,0.3", "1:0:0.1", "0:1:0", "0:1:-0.1", "nan", "inf", "0:1", "abc",
        ] {
            let err = parse_list("--phi", bad).unwrap_err();
            assert_eq!(err.option, "--phi", "{bad}");
        }
    }
}

/// A scan's or merge's error as the command returns it: bad input stays an [`InputError`] (one
/// line, exit code 2; [`crate::cli::main_with_args`] finds it by its type).
pub fn scan_error(e: crate::scan::ScanError) -> anyhow::Error {
    match e {
        crate::scan::ScanError::Input(input) => input.into(),
        other => other.into(),
    }
}

/// `--tc`, the TC model, as `run`, `scan` and `bench` take it (one flag, one help text, one
/// check: [`crate::ranges::positive`], where the scene or plan is checked).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct TcArgs {
    /// TC model (Luding & McNamara 1998) against inelastic collapse on edmd: collisions within TC
    /// (rescaled time units d/√(T0/m)) of a partner's previous one are elastic [default: off;
    /// 1e-4 when given without a value].
    #[arg(long, value_name = "TC", num_args = 0..=1, default_missing_value = "1e-4")]
    pub tc: Option<f64>,
}

/// `--seed`, the seed of the initial state, as `run` and `bench` take it (one flag, one help
/// text; `scan` derives every replica's seed from a scan seed of its own).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct SeedArgs {
    /// Seed of the initial state [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
}

/// `--hold-shear`, the shear hold, as `run` and `scan` take it (one flag, one help text; the
/// check is [`crate::protocol::shear_hold::check`], where the scene is resolved).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct HoldArgs {
    /// edmd: at every rescaling take the transverse current of every wave vector with
    /// 1 ≤ |n|² ≤ K2 out of the velocities (longitudinal currents kept, momentum zero), so no
    /// vortex grows there; the energy removed is the `shear_removed` column (docs/run.md
    /// "Holding the shear modes down") [default: off].
    #[arg(long, value_name = "K2")]
    pub hold_shear: Option<u32>,
}

/// `--no-time-limit`, as every command that admits work takes it (`run`, `scan`, `bench`): the
/// one admission (`engine::admission::admit`) then says a prediction beyond its bound instead of
/// refusing it.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct AdmissionArgs {
    /// Run even when the predicted wall time is beyond the 7-day bound of the admission (the
    /// prediction is still printed; memory that does not fit is still refused) [default: off].
    #[arg(long)]
    pub no_time_limit: bool,
}

/// The engine options `run` and `scan` share (flattened into both; `bench` takes the dem
/// settings as LISTs and flattens `DeviceArgs`). Their help texts say each default in one
/// `[default: …]` (tests/all/cli_messages.rs holds them to the code's constants).
#[derive(Debug, Clone, clap::Args)]
pub struct DemArgs {
    /// dem: softness ε = t_c/t_E, the contact time over the Enskog mean free time at T0
    /// [default: 0.01, the setting validated against edmd].
    #[arg(long, value_name = "EPS")]
    pub softness: Option<f64>,
    /// dem: time steps per contact S, dt = t_c/S [default: 30, from the measured speed–accuracy
    /// trade and the restitution's spread over the contact phase, docs/run.md].
    #[arg(long, value_name = "S")]
    pub steps_per_contact: Option<f64>,
    /// dem: float precision [default: f64 on dem-cpu (as fast as f32 there), f32 on dem-gpu].
    #[arg(long, value_enum)]
    pub precision: Option<crate::precision::Precision>,
    /// `--adapter` and `--max-neighbours`.
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// The device options every command that runs an engine takes (`run`, `scan`, `bench`).
#[derive(Debug, Clone, clap::Args)]
pub struct DeviceArgs {
    /// dem-gpu: adapter to use (a case-insensitive part of its name, see `adapters`)
    /// [default: the best device type].
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
    /// dem: neighbour-list capacity per particle [default: twice the expected count plus 16,
    /// grown on dem-cpu, an error naming this option on dem-gpu].
    #[arg(long, value_name = "M")]
    pub max_neighbours: Option<u32>,
}

impl DemArgs {
    /// The options as the engine layer takes them; `edmd_only`: the edmd-only options given.
    pub fn options(&self, edmd_only: Vec<&'static str>) -> crate::engine::EngineOptions {
        crate::engine::EngineOptions {
            softness: self.softness,
            steps_per_contact: self.steps_per_contact,
            precision: self.precision,
            max_neighbours: self.device.max_neighbours,
            adapter: self.device.adapter.clone(),
            edmd_only,
        }
    }
}
