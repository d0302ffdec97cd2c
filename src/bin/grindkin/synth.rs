//! `grindkin synth`: regenerate the bundled reconstructed datasets.

use crate::common::overwrite;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use grindkin::synth::recipes;
use std::path::PathBuf;

/// Which dataset to generate.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Recipe {
    /// The thesis's five mono-sized malachite feeds (ore-data/malachite).
    Malachite,
    /// Gold ores S, L, N and blends A-D (ore-data/gold-blends).
    GoldBlends,
}

/// Arguments of `grindkin synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// The dataset to generate.
    recipe: Recipe,
    /// Output dataset folder.
    #[arg(long)]
    out: PathBuf,
    /// Random seed (defaults to the seed of the bundled data).
    #[arg(long)]
    seed: Option<u64>,
    /// Replace an existing folder's files.
    #[arg(long)]
    force: bool,
}

pub fn run(args: SynthArgs) -> Result<()> {
    let (data, seed) = match args.recipe {
        Recipe::Malachite => {
            let seed = args.seed.unwrap_or(recipes::MALACHITE_SEED);
            (recipes::malachite(seed)?, seed)
        }
        Recipe::GoldBlends => {
            let seed = args.seed.unwrap_or(recipes::GOLD_BLENDS_SEED);
            (recipes::gold_blends(seed)?, seed)
        }
    };
    data.write(&args.out, overwrite(args.force))
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "wrote {} ({} sieve rows, seed {seed}): dataset.toml, sieves.csv, truth.toml, README.md",
        args.out.display(),
        data.records.len()
    );
    Ok(())
}
