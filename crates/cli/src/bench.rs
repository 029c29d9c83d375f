//! `stair bench`: being written.
#[derive(clap::Args)]
pub struct BusArgs {}
pub fn bus(_args: &BusArgs) -> anyhow::Result<()> {
    anyhow::bail!("not written yet")
}
