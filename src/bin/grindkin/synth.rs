//! `grindkin synth`: regenerate the bundled reconstructed datasets.

use crate::common::overwrite;
use anyhow::{anyhow, Context, Result};
use clap::{Args, ValueEnum};
use grindkin::diagnose::{all_effects, effect_by_identifier};
use grindkin::synth::forms::{all_forms, form_by_name};
use grindkin::synth::hidden::{hidden_effect_dataset, HiddenEffect};
use grindkin::synth::recipes;
use std::path::PathBuf;

/// Which dataset to generate.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Recipe {
    /// The thesis's five mono-sized malachite feeds (ore-data/malachite).
    Malachite,
    /// Gold ores S, L, N and blends A-D (ore-data/gold-blends).
    GoldBlends,
    /// A synthetic dataset hiding one physical effect (--effect), for `grindkin diagnose`.
    Hidden,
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
    /// For `hidden`: the effect to hide, `none` or any candidate of `grindkin diagnose`
    /// (fines_cushioning, rate_relaxation, strength_distribution, three_populations,
    /// rate_distribution, lognormal_rates, non_normalizable_breakage, parent_gamma,
    /// coarse_abnormal_breakage, chipping, blend_interaction,
    /// selection_shape, per_parent_breakage).
    #[arg(long)]
    effect: Option<String>,
    /// For `hidden`: hide the effect in an independent formulation instead of the
    /// diagnosis's own (time_factor, lognormal, weibull, saturating_phi, parent_gamma, sharp_step,
    /// finest_classes, broken_power_law, per_parent_breakage; see synth::forms).
    #[arg(long)]
    form: Option<String>,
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
        Recipe::Hidden => {
            let id = args
                .effect
                .as_deref()
                .ok_or_else(|| anyhow!("synth hidden needs --effect <identifier>"))?;
            let form = match &args.form {
                None => None,
                Some(name) => Some(form_by_name(id, name).ok_or_else(|| {
                    let all: Vec<String> = all_forms()
                        .iter()
                        .map(|f| format!("--effect {} --form {}", f.effect, f.name))
                        .collect();
                    anyhow!(
                        "--effect {id} --form {name}: no such formulation; use one of: {}",
                        all.join("; ")
                    )
                })?),
            };
            let effect: Option<&dyn HiddenEffect> = if let Some(f) = &form {
                Some(f as &dyn HiddenEffect)
            } else if id == "none" {
                None
            } else {
                let effect = effect_by_identifier(id).ok_or_else(|| {
                    let mut all = vec!["none"];
                    all.extend(all_effects().iter().map(|e| e.identifier()));
                    anyhow!(
                        "--effect {id}: unknown effect; use one of {}",
                        all.join(", ")
                    )
                })?;
                Some(effect as &dyn HiddenEffect)
            };
            let seed = args.seed.unwrap_or(1);
            (hidden_effect_dataset(effect, seed)?, seed)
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
