//! # Recipes for the bundled datasets (`ore-data/`)
//!
//! The thesis behind the project published breakage *parameters* but no raw sieve
//! analyses. These recipes rebuild plausible analyses from the published numbers with a
//! fixed seed, so the data are reconstructed, not measured, and say so in their README.
//!
//! - [`malachite`]: the five mono-sized malachite feed classes (docs/theory.md §7) with the
//!   published first-order rates and per-class breakage parameters, ground 0.5-30 min.
//! - [`gold_blends`]: the Migori gold ores S, L, N and blends A-D, with rates chosen so the
//!   thesis's findings hold (hardness L > S > N; blend B synergistic at ~0.358 1/min; the
//!   ternary blend D at ~0.319 1/min, leaning to L) and a documented energy-split
//!   interaction between blend components.

use super::{rng, sample_records, SievingNoise, SyntheticDataset};
use crate::error::SolveError;
use crate::io::sieves::SieveRecord;
use crate::pbm::batch::BatchGrinding;
use crate::pbm::breakage::{AustinBreakage, BreakageFunction, BreakageMatrix};
use crate::pbm::selection::{AustinSelection, SelectionFunction, SizeConvention};
use crate::sizes::{fmt_size, mono_size_feed, SizeClasses};
use std::fmt::Write as _;

/// Default seed of the malachite reconstruction.
pub const MALACHITE_SEED: u64 = 7;
/// Default seed of the gold-blends reconstruction.
pub const GOLD_BLENDS_SEED: u64 = 11;

/// Grinding times of the thesis's one-size-fraction tests \[min\].
pub const THESIS_TIMES_MIN: [f64; 9] = [0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0];

/// Malachite sieves \[mm\]: the thesis's classes 2.36/2.00/1.70/1.40/1.00, then a
/// sqrt(2) series down to 63 um (13 sieves + pan = 14 classes), top size 3.35 mm.
pub const MALACHITE_SIEVES_MM: [f64; 13] = [
    2.36, 2.00, 1.70, 1.40, 1.00, 0.710, 0.500, 0.355, 0.250, 0.180, 0.125, 0.090, 0.063,
];

/// Published malachite first-order selection rates [1/min] of the feed classes
/// -3.35+2.36, -2.36+2.00, -2.00+1.70, -1.70+1.40, -1.40+1.00 (docs/theory.md §7).
pub const MALACHITE_RATES_PER_MIN: [f64; 5] = [1.345, 2.441, 2.892, 0.534, 0.055];

/// Published malachite breakage parameters (beta, gamma, Phi) per feed class, same order
/// as [`MALACHITE_RATES_PER_MIN`] (docs/theory.md §7; the -1.40+1.00 class has none published
/// and takes the thesis's averages 5.13/0.90/0.82).
pub const MALACHITE_BREAKAGE: [(f64, f64, f64); 5] = [
    (5.3, 0.85, 0.81),
    (5.18, 0.86, 0.82),
    (5.11, 0.96, 0.82),
    (5.49, 0.98, 0.83),
    (5.13, 0.90, 0.82),
];

/// Size exponent assumed for the classes finer than 1.00 mm, where the thesis gives no
/// rates: a power law anchored at the -1.40+1.00 class.
pub const MALACHITE_FINE_ALPHA: f64 = 1.0;

fn malachite_classes() -> SizeClasses {
    SizeClasses::with_top(MALACHITE_SIEVES_MM.to_vec(), 3.35).expect("valid sieve series")
}

/// The generating (truth) model of the malachite reconstruction: tabulated rates and a
/// tabulated, per-parent Austin breakage matrix.
pub fn malachite_truth() -> (SizeClasses, Vec<f64>, BreakageMatrix) {
    let classes = malachite_classes();
    let n = classes.n_classes();
    let mut rates = vec![0.0; n];
    for k in 0..n - 1 {
        rates[k] = if k < 5 {
            MALACHITE_RATES_PER_MIN[k]
        } else {
            MALACHITE_RATES_PER_MIN[4]
                * (classes.upper_size_mm(k) / classes.upper_size_mm(4)).powf(MALACHITE_FINE_ALPHA)
        };
    }
    let columns: Vec<Vec<f64>> = (0..n - 1)
        .map(|j| {
            let (beta, gamma, phi) = MALACHITE_BREAKAGE[j.min(4)];
            let a = AustinBreakage::normalisable(phi, gamma, beta);
            (j + 1..n)
                .map(|i| a.cumulative_at(classes.upper_size_mm(i) / classes.lower_size_mm(j), phi))
                .collect()
        })
        .collect();
    let b = BreakageFunction::Tabulated { columns }
        .matrix(&classes)
        .expect("published parameters give a valid B");
    (classes, rates, b)
}

/// The malachite dataset reconstructed with `seed` (default [`MALACHITE_SEED`]).
pub fn malachite(seed: u64) -> Result<SyntheticDataset, SolveError> {
    let (classes, rates, b) = malachite_truth();
    let model = BatchGrinding::new(rates.clone(), b.clone())?;
    let noise = SievingNoise::default();
    let mut r = rng(seed);
    let mut times = vec![0.0];
    times.extend_from_slice(&THESIS_TIMES_MIN);
    let mut records: Vec<SieveRecord> = Vec::new();
    let mut toml = header("malachite", "reconstructed");
    toml.push_str(
        "citation = \"Selection rates and breakage parameters of Mithikwani (Kitui) malachite ore, \
         PhD thesis on ball-mill performance (docs/theory.md section 7); sieve analyses reconstructed by \
         grindkin, not measured\"\n\n",
    );
    toml.push_str(&thesis_mill());
    for j in 0..5 {
        let id = format!("M{}", j + 1);
        let feed = mono_size_feed(&classes, j, 0.97);
        let truth = model.solve(&feed, &times)?;
        records.extend(sample_records(
            &id, &classes, &times, &truth, None, &noise, &mut r,
        ));
        let _ = write!(
            toml,
            "[[test]]\nid = \"{id}\"\nfeed_top_mm = {}\nfeed_bottom_mm = {}\ncomposition = {{ malachite = 1.0 }}\n\n",
            fmt_size(classes.upper_size_mm(j)),
            fmt_size(classes.lower_size_mm(j))
        );
    }
    let mut truth = String::from(
        "# The model that generated sieves.csv (grindkin synth malachite). Rates and breakage of the\n\
         # five feed classes are the thesis's published values; finer classes are assumed.\n\n",
    );
    let _ = writeln!(
        truth,
        "seed = {seed}\nsieves_mm = {:?}\ntop_mm = 3.35",
        MALACHITE_SIEVES_MM
    );
    let _ = writeln!(
        truth,
        "selection_rates_per_min = {:?}",
        rounded(&rates[..rates.len() - 1])
    );
    let _ = writeln!(truth, "fine_class_alpha = {MALACHITE_FINE_ALPHA}");
    truth.push_str(
        "# (beta, gamma, phi) per parent class; classes finer than -1.40+1.00 use the last row\n",
    );
    let _ = writeln!(
        truth,
        "breakage_beta_gamma_phi = {:?}",
        MALACHITE_BREAKAGE.map(|(b, g, p)| [b, g, p])
    );
    let _ = writeln!(
        truth,
        "feed_purity = 0.97\nsieving_relative_sd = {}\nsample_mass_g = {}",
        noise.relative_sd, noise.sample_mass_g
    );
    let _ = writeln!(
        truth,
        "sample_loss_fraction = [{}, {}]",
        noise.loss_fraction.0, noise.loss_fraction.1
    );
    Ok(SyntheticDataset {
        dataset_toml: toml,
        records,
        truth_toml: truth,
        readme: malachite_readme(seed),
    })
}

fn rounded(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| (x * 1e6).round() / 1e6).collect()
}

fn header(name: &str, source: &str) -> String {
    format!("name = \"{name}\"\nsource = \"{source}\"\n")
}

fn thesis_mill() -> String {
    "[mill]\ndiameter_m = 0.350\nlength_m = 0.355\nspeed_fraction_critical = 0.75\nball_filling = 0.30\n\
     powder_filling = 0.08\ninterstitial_filling = 0.67\nball_sizes_mm = [38.0, 25.0, 19.0]\n\
     ball_mass_fractions = [0.3, 0.4, 0.3]\n\n"
        .into()
}

fn malachite_readme(seed: u64) -> String {
    format!(
        "# Malachite copper ore: one-size-fraction batch grinding tests (RECONSTRUCTED)\n\n\
         **These sieve analyses were not measured.** The thesis (Mithikwani, Kitui malachite ore, \
         4.76 % Cu; docs/theory.md section 7) published first-order selection rates and Austin breakage \
         parameters per feed class, but no raw sieve data. grindkin rebuilt the analyses from those \
         published numbers so the fitting workflow has realistic input.\n\n\
         ## What the tests are\n\n\
         Five mono-sized feeds (-3.35+2.36, -2.36+2.00, -2.00+1.70, -1.70+1.40, -1.40+1.00 mm; tests \
         M1-M5), each ground for 0.5, 1, 2, 5, 10, 15, 20, 25 and 30 min in the thesis's laboratory \
         mill (D = 0.350 m, L = 0.355 m, 75 % critical speed, J = 30 %, f_c = 0.08, U = 67 %, balls \
         38/25/19 mm at 30/40/30 % by mass). Sieves: 2.36, 2.00, 1.70, 1.40, 1.00 mm, then a sqrt(2) \
         series 0.710-0.063 mm, and the pan (14 classes).\n\n\
         ## How they were made\n\n\
         - Truth model: the linear batch PBM (D1) solved exactly (Reid, D3) with **tabulated** \
         selection rates 1.345, 2.441, 2.892, 0.534, 0.055 1/min for the five feed classes (as \
         published; note the drop 0.534 -> 0.055 between neighbouring classes, steeper than Austin's \
         D5 can follow) and, below 1.00 mm where nothing was published, a power law with exponent \
         {MALACHITE_FINE_ALPHA} anchored at 0.055 1/min.\n\
         - Breakage: Austin's D6 per parent class with the published (beta, gamma, Phi) = \
         (5.3, 0.85, 0.81), (5.18, 0.86, 0.82), (5.11, 0.96, 0.82), (5.49, 0.98, 0.83), and the \
         thesis's averages (5.13, 0.90, 0.82) for finer parents.\n\
         - Feeds: 97 % in the nominal class, the rest misplaced undersize.\n\
         - Sieving: 500 g samples, 2.5 % relative error per sieve, 0.02 g weighing error, random \
         sample losses of 0.2-1.5 % (mostly fines), masses rounded to 0.01 g.\n\
         - `truth.toml` lists every generating value. Seed: {seed} (Xoshiro256++).\n\n\
         ## Regenerate\n\n\
         ```sh\ncargo run --release -- synth malachite --seed {seed} --out ore-data/malachite --force\n```\n\n\
         The output is identical on every machine for the same seed.\n\n\
         ## Source\n\n\
         Rates and breakage parameters: PhD thesis on ball-mill performance with Kenyan gold and \
         malachite copper ores, as summarised in the project's theory reference (docs/theory.md §7). \
         The thesis also reports an RMSE of 2.4 % between its predicted and measured PSDs.\n"
    )
}

/// One gold ore of the blend study: its Austin parameters (D5 with maximum, D6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoldOre {
    /// Short name used in compositions (S, L, N).
    pub name: &'static str,
    /// Full name and locality.
    pub description: &'static str,
    /// Selection function.
    pub selection: AustinSelection,
    /// Breakage function.
    pub breakage: AustinBreakage,
}

/// Gold-blend sieves \[mm\]: a sqrt(2) series 1.70-0.053 mm + pan (12 classes), top 2.36 mm.
pub const GOLD_SIEVES_MM: [f64; 11] = [
    1.70, 1.18, 0.850, 0.600, 0.425, 0.300, 0.212, 0.150, 0.106, 0.075, 0.053,
];

/// Shared coarse-size correction of the gold ores: mu = 4 mm, Lambda = 2.5.
const GOLD_MU_MM: f64 = 4.0;
const GOLD_LAMBDA: f64 = 2.5;

/// The three gold ores. Rates are set so the top class (-2.36+1.70 mm) breaks at
/// 0.26 (L), 0.33 (S) and 0.37 (N) 1/min: hardness L > S > N as the thesis found.
pub fn gold_ores() -> [GoldOre; 3] {
    let top: f64 = 2.36;
    let correction = 1.0 / (1.0 + (top / GOLD_MU_MM).powf(GOLD_LAMBDA));
    let ore = |name, description, top_rate: f64, alpha: f64, breakage| GoldOre {
        name,
        description,
        selection: AustinSelection::with_maximum(
            top_rate / (top.powf(alpha) * correction),
            alpha,
            GOLD_MU_MM,
            GOLD_LAMBDA,
        ),
        breakage,
    };
    [
        ore(
            "S",
            "Osiri (S): Al2O3 9.5 %, SiO2 72.6 %, FeO 10.8 %",
            0.33,
            1.05,
            AustinBreakage::normalisable(0.65, 0.90, 4.5),
        ),
        ore(
            "L",
            "Lolgorien (L): SiO2 92.5 %, nearly pure quartz",
            0.26,
            0.95,
            AustinBreakage::normalisable(0.55, 0.75, 4.0),
        ),
        ore(
            "N",
            "Ndhiwa (N): Al2O3 13.2 %, SiO2 76.2 %",
            0.37,
            0.90,
            AustinBreakage::normalisable(0.72, 1.05, 5.0),
        ),
    ]
}

/// Energy-split exponent of the generating interaction model: a component's share of the
/// breakage energy per unit mass goes as `S_k^(-theta)` (harder ores take more).
pub const GOLD_ENERGY_SPLIT_THETA: f64 = 1.5;

/// A blend of the study and its overall breakage efficiency `kappa` relative to the
/// energy-split prediction (kappa > 1: synergy; < 1: cushioning), or the target
/// top-class rate that fixes kappa.
#[derive(Debug, Clone, PartialEq)]
pub struct GoldBlend {
    /// Blend id (A-D).
    pub id: &'static str,
    /// Mass fraction of each ore.
    pub composition: Vec<(&'static str, f64)>,
    /// Efficiency, or the thesis's top-class rate to match [1/min].
    pub efficiency: BlendEfficiency,
}

/// How a blend's overall efficiency is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BlendEfficiency {
    /// A fixed factor.
    Factor(f64),
    /// Solved so the blend's apparent first-order top-class rate equals this [1/min].
    TopClassRate(f64),
}

/// The blends of the thesis (docs/theory.md §7).
pub fn gold_blends_list() -> Vec<GoldBlend> {
    vec![
        GoldBlend {
            id: "A",
            composition: vec![("S", 0.5), ("L", 0.5)],
            efficiency: BlendEfficiency::Factor(0.95),
        },
        GoldBlend {
            id: "B",
            composition: vec![("S", 0.5), ("N", 0.5)],
            efficiency: BlendEfficiency::TopClassRate(0.358),
        },
        GoldBlend {
            id: "C",
            composition: vec![("L", 0.5), ("N", 0.5)],
            efficiency: BlendEfficiency::Factor(0.95),
        },
        GoldBlend {
            id: "D",
            composition: vec![("S", 0.4), ("L", 0.2), ("N", 0.4)],
            efficiency: BlendEfficiency::TopClassRate(0.319),
        },
    ]
}

/// Feed classes of the pure-ore tests (indices into the gold classes): -2.36+1.70,
/// -1.18+0.85 and -0.600+0.425 mm.
const GOLD_PURE_FEEDS: [usize; 3] = [0, 2, 4];

fn gold_classes() -> SizeClasses {
    SizeClasses::with_top(GOLD_SIEVES_MM.to_vec(), 2.36).expect("valid sieve series")
}

/// Apparent first-order rate [1/min] of the top class from fractions at `times`: least
/// squares slope of ln(w_1(t)/w_1(0)) through the origin over times where w_1 > 1 %.
pub fn apparent_top_rate(times: &[f64], top_fraction: &[f64]) -> f64 {
    let w0 = top_fraction[0];
    let (mut num, mut den) = (0.0, 0.0);
    for (&t, &w) in times.iter().zip(top_fraction).skip(1) {
        if w > 0.01 && t > 0.0 {
            num += t * (w / w0).ln();
            den += t * t;
        }
    }
    -num / den
}

struct BlendTruth {
    kappa: f64,
    factors: Vec<f64>,
    fractions: Vec<Vec<f64>>,
    apparent_rate: f64,
}

fn blend_truth(
    blend: &GoldBlend,
    ores: &[GoldOre],
    classes: &SizeClasses,
    times: &[f64],
) -> Result<BlendTruth, SolveError> {
    let parts: Vec<(GoldOre, f64)> = blend
        .composition
        .iter()
        .map(|(name, x)| {
            (
                *ores.iter().find(|o| o.name == *name).expect("known ore"),
                *x,
            )
        })
        .collect();
    let top_rates: Vec<f64> = parts
        .iter()
        .map(|(o, _)| o.selection.rate_at(classes.upper_size_mm(0)))
        .collect();
    let x: Vec<f64> = parts.iter().map(|(_, x)| *x).collect();
    let split = crate::pbm::blend::energy_split(&top_rates, &x, GOLD_ENERGY_SPLIT_THETA);
    let feed = mono_size_feed(classes, 0, 0.97);
    let solve = |kappa: f64| -> Result<(Vec<Vec<f64>>, f64), SolveError> {
        let mut total = vec![vec![0.0; classes.n_classes()]; times.len()];
        for ((ore, xk), e) in parts.iter().zip(&split) {
            let sel = SelectionFunction::Austin {
                params: ore.selection,
                convention: SizeConvention::UpperSize,
            };
            let mut rates = sel.rates(classes)?;
            for r in &mut rates {
                *r *= kappa * e;
            }
            let m = BatchGrinding::new(rates, ore.breakage.matrix(classes)?)?;
            for (tot, w) in total.iter_mut().zip(m.solve(&feed, times)?) {
                for (a, b) in tot.iter_mut().zip(w) {
                    *a += xk * b;
                }
            }
        }
        let top: Vec<f64> = total.iter().map(|w| w[0]).collect();
        let rate = apparent_top_rate(times, &top);
        Ok((total, rate))
    };
    let kappa = match blend.efficiency {
        BlendEfficiency::Factor(k) => k,
        BlendEfficiency::TopClassRate(target) => {
            // The apparent rate is increasing in kappa: bisection.
            let (mut lo, mut hi) = (0.3, 3.0);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if solve(mid)?.1 < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        }
    };
    let (fractions, apparent_rate) = solve(kappa)?;
    Ok(BlendTruth {
        kappa,
        factors: split.iter().map(|e| kappa * e).collect(),
        fractions,
        apparent_rate,
    })
}

/// The gold-blends dataset reconstructed with `seed` (default [`GOLD_BLENDS_SEED`]).
pub fn gold_blends(seed: u64) -> Result<SyntheticDataset, SolveError> {
    let classes = gold_classes();
    let ores = gold_ores();
    let noise = SievingNoise::default();
    let mut r = rng(seed);
    let mut times = vec![0.0];
    times.extend_from_slice(&THESIS_TIMES_MIN);
    let mut records = Vec::new();
    let mut toml = header("gold-blends", "reconstructed");
    toml.push_str(
        "citation = \"Migori gold ores Osiri (S), Lolgorien (L), Ndhiwa (N) and blends A-D, PhD thesis on \
         ball-mill performance (docs/theory.md section 7); sieve analyses reconstructed by grindkin, not measured\"\n\n",
    );
    toml.push_str(&thesis_mill());
    let mut truth = String::from(
        "# The model that generated sieves.csv (grindkin synth gold-blends).\n\
         # Pure ores: Austin D5 (with maximum) and normalisable D6, upper-size convention.\n\
         # Blends: each component ground with its own S and B, its rates scaled by kappa * e_k,\n\
         # e_k = S_k^-theta / sum_m x_m S_m^-theta (S_k = the ore's top-class rate alone).\n\n",
    );
    let _ = writeln!(truth, "seed = {seed}\nsieves_mm = {:?}\ntop_mm = 2.36\nenergy_split_theta = {GOLD_ENERGY_SPLIT_THETA}\n", GOLD_SIEVES_MM);
    for ore in &ores {
        let sel = SelectionFunction::Austin {
            params: ore.selection,
            convention: SizeConvention::UpperSize,
        };
        let m = BatchGrinding::new(sel.rates(&classes)?, ore.breakage.matrix(&classes)?)?;
        let c = ore.selection.coarse.expect("gold ores have a maximum");
        let _ = writeln!(
            truth,
            "[ore.{}]\ndescription = \"{}\"\na = {:.6}\nalpha = {}\nmu = {}\nlambda = {}\nphi = {}\ngamma = {}\nbeta = {}\ndelta = 0.0\ntop_class_rate_per_min = {:.4}\n",
            ore.name,
            ore.description,
            ore.selection.a_per_min,
            ore.selection.alpha,
            c.mu_mm,
            c.lambda,
            ore.breakage.phi,
            ore.breakage.gamma,
            ore.breakage.beta,
            ore.selection.rate_at(2.36)
        );
        for (k, &class) in GOLD_PURE_FEEDS.iter().enumerate() {
            let id = format!("{}{}", ore.name, k + 1);
            let feed = mono_size_feed(&classes, class, 0.97);
            let w = m.solve(&feed, &times)?;
            records.extend(sample_records(
                &id, &classes, &times, &w, None, &noise, &mut r,
            ));
            let _ = write!(
                toml,
                "[[test]]\nid = \"{id}\"\nfeed_top_mm = {}\nfeed_bottom_mm = {}\ncomposition = {{ {} = 1.0 }}\n\n",
                fmt_size(classes.upper_size_mm(class)),
                fmt_size(classes.lower_size_mm(class)),
                ore.name
            );
        }
    }
    for blend in gold_blends_list() {
        let bt = blend_truth(&blend, &ores, &classes, &times)?;
        let id = format!("blend-{}", blend.id);
        records.extend(sample_records(
            &id,
            &classes,
            &times,
            &bt.fractions,
            None,
            &noise,
            &mut r,
        ));
        let comp: Vec<String> = blend
            .composition
            .iter()
            .map(|(n, x)| format!("{n} = {x}"))
            .collect();
        let _ = write!(
            toml,
            "[[test]]\nid = \"{id}\"\nfeed_top_mm = 2.36\nfeed_bottom_mm = 1.70\ncomposition = {{ {} }}\n\n",
            comp.join(", ")
        );
        let factors: Vec<String> = blend
            .composition
            .iter()
            .zip(&bt.factors)
            .map(|((n, _), f)| format!("{n} = {f:.4}"))
            .collect();
        let _ = writeln!(
            truth,
            "[blend.{}]\ncomposition = {{ {} }}\nkappa = {:.4}\nrate_factors = {{ {} }}\napparent_top_class_rate_per_min = {:.4}\n",
            blend.id,
            comp.join(", "),
            bt.kappa,
            factors.join(", "),
            bt.apparent_rate
        );
    }
    Ok(SyntheticDataset {
        dataset_toml: toml,
        records,
        truth_toml: truth,
        readme: gold_readme(seed),
    })
}

fn gold_readme(seed: u64) -> String {
    format!(
        "# Migori gold ores and their blends: batch grinding tests (RECONSTRUCTED)\n\n\
         **These sieve analyses were not measured.** The thesis (docs/theory.md section 7) reports the \
         hardness order of three Migori-belt gold ores, Lolgorien (L, nearly pure quartz) > Osiri (S) \
         > Ndhiwa (N), and the top-class breakage rates of blends: blend B (50 % S + 50 % N) grinds \
         synergistically at 0.358 1/min, the ternary blend D (40 % S + 20 % L + 40 % N) at 0.319 1/min \
         and still behaves like L; blends are not the mass-weighted average of their ores and lean to \
         the harder one. No raw sieve data were published, so grindkin rebuilt analyses in which \
         these findings hold.\n\n\
         ## Tests\n\n\
         - Pure ores S, L, N: three mono-sized feeds each (-2.36+1.70, -1.18+0.85, -0.600+0.425 mm; \
         tests S1-S3, L1-L3, N1-N3).\n\
         - Blends A (50 S + 50 L), B (50 S + 50 N), C (50 L + 50 N), D (40 S + 20 L + 40 N), each from \
         a -2.36+1.70 mm feed (tests blend-A ... blend-D), total PSD only (as usually measured).\n\
         - Times 0.5, 1, 2, 5, 10, 15, 20, 25, 30 min; sieves 1.70-0.053 mm (sqrt 2) + pan; thesis \
         laboratory mill conditions.\n\n\
         ## How they were made\n\n\
         - Pure ores: Austin D5 (mu = 4 mm, Lambda = 2.5) with top-class rates 0.26 (L), 0.33 (S), \
         0.37 (N) 1/min, and normalisable Austin D6; the values are assumptions chosen to respect the \
         published hardness order, listed in `truth.toml`.\n\
         - Blends: every component grinds with its own S and B, with its rates scaled by \
         `kappa * e_k`, where `e_k = S_k^-theta / sum_m x_m S_m^-theta` (theta = {GOLD_ENERGY_SPLIT_THETA}) \
         shares the breakage energy unevenly in favour of the harder ore (after Fuerstenau and \
         Venkataraman's energy-split view) and `kappa` is the blend's overall efficiency: 0.95 for A \
         and C (the softer ore cushions L), and solved so B's and D's apparent top-class rates equal \
         the thesis's 0.358 and 0.319 1/min.\n\
         - Feeds 97 % in class; sieving as for ore-data/malachite (500 g, 2.5 % per sieve, 0.02 g, \
         0.2-1.5 % losses, 0.01 g resolution). Seed: {seed} (Xoshiro256++).\n\n\
         ## Regenerate\n\n\
         ```sh\ncargo run --release -- synth gold-blends --seed {seed} --out ore-data/gold-blends --force\n```\n\n\
         ## Source\n\n\
         Ore names, XRF compositions, hardness order and blend rates: PhD thesis on ball-mill \
         performance with Kenyan gold and malachite ores, as summarised in docs/theory.md §7.\n"
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::sieves::{parse_sieves, to_csv};
    use std::path::Path;

    #[test]
    fn malachite_truth_reproduces_the_published_rates() {
        let (classes, rates, b) = malachite_truth();
        assert_eq!(classes.n_classes(), 14);
        assert_eq!(&rates[..5], &MALACHITE_RATES_PER_MIN);
        let m = BatchGrinding::new(rates, b).unwrap();
        let feed = mono_size_feed(&classes, 2, 1.0);
        let w = m.solve(&feed, &[1.0]).unwrap();
        assert!((w[0][2] - (-2.892f64).exp()).abs() < 1e-12);
    }

    #[test]
    fn malachite_dataset_is_reproducible_and_readable() {
        let a = malachite(MALACHITE_SEED).unwrap();
        let b = malachite(MALACHITE_SEED).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.records, malachite(MALACHITE_SEED + 1).unwrap().records);
        let d = parse_sieves(Path::new("sieves.csv"), &to_csv(&a.records)).unwrap();
        assert_eq!(d.tests.len(), 5);
        assert!(d.tests.iter().all(|t| t.samples.len() == 10));
    }

    #[test]
    fn gold_blends_hold_the_thesis_findings() {
        let classes = gold_classes();
        let ores = gold_ores();
        let tops: Vec<f64> = ores.iter().map(|o| o.selection.rate_at(2.36)).collect();
        assert!(
            (tops[0] - 0.33).abs() < 1e-12
                && (tops[1] - 0.26).abs() < 1e-12
                && (tops[2] - 0.37).abs() < 1e-12
        );
        let mut times = vec![0.0];
        times.extend_from_slice(&THESIS_TIMES_MIN);
        for blend in gold_blends_list() {
            let bt = blend_truth(&blend, &ores, &classes, &times).unwrap();
            let additive: f64 = blend
                .composition
                .iter()
                .map(|(n, x)| x * tops[ores.iter().position(|o| o.name == *n).unwrap()])
                .sum();
            match blend.id {
                "B" => {
                    assert!((bt.apparent_rate - 0.358).abs() < 1e-6);
                    assert!(bt.apparent_rate > additive, "B synergistic");
                }
                "D" => {
                    assert!((bt.apparent_rate - 0.319).abs() < 1e-6);
                    assert!(bt.apparent_rate < additive, "D leans to L");
                }
                _ => assert!(bt.apparent_rate < additive, "{} leans to L", blend.id),
            }
        }
        assert_eq!(
            gold_blends(GOLD_BLENDS_SEED).unwrap(),
            gold_blends(GOLD_BLENDS_SEED).unwrap()
        );
    }
}
