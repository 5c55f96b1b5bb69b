//! `granhcs-gpu theory`: kinetic-theory tables (placeholder until the theory module lands).

/// Options of `theory`.
#[derive(Debug, clap::Args)]
pub struct TheoryArgs {}

/// Run `theory`.
pub fn run(_args: TheoryArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet")
}
