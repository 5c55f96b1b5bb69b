//! The command line: subcommands, their dispatch, and how errors become exit codes.
//!
//! Every subcommand lives in its own file with an `Args` struct (clap derive) and a `run`
//! function. Errors reach [`main_with_args`], which prints exactly one line `error: …` and returns
//! exit code 2 for bad input ([`InputError`], or a command line clap rejects) and 1 otherwise.

pub mod adapters;
pub mod args;
pub mod bench;
pub mod detect;
pub mod merge;
pub mod run;
pub mod scan;
pub mod spectra;
pub mod theory;
pub mod transport;
pub mod wrote;

use std::ffi::OsString;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::error::{InputError, EXIT_BAD_INPUT, EXIT_FAILURE};

/// Freely cooling granular gases: when do they turn unstable to vortices and clusters, and what
/// does kinetic theory say?
#[derive(Debug, Parser)]
#[command(name = "granhcs-gpu", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands (docs/output-contract.md). Each is added when it does real work.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate one scene (default: e = 0.4, phi = 0.05, N = 2096, 400 cpp) and print the verdict.
    Run(Box<run::RunArgs>),
    /// Replica scan of the critical L/d over (e, phi, L/d): replicas.jsonl, report.json, the plot.
    Scan(Box<scan::ScanArgs>),
    /// Combine scan shards (replicas.jsonl of several folders) and rebuild the report.
    Merge(merge::MergeArgs),
    /// Judge the spectra a scan stored (--keep-spectra) again with the paper's detector and variants of it.
    Detect(detect::DetectArgs),
    /// Kinetic theory: transport coefficients, critical lengths L_vortex/d and L_cluster/d, growth rates.
    Theory(theory::TheoryArgs),
    /// Transport at finite k from the particles: C⊥(k,t), nu(k), heat and sound modes at the box's lowest wave vectors, beside Enskog.
    Transport(Box<transport::TransportArgs>),
    /// Spectra R(s), P(s), P⊥(s) of a particle dump (extended XYZ or LAMMPS), ours or another program's.
    Spectra(spectra::SpectraArgs),
    /// Time the engines on identical systems (collisions/s, particle-steps/s, s per 100 cpp, ratios); --trade: error against cost.
    Bench(Box<bench::BenchArgs>),
    /// List the wgpu adapters (GPUs and software drivers) and say which one would be used.
    Adapters(adapters::AdaptersArgs),
}

/// Run a parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run(args) => run::run(*args),
        Command::Scan(args) => scan::run(*args),
        Command::Merge(args) => merge::run(args),
        Command::Detect(args) => detect::run(args),
        Command::Theory(args) => theory::run(args),
        Command::Bench(args) => bench::run(*args),
        Command::Adapters(args) => adapters::run(args),
        Command::Spectra(args) => spectra::run(args),
        Command::Transport(args) => transport::run(*args),
    }
}

/// Parse `args`, run, print any error as one line, and return the exit code.
pub fn main_with_args<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(err) => {
            use clap::error::ErrorKind;
            if matches!(
                err.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = err.print();
                return if err.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    ExitCode::from(EXIT_BAD_INPUT)
                } else {
                    ExitCode::SUCCESS
                };
            }
            eprintln!("{}", one_line_clap_error(&err));
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
    // The A/B switches of dem-gpu's kernels (GRANHCS_GPU_VARIANTS, src/dem/gpu/variants.rs): a
    // bad value is bad input, said before any work.
    if let Err(reason) = crate::engine::check_environment() {
        eprintln!("error: {reason}");
        return ExitCode::from(EXIT_BAD_INPUT);
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            if let Some(input) = err.downcast_ref::<InputError>() {
                eprintln!("error: {input}");
                ExitCode::from(EXIT_BAD_INPUT)
            } else {
                eprintln!("error: {}", one_line(&err));
                ExitCode::from(EXIT_FAILURE)
            }
        }
    }
}

/// The error and its causes on one line, "while X: because Y", each cause said once: an error
/// whose message already quotes its source (`{path}: {source}`, as most of ours do) would
/// otherwise print it twice ("No space left on device (os error 28): No space left on device
/// (os error 28)", issue 24 item 12), which anyhow's `{:#}` does. Public for the Python
/// package, whose errors say the same line.
pub fn one_line(err: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// `println!` for status lines that must not panic on a closed pipe (`granhcs-gpu run | head`):
/// the results are in files by then, so a reader that stopped listening loses nothing.
macro_rules! outln {
    ($($arg:tt)*) => {{
        let _ = $crate::cli::write_stdout(&format!("{}\n", format_args!($($arg)*)));
    }};
}
pub(crate) use outln;

/// Write `text` to stdout. A closed pipe (`granhcs-gpu … | head`, `| grep -q`) is not an error
/// worth a panic or a message: the reader has what it wanted.
pub fn write_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(anyhow::Error::new(e).context("writing to stdout")),
        Ok(()) => Ok(()),
    }
}

/// What clap says of a whole number it could not parse (Rust's `ParseIntError` text, "invalid
/// digit found in string" for `--n -5`), in the words of the user's input instead.
fn whole_number_reason(err: &clap::Error) -> Option<&'static str> {
    use std::error::Error;
    use std::num::IntErrorKind;
    let parse = err.source()?.downcast_ref::<std::num::ParseIntError>()?;
    Some(match parse.kind() {
        IntErrorKind::Empty => "a whole number is needed, and the value is empty",
        IntErrorKind::PosOverflow | IntErrorKind::NegOverflow => "a whole number, but too large",
        _ => "a whole number is needed (digits only: no sign, no decimal point, no exponent)",
    })
}

/// Clap's messages span several lines (usage, tips); keep the `error:` line, the list of allowed
/// values and clap's tips (`tip: a similar argument exists: '--n'`), joined into one line (public
/// for the Python package, which parses its keywords as this command line).
pub fn one_line_clap_error(err: &clap::Error) -> String {
    let mut text = err.render().to_string();
    if let (Some(reason), Some(parse)) = (whole_number_reason(err), std::error::Error::source(err))
    {
        text = text.replace(&parse.to_string(), reason);
    }
    let mut parts: Vec<String> = Vec::new();
    // After "the following required arguments were not provided:" clap lists them one per
    // indented line: those are the options to name, so they join the line (comma-separated).
    let mut listing = false;
    for line in text.lines().map(str::trim) {
        if line.starts_with("tip:") {
            if let Some(last) = parts.last_mut() {
                last.push(';');
            }
            parts.push(line.to_string());
        } else if line.starts_with("error:") || line.starts_with("[possible values:") {
            listing = line.ends_with("not provided:");
            parts.push(line.to_string());
        } else if listing && !line.is_empty() {
            let sep = if parts.last().is_some_and(|p| p.ends_with(':')) {
                ""
            } else {
                ","
            };
            if let Some(last) = parts.last_mut() {
                last.push_str(sep);
            }
            parts.push(line.to_string());
        } else {
            listing = false;
        }
    }
    if parts.is_empty() {
        parts.push(format!(
            "error: {}",
            text.lines().next().unwrap_or("invalid command line")
        ));
    }
    parts.join(" ")
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    /// The one line the program prints for `args`, which clap rejects.
    fn refusal(args: &[&str]) -> String {
        let err = super::Cli::try_parse_from(args).unwrap_err();
        super::one_line_clap_error(&err)
    }

    #[test]
    fn a_bad_whole_number_and_a_misspelt_option_are_said_in_the_users_words() {
        // Issue 27 item 4: `--n -5` said "invalid digit found in string", and `--nn` gave no hint.
        let line = refusal(&["granhcs-gpu", "run", "--n", "-5"]);
        assert!(
            line.contains("'--n <N>'") && line.contains("a whole number is needed"),
            "{line}"
        );
        assert!(!line.contains("invalid digit"), "{line}");
        let line = refusal(&["granhcs-gpu", "run", "--n", "99999999999999999999999"]);
        assert!(line.contains("too large"), "{line}");
        let line = refusal(&["granhcs-gpu", "scan", "--replicass", "4"]);
        assert!(
            line.contains("'--replicass'") && line.contains("'--replicas'"),
            "{line}"
        );
        assert_eq!(line.lines().count(), 1, "{line}");
    }

    #[test]
    fn a_cause_already_in_the_message_is_said_once_and_a_new_one_is_joined() {
        // An error whose message quotes its source, as ScanError::Io does ("{path}: {source}").
        #[derive(Debug, thiserror::Error)]
        #[error("{path}: {source}")]
        struct Quoting {
            path: String,
            source: std::io::Error,
        }
        let full = || std::io::Error::other("No space left on device (os error 28)");
        let err = anyhow::Error::new(Quoting {
            path: "out/replicas.jsonl".into(),
            source: full(),
        });
        assert_eq!(
            super::one_line(&err),
            "out/replicas.jsonl: No space left on device (os error 28)"
        );
        // A context over a plain cause still reads "while X: because Y".
        let err = anyhow::Error::new(full()).context("writing the report");
        assert_eq!(
            super::one_line(&err),
            "writing the report: No space left on device (os error 28)"
        );
    }
}
