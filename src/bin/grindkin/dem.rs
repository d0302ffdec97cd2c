//! `grindkin dem ...`: placeholder until the DEM issue lands.

use clap::Subcommand;
use std::path::PathBuf;

/// DEM subcommands.
#[derive(Subcommand)]
pub enum DemCommand {
    /// Run a DEM case from a TOML config.
    Run {
        /// The case configuration.
        config: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
}

pub fn run(cmd: DemCommand) -> anyhow::Result<()> {
    match cmd {
        DemCommand::Run { .. } => anyhow::bail!("the DEM engine is not built yet"),
    }
}
