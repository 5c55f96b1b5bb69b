//! `granhcs-gpu adapters`: the wgpu adapters (placeholder until the GPU module lands).

/// Options of `adapters`.
#[derive(Debug, clap::Args)]
pub struct AdaptersArgs {}

/// Run `adapters`.
pub fn run(_args: AdaptersArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet")
}
