//! # `dataset.toml` and dataset folders
//!
//! A dataset folder holds `sieves.csv` (the analyses) and `dataset.toml` (what the tests
//! are):
//!
//! ```toml
//! name = "malachite"
//! source = "reconstructed"          # "measured", "reconstructed" or "synthetic"
//! citation = "PhD thesis, ..."      # optional
//!
//! [mill]                            # optional: laboratory mill conditions (D9, D10)
//! diameter_m = 0.35
//! length_m = 0.355
//! speed_fraction_critical = 0.75
//! ball_filling = 0.30               # J
//! powder_filling = 0.08             # f_c
//! interstitial_filling = 0.67       # U
//! ball_sizes_mm = [38.0, 25.0, 19.0]
//! ball_mass_fractions = [0.3, 0.4, 0.3]
//!
//! [fit]                             # optional: fitting defaults for this dataset
//! screen_weights = [[0.075, 0.0]]   # [size_mm, weight]; weight 0 drops a screen
//!
//! [accept]                          # optional: data meant as they are (default false)
//! closure = true                    # sample totals outside 80-120 % of the feed's
//! feed_class = true                 # a feed class holding < 50 % of the feed
//!
//! [[test]]
//! id = "M1"
//! feed_top_mm = 3.35                # mono-sized feed class -3.35+2.36
//! feed_bottom_mm = 2.36
//! composition = { malachite = 1.0 } # blends: { S = 0.5, L = 0.5 }
//! ```
//!
//! [`Dataset::load`] reads both files and checks them against each other: every test in
//! `sieves.csv` is declared, every declared test has analyses, compositions sum to 1,
//! component names match, and the time-0 analysis agrees with the declared feed class: a
//! class holding less than [`FEED_CLASS_MINIMUM`] of the feed is an error (a mistyped
//! class, or a feed that is not mono-sized) unless accepted on purpose
//! ([`Acceptance::feed_class`]), one holding less than [`FEED_CLASS_PURITY_WARNING`] a
//! warning.

use super::sieves::{parse_sieves_with, SieveData, TestSieves};
use super::{line_of_offset, read_text, toml_error, Acceptance, DataError, DataWarning};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Tolerance on the sum of a composition.
pub const COMPOSITION_TOLERANCE: f64 = 1e-6;

/// Minimum share of the feed mass inside the declared feed class before a warning.
pub const FEED_CLASS_PURITY_WARNING: f64 = 0.90;

/// Minimum share of the feed mass inside the declared feed class, 50 %: a "mono-sized"
/// feed with most of its mass elsewhere is a mistyped class or a wrong test, and the
/// one-size method (D4, D7) would read the wrong class. Refused unless
/// [`Acceptance::feed_class`].
pub const FEED_CLASS_MINIMUM: f64 = 0.50;

/// Where a dataset's numbers come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DataSource {
    /// Measured in a laboratory.
    Measured,
    /// Rebuilt from published parameters when raw data were not published.
    Reconstructed,
    /// Generated from a model with known parameters (tests, demonstrations).
    Synthetic,
}

/// Laboratory mill conditions (docs/theory.md §5, D9-D10).
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MillConditions {
    /// Internal diameter \[m\].
    pub diameter_m: Option<f64>,
    /// Internal length \[m\].
    pub length_m: Option<f64>,
    /// Mill speed as a fraction of critical (D9) [-].
    pub speed_fraction_critical: Option<f64>,
    /// Ball filling J (D10) [-].
    pub ball_filling: Option<f64>,
    /// Powder filling f_c (D10) [-].
    pub powder_filling: Option<f64>,
    /// Interstitial filling U (D10) [-].
    pub interstitial_filling: Option<f64>,
    /// Ball sizes in the charge \[mm\].
    #[serde(default)]
    pub ball_sizes_mm: Vec<f64>,
    /// Mass fraction of each ball size [-].
    #[serde(default)]
    pub ball_mass_fractions: Vec<f64>,
}

/// Fitting defaults stored with a dataset.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct FitDefaults {
    /// Per-screen weights as `[size_mm, weight]` pairs (size 0 is the pan); screens not
    /// listed keep the fitter's default weight. Weight 0 drops a screen.
    #[serde(default)]
    pub screen_weights: Vec<[f64; 2]>,
}

/// One test as declared in `dataset.toml`.
#[derive(Debug, Clone, PartialEq)]
pub struct TestSpec {
    /// Test id, as in `sieves.csv`.
    pub id: String,
    /// Upper size of a mono-sized feed class \[mm\].
    pub feed_top_mm: Option<f64>,
    /// Lower size of a mono-sized feed class \[mm\].
    pub feed_bottom_mm: Option<f64>,
    /// Mass fraction of each ore in the feed; pure-ore tests have one entry = 1.
    pub composition: BTreeMap<String, f64>,
    /// Line of the test's table in `dataset.toml`.
    pub line: u64,
}

impl TestSpec {
    /// Whether this test grinds a blend of more than one ore.
    pub fn is_blend(&self) -> bool {
        self.composition.values().filter(|&&x| x > 0.0).count() > 1
    }

    /// The single ore of a pure test.
    pub fn pure_ore(&self) -> Option<&str> {
        let mut ores = self.composition.iter().filter(|(_, &x)| x > 0.0);
        match (ores.next(), ores.next()) {
            (Some((name, _)), None) => Some(name),
            _ => None,
        }
    }
}

/// The content of `dataset.toml`.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetSpec {
    /// Dataset name.
    pub name: String,
    /// Where the numbers come from.
    pub source: DataSource,
    /// Reference for measured or reconstructed data.
    pub citation: Option<String>,
    /// Mill conditions of the tests.
    pub mill: Option<MillConditions>,
    /// Fitting defaults.
    pub fit: FitDefaults,
    /// Data this dataset declares as meant so (the `[accept]` table).
    pub accept: Acceptance,
    /// The tests.
    pub tests: Vec<TestSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDataset {
    name: String,
    source: DataSource,
    citation: Option<String>,
    mill: Option<MillConditions>,
    #[serde(default)]
    fit: FitDefaults,
    #[serde(default)]
    accept: Acceptance,
    #[serde(default)]
    test: Vec<toml::Spanned<RawTest>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTest {
    id: String,
    feed_top_mm: Option<f64>,
    feed_bottom_mm: Option<f64>,
    #[serde(default)]
    composition: BTreeMap<String, f64>,
}

/// Reads and validates a `dataset.toml`.
pub fn read_dataset_spec(path: &Path) -> Result<DatasetSpec, DataError> {
    parse_dataset_spec(path, &read_text(path)?)
}

/// Parses and validates `dataset.toml` text; `file` names it in errors.
pub fn parse_dataset_spec(file: &Path, text: &str) -> Result<DatasetSpec, DataError> {
    let raw: RawDataset =
        toml::from_str(text).map_err(|e| toml_error(file, text, &e, &["test"]))?;
    if raw.name.trim().is_empty() {
        return Err(DataError::new(file, "name is empty"));
    }
    if let Some(mill) = &raw.mill {
        check_mill(file, mill)?;
    }
    for pair in &raw.fit.screen_weights {
        if !(pair[0] >= 0.0 && pair[1] >= 0.0 && pair[0].is_finite() && pair[1].is_finite()) {
            return Err(DataError::new(
                file,
                format!("[fit] screen_weights entry {pair:?}: size and weight must be >= 0"),
            ));
        }
    }
    let mut tests: Vec<TestSpec> = Vec::new();
    for spanned in raw.test {
        let line = line_of_offset(text, spanned.span().start);
        let t = spanned.into_inner();
        let err = |msg: String| DataError::new(file, msg).at_line(line).in_test(&t.id);
        if t.id.trim().is_empty() {
            return Err(DataError::new(file, "a [[test]] has an empty id").at_line(line));
        }
        if let Some(prev) = tests.iter().find(|p| p.id == t.id) {
            return Err(err(format!(
                "duplicate test id (first declared on line {})",
                prev.line
            )));
        }
        match (t.feed_top_mm, t.feed_bottom_mm) {
            (Some(top), Some(bottom)) => {
                if !(top.is_finite() && bottom.is_finite() && bottom >= 0.0 && top > bottom) {
                    return Err(err(format!(
                        "feed class -{top}+{bottom} mm is invalid: need feed_top_mm > feed_bottom_mm >= 0"
                    )));
                }
            }
            (None, None) => {}
            _ => {
                return Err(err(
                    "give both feed_top_mm and feed_bottom_mm, or neither".into()
                ))
            }
        }
        let mut composition = t.composition.clone();
        if composition.is_empty() {
            composition.insert(raw.name.clone(), 1.0);
        }
        for (ore, &x) in &composition {
            if !(x.is_finite() && x >= 0.0) {
                return Err(err(format!(
                    "composition of '{ore}' is {x}; fractions must be in [0, 1]"
                )));
            }
        }
        let sum: f64 = composition.values().sum();
        if (sum - 1.0).abs() > COMPOSITION_TOLERANCE {
            return Err(err(format!(
                "composition {:?} sums to {sum}, not 1",
                composition
            )));
        }
        tests.push(TestSpec {
            id: t.id,
            feed_top_mm: t.feed_top_mm,
            feed_bottom_mm: t.feed_bottom_mm,
            composition,
            line,
        });
    }
    if tests.is_empty() {
        return Err(DataError::new(file, "no [[test]] entries"));
    }
    Ok(DatasetSpec {
        name: raw.name,
        source: raw.source,
        citation: raw.citation,
        mill: raw.mill,
        fit: raw.fit,
        accept: raw.accept,
        tests,
    })
}

fn check_mill(file: &Path, mill: &MillConditions) -> Result<(), DataError> {
    let positive = [
        ("diameter_m", mill.diameter_m),
        ("length_m", mill.length_m),
        ("speed_fraction_critical", mill.speed_fraction_critical),
        ("ball_filling", mill.ball_filling),
        ("powder_filling", mill.powder_filling),
        ("interstitial_filling", mill.interstitial_filling),
    ];
    for (key, v) in positive {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0) {
                return Err(DataError::new(
                    file,
                    format!("[mill] {key} = {v} must be positive"),
                ));
            }
        }
    }
    if mill.ball_sizes_mm.len() != mill.ball_mass_fractions.len() {
        return Err(DataError::new(
            file,
            format!(
                "[mill] {} ball sizes but {} ball mass fractions",
                mill.ball_sizes_mm.len(),
                mill.ball_mass_fractions.len()
            ),
        ));
    }
    if !mill.ball_mass_fractions.is_empty() {
        let sum: f64 = mill.ball_mass_fractions.iter().sum();
        if (sum - 1.0).abs() > 1e-6 || mill.ball_mass_fractions.iter().any(|&x| x < 0.0) {
            return Err(DataError::new(
                file,
                format!("[mill] ball_mass_fractions sum to {sum}, not 1"),
            ));
        }
    }
    Ok(())
}

/// The share of test `s`'s feed (its time-0 analysis `t`) inside its declared feed class:
/// an error below [`FEED_CLASS_MINIMUM`] unless accepted, a warning below
/// [`FEED_CLASS_PURITY_WARNING`].
fn feed_class_check(
    spec_path: &Path,
    s: &TestSpec,
    t: &TestSieves,
    accept: Acceptance,
) -> Result<Option<DataWarning>, DataError> {
    let (Some(top), Some(bottom)) = (s.feed_top_mm, s.feed_bottom_mm) else {
        return Ok(None);
    };
    let feed = t.feed();
    let in_class: f64 = feed
        .sieves_mm
        .iter()
        .zip(&feed.retained_g)
        .filter(|(&sieve, _)| sieve >= bottom * (1.0 - 1e-3) && sieve < top * (1.0 - 1e-3))
        .map(|(_, m)| m)
        .sum::<f64>()
        + if bottom == 0.0 {
            *feed.retained_g.last().unwrap_or(&0.0)
        } else {
            0.0
        };
    let purity = in_class / feed.total_g();
    let share = format!(
        "only {:.1} % of the feed lies in the declared class -{top}+{bottom} mm",
        100.0 * purity
    );
    if purity < FEED_CLASS_MINIMUM && !accept.feed_class {
        return Err(DataError::new(
            spec_path,
            format!(
                "{share} (the feed's rows start on line {} of sieves.csv), less than the {:.0} % \
                 a mono-sized feed holds: a mistyped feed_top_mm or feed_bottom_mm? Correct it, \
                 or pass --accept-feed-class (or feed_class = true in the [accept] table) to \
                 use the data as they are",
                feed.first_line,
                100.0 * FEED_CLASS_MINIMUM
            ),
        )
        .at_line(s.line)
        .in_test(&s.id));
    }
    Ok((purity < FEED_CLASS_PURITY_WARNING).then(|| DataWarning {
        file: spec_path.with_file_name("sieves.csv"),
        test: Some(s.id.clone()),
        message: if purity < FEED_CLASS_MINIMUM {
            format!("{share} (accepted on purpose)")
        } else {
            share
        },
    }))
}

/// A dataset folder: `dataset.toml` plus `sieves.csv`, checked against each other.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The folder.
    pub dir: PathBuf,
    /// The declarations.
    pub spec: DatasetSpec,
    /// The analyses.
    pub sieves: SieveData,
    /// Notices that did not stop reading (closure, feed purity).
    pub warnings: Vec<DataWarning>,
}

/// One test with its declaration and its analyses.
#[derive(Debug, Clone, Copy)]
pub struct TestData<'a> {
    /// Declaration.
    pub spec: &'a TestSpec,
    /// Analyses.
    pub sieves: &'a TestSieves,
}

impl Dataset {
    /// Loads `dir/dataset.toml` and `dir/sieves.csv`, accepting only what the dataset's
    /// `[accept]` table declares.
    pub fn load(dir: &Path) -> Result<Self, DataError> {
        Self::load_with(dir, Acceptance::default())
    }

    /// Loads `dir/dataset.toml` and `dir/sieves.csv`, accepting what `accept` or the
    /// dataset's `[accept]` table says.
    pub fn load_with(dir: &Path, accept: Acceptance) -> Result<Self, DataError> {
        if !dir.is_dir() {
            return Err(DataError::new(
                dir,
                "is not a dataset folder (expected dataset.toml and sieves.csv in it)",
            ));
        }
        let spec_path = dir.join("dataset.toml");
        let spec = read_dataset_spec(&spec_path)?;
        let sieves_text = read_text(&dir.join("sieves.csv"))?;
        Self::check(dir, spec, &sieves_text, accept)
    }

    /// A dataset from the texts of its `dataset.toml` and `sieves.csv`, named in errors as
    /// files of `dir`; checked as [`Dataset::load_with`] checks the files.
    pub fn from_texts(
        dir: &Path,
        spec_text: &str,
        sieves_text: &str,
        accept: Acceptance,
    ) -> Result<Self, DataError> {
        let spec = parse_dataset_spec(&dir.join("dataset.toml"), spec_text)?;
        Self::check(dir, spec, sieves_text, accept)
    }

    /// Parses the analyses and checks them against the declarations.
    fn check(
        dir: &Path,
        spec: DatasetSpec,
        sieves_text: &str,
        accept: Acceptance,
    ) -> Result<Self, DataError> {
        let spec_path = dir.join("dataset.toml");
        let sieves_path = dir.join("sieves.csv");
        let accept = accept.or(spec.accept);
        let sieves = parse_sieves_with(&sieves_path, sieves_text, accept)?;
        let mut warnings = sieves.warnings.clone();
        for t in &sieves.tests {
            if !spec.tests.iter().any(|s| s.id == t.id) {
                return Err(DataError::new(
                    &sieves_path,
                    "unknown test: it is not declared in dataset.toml (add a [[test]] with this id)",
                )
                .at_line(t.samples.first().map_or(0, |s| s.first_line))
                .in_test(&t.id));
            }
        }
        for s in &spec.tests {
            let Some(t) = sieves.test(&s.id) else {
                return Err(DataError::new(
                    &spec_path,
                    "declared here but has no rows in sieves.csv",
                )
                .at_line(s.line)
                .in_test(&s.id));
            };
            for c in t.components() {
                if !s.composition.contains_key(&c) {
                    return Err(DataError::new(
                        &sieves_path,
                        format!(
                            "component '{c}' is not in the test's composition {:?}",
                            s.composition.keys().collect::<Vec<_>>()
                        ),
                    )
                    .in_test(&s.id));
                }
            }
            if let Some(w) = feed_class_check(&spec_path, s, t, accept)? {
                warnings.push(w);
            }
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            spec,
            sieves,
            warnings,
        })
    }

    /// Tests with their declarations and analyses, in declaration order.
    pub fn tests(&self) -> Vec<TestData<'_>> {
        self.spec
            .tests
            .iter()
            .map(|spec| TestData {
                spec,
                sieves: self.sieves.test(&spec.id).expect("checked at load"),
            })
            .collect()
    }

    /// The test with id `id`.
    pub fn test(&self, id: &str) -> Option<TestData<'_>> {
        self.tests().into_iter().find(|t| t.spec.id == id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<DatasetSpec, DataError> {
        parse_dataset_spec(Path::new("dataset.toml"), text)
    }

    const GOOD: &str = r#"
name = "demo"
source = "synthetic"

[[test]]
id = "A"
feed_top_mm = 2.36
feed_bottom_mm = 1.70

[[test]]
id = "B"
composition = { S = 0.5, L = 0.5 }
"#;

    #[test]
    fn reads_tests_and_compositions() {
        let d = parse(GOOD).unwrap();
        assert_eq!(d.tests.len(), 2);
        assert_eq!(d.tests[0].pure_ore(), Some("demo"));
        assert!(d.tests[1].is_blend());
        assert_eq!(d.tests[1].line, 10);
    }

    #[test]
    fn bad_declarations_are_named() {
        let e = parse(&GOOD.replace("L = 0.5", "L = 0.4"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("dataset.toml:10") && e.contains("'B'") && e.contains("sums to 0.9"),
            "{e}"
        );
        let e = parse(&GOOD.replace("\"B\"", "\"A\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("duplicate test id"), "{e}");
        let e = parse(&GOOD.replace("source = \"synthetic\"", "source = \"guessed\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("dataset.toml:3"), "{e}");
        let e = parse(&GOOD.replace("feed_bottom_mm = 1.70", "feed_bottom_mm = 3.0"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("feed class"), "{e}");
        let e = parse(&GOOD.replace("id = \"A\"", "id = \"A\"\nfeed_size = 3"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown field") && e.contains("feed_size"),
            "{e}"
        );
    }
}
