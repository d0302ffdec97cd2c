//! # `sieves.csv`: sieve analyses of batch grinding tests
//!
//! Header `test,time_min,size_mm,retained_g` and optionally `component`; one row per
//! sieve per sample. `size_mm` is the aperture the mass was retained on, `0` the pan;
//! rows of a sample run from the coarsest sieve down to the pan. Rows at `time_min = 0`
//! are the feed of that test. `component` (blank for the whole sample) carries
//! component-resolved analyses of blends.
//!
//! ```text
//! test,time_min,size_mm,retained_g
//! F1,0,2.36,498.20
//! F1,0,1.70,1.10
//! F1,0,0,0.40
//! F1,1,2.36,301.75
//! ...
//! ```
//!
//! Reading checks: the header; every row with exactly as many fields as the header (a
//! decimal comma, `7,05` for 7.05 g, adds a field and is refused, never read as 7 g);
//! every value present and finite; masses >= 0; times >= 0; no duplicate rows; sieves
//! strictly decreasing down each sample with the pan last; the same sieves in every
//! sample of a test; a time-0 feed for every test; every sample total finite and
//! positive. A sample total outside [`CLOSURE_LIMITS`] of its feed's (a typing or
//! weighing error rather than a sieving loss) is an error unless accepted on purpose
//! ([`Acceptance::closure`]: `--accept-closure`, or `closure = true` in the `[accept]`
//! table of `dataset.toml`); within the limits, totals that differ from the feed total
//! by more than [`CLOSURE_WARNING`] are reported as warnings (sieving losses). Every
//! sample is normalised to its own total when fractions are taken, and the closure is
//! kept for reports.

use super::{read_text, Acceptance, DataError, DataWarning};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Relative difference between a sample's total and its test's feed total above which a
/// closure warning is issued (2 %, the upper end of normal sieving losses).
pub const CLOSURE_WARNING: f64 = 0.02;

/// Range of a sample's total over its feed's total (the closure) accepted as sieving
/// losses and gains, 80-120 %. Laboratory sieving loses 0.2-2 % and a careful balance
/// drifts by far less; a sample 20 % lighter or heavier than its feed is a typing,
/// weighing or sample-splitting error, refused unless [`Acceptance::closure`] says the
/// data are meant so (a sub-sample split off for another analysis, say).
pub const CLOSURE_LIMITS: (f64, f64) = (0.80, 1.20);

/// The columns of `sieves.csv`, in the order written.
pub const COLUMNS: [&str; 5] = ["test", "time_min", "size_mm", "retained_g", "component"];

/// One sieve analysis: the mass retained on each sieve of one sample.
#[derive(Debug, Clone, PartialEq)]
pub struct SieveAnalysis {
    /// Grinding time \[min\]; 0 is the feed.
    pub time_min: f64,
    /// Component of a blend this analysis covers; `None` for the whole sample.
    pub component: Option<String>,
    /// Sieve apertures \[mm\], strictly decreasing (the pan excluded).
    pub sieves_mm: Vec<f64>,
    /// Mass retained on each sieve \[g\], pan last (`sieves_mm.len() + 1` values).
    pub retained_g: Vec<f64>,
    /// Line of the sample's first row in the file.
    pub first_line: u64,
}

impl SieveAnalysis {
    /// Total mass of the sample \[g\].
    pub fn total_g(&self) -> f64 {
        self.retained_g.iter().sum()
    }

    /// Class mass fractions, each sample normalised to its own total.
    pub fn fractions(&self) -> Vec<f64> {
        let total = self.total_g();
        self.retained_g.iter().map(|m| m / total).collect()
    }
}

/// All sieve analyses of one test.
#[derive(Debug, Clone, PartialEq)]
pub struct TestSieves {
    /// Test id.
    pub id: String,
    /// Whole-sample analyses sorted by time, the feed (t = 0) first.
    pub samples: Vec<SieveAnalysis>,
    /// Component-resolved analyses sorted by component then time.
    pub component_samples: Vec<SieveAnalysis>,
    /// Sample total / feed total for each whole sample [-] (1 means no loss).
    pub closure: Vec<f64>,
}

impl TestSieves {
    /// The feed analysis (t = 0) of the whole sample.
    pub fn feed(&self) -> &SieveAnalysis {
        &self.samples[0]
    }

    /// The sieve series of the test \[mm\].
    pub fn sieves_mm(&self) -> &[f64] {
        &self.samples[0].sieves_mm
    }

    /// Grinding times \[min\] of the whole-sample analyses, feed (0) included.
    pub fn times_min(&self) -> Vec<f64> {
        self.samples.iter().map(|s| s.time_min).collect()
    }

    /// Names of the components with resolved analyses.
    pub fn components(&self) -> Vec<String> {
        let mut names: Vec<String> = self
            .component_samples
            .iter()
            .filter_map(|s| s.component.clone())
            .collect();
        names.dedup();
        names
    }
}

/// The content of a `sieves.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct SieveData {
    /// The file it came from.
    pub file: PathBuf,
    /// Tests in order of first appearance.
    pub tests: Vec<TestSieves>,
    /// Notices (closure) that did not stop reading.
    pub warnings: Vec<DataWarning>,
}

impl SieveData {
    /// The test with id `id`.
    pub fn test(&self, id: &str) -> Option<&TestSieves> {
        self.tests.iter().find(|t| t.id == id)
    }
}

/// Reads and validates a `sieves.csv`, refusing closures outside [`CLOSURE_LIMITS`].
pub fn read_sieves(path: &Path) -> Result<SieveData, DataError> {
    read_sieves_with(path, Acceptance::default())
}

/// Reads and validates a `sieves.csv`, accepting what `accept` says.
pub fn read_sieves_with(path: &Path, accept: Acceptance) -> Result<SieveData, DataError> {
    parse_sieves_with(path, &read_text(path)?, accept)
}

struct Row {
    line: u64,
    test: String,
    time_min: f64,
    size_mm: f64,
    retained_g: f64,
    component: Option<String>,
}

/// Parses and validates `sieves.csv` text; `file` names it in errors. Closures outside
/// [`CLOSURE_LIMITS`] are refused.
pub fn parse_sieves(file: &Path, text: &str) -> Result<SieveData, DataError> {
    parse_sieves_with(file, text, Acceptance::default())
}

/// Parses and validates `sieves.csv` text, accepting what `accept` says.
pub fn parse_sieves_with(
    file: &Path,
    text: &str,
    accept: Acceptance,
) -> Result<SieveData, DataError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| DataError::new(file, format!("cannot read the header: {e}")).at_line(1))?
        .clone();
    let mut index: HashMap<&str, usize> = HashMap::new();
    for (k, h) in headers.iter().enumerate() {
        if !COLUMNS.contains(&h) {
            return Err(DataError::new(
                file,
                format!("unknown column '{h}'; the columns are test,time_min,size_mm,retained_g[,component]"),
            )
            .at_line(1));
        }
        if index.insert(h, k).is_some() {
            return Err(DataError::new(file, format!("column '{h}' appears twice")).at_line(1));
        }
    }
    for required in &COLUMNS[..4] {
        if !index.contains_key(required) {
            return Err(DataError::new(
                file,
                format!("missing column '{required}'; the header must be test,time_min,size_mm,retained_g"),
            )
            .at_line(1));
        }
    }

    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map(|p| p.line()).unwrap_or(0);
            DataError::new(file, format!("malformed row: {e}")).at_line(line)
        })?;
        let line = record.position().map(|p| p.line()).unwrap_or(0);
        if record.iter().all(str::is_empty) {
            continue;
        }
        if record.len() != headers.len() {
            let start = record.position().map_or(0, |p| p.byte() as usize);
            return Err(field_count_error(file, text, start, record.len(), &headers).at_line(line));
        }
        let field = |name: &str| index.get(name).and_then(|&k| record.get(k)).unwrap_or("");
        let test = field("test").to_string();
        if test.is_empty() {
            return Err(DataError::new(file, "missing test id").at_line(line));
        }
        let number = |name: &str, unit: &str| -> Result<f64, DataError> {
            let raw = field(name);
            if raw.is_empty() {
                return Err(DataError::new(file, format!("missing {name}"))
                    .at_line(line)
                    .in_test(&test));
            }
            let v: f64 = raw.parse().map_err(|_| {
                DataError::new(file, format!("{name} = '{raw}' is not a number"))
                    .at_line(line)
                    .in_test(&test)
            })?;
            if !v.is_finite() {
                return Err(
                    DataError::new(file, format!("{name} = {raw} is not finite"))
                        .at_line(line)
                        .in_test(&test),
                );
            }
            if v < 0.0 {
                return Err(
                    DataError::new(file, format!("{name} = {v} {unit} is negative"))
                        .at_line(line)
                        .in_test(&test),
                );
            }
            Ok(v)
        };
        let time_min = number("time_min", "min")?;
        let size_mm = number("size_mm", "mm")?;
        let retained_g = number("retained_g", "g")?;
        let component = Some(field("component").to_string()).filter(|c| !c.is_empty());
        rows.push(Row {
            line,
            test,
            time_min,
            size_mm,
            retained_g,
            component,
        });
    }
    if rows.is_empty() {
        return Err(DataError::new(file, "no sieve rows"));
    }
    assemble(file, rows, accept)
}

/// The error for a row of `fields` fields under a header of another count, quoting the
/// row as written (from byte `start` of `text`).
pub(crate) fn field_count_error(
    file: &Path,
    text: &str,
    start: usize,
    fields: usize,
    headers: &csv::StringRecord,
) -> DataError {
    let row = text
        .get(start..)
        .and_then(|rest| rest.lines().next())
        .unwrap_or("")
        .trim_end();
    let hint = if fields > headers.len() {
        "; a decimal comma (7,05 for 7.05) splits a number in two: write decimals with a point"
    } else {
        ""
    };
    DataError::new(
        file,
        format!(
            "the row `{row}` has {fields} fields but the header `{}` has {}{hint}",
            headers.iter().collect::<Vec<_>>().join(","),
            headers.len()
        ),
    )
}

fn assemble(file: &Path, rows: Vec<Row>, accept: Acceptance) -> Result<SieveData, DataError> {
    let (order, samples) = group_samples(file, rows)?;
    let mut tests = samples_into_tests(file, &order, samples)?;
    let mut warnings = Vec::new();
    for test in &mut tests {
        finish_test(file, test, accept, &mut warnings)?;
    }
    Ok(SieveData {
        file: file.to_path_buf(),
        tests,
        warnings,
    })
}

/// A sample's key: test, time (bits of the f64) and component.
type SampleKey = (String, u64, Option<String>);

/// Groups rows into samples keyed by (test, time, component), in order of appearance,
/// checking each sample's rows: no sieve twice, sieves decreasing, the pan last.
fn group_samples(
    file: &Path,
    rows: Vec<Row>,
) -> Result<(Vec<SampleKey>, HashMap<SampleKey, SieveAnalysis>), DataError> {
    let mut order: Vec<SampleKey> = Vec::new();
    let mut samples: HashMap<SampleKey, SieveAnalysis> = HashMap::new();
    let mut seen: HashMap<(SampleKey, u64), u64> = HashMap::new();
    for row in rows {
        let key: SampleKey = (
            row.test.clone(),
            row.time_min.to_bits(),
            row.component.clone(),
        );
        if let Some(first) = seen.insert((key.clone(), row.size_mm.to_bits()), row.line) {
            return Err(DataError::new(
                file,
                format!(
                    "duplicate row: sieve {} mm at t = {} min{} already given on line {first}",
                    row.size_mm,
                    row.time_min,
                    component_note(&row.component)
                ),
            )
            .at_line(row.line)
            .in_test(&row.test));
        }
        let sample = samples.entry(key.clone()).or_insert_with(|| {
            order.push(key.clone());
            SieveAnalysis {
                time_min: row.time_min,
                component: row.component.clone(),
                sieves_mm: Vec::new(),
                retained_g: Vec::new(),
                first_line: row.line,
            }
        });
        let has_pan = sample.retained_g.len() > sample.sieves_mm.len();
        if has_pan {
            return Err(DataError::new(
                file,
                format!(
                    "sieve {} mm listed after the pan at t = {} min{}; list each sample from the \
                     coarsest sieve down to the pan (size_mm = 0)",
                    row.size_mm,
                    row.time_min,
                    component_note(&row.component)
                ),
            )
            .at_line(row.line)
            .in_test(&row.test));
        }
        if row.size_mm > 0.0 {
            if let Some(&last) = sample.sieves_mm.last() {
                if row.size_mm >= last {
                    return Err(DataError::new(
                        file,
                        format!(
                            "sieves not strictly decreasing at t = {} min{}: {} mm follows {} mm",
                            row.time_min,
                            component_note(&row.component),
                            row.size_mm,
                            last
                        ),
                    )
                    .at_line(row.line)
                    .in_test(&row.test));
                }
            }
            sample.sieves_mm.push(row.size_mm);
        }
        sample.retained_g.push(row.retained_g);
    }
    Ok((order, samples))
}

/// Checks each sample on its own (a pan, a sieve, a finite positive total) and collects
/// the samples into tests, in order of first appearance.
fn samples_into_tests(
    file: &Path,
    order: &[SampleKey],
    mut samples: HashMap<SampleKey, SieveAnalysis>,
) -> Result<Vec<TestSieves>, DataError> {
    let mut tests: Vec<TestSieves> = Vec::new();
    for key in order {
        let sample = samples.remove(key).expect("every key has a sample");
        if sample.retained_g.len() == sample.sieves_mm.len() {
            return Err(DataError::new(
                file,
                format!(
                    "the sample at t = {} min{} has no pan row (size_mm = 0)",
                    sample.time_min,
                    component_note(&sample.component)
                ),
            )
            .at_line(sample.first_line)
            .in_test(&key.0));
        }
        if sample.sieves_mm.is_empty() {
            return Err(DataError::new(
                file,
                format!(
                    "the sample at t = {} min has only a pan row",
                    sample.time_min
                ),
            )
            .at_line(sample.first_line)
            .in_test(&key.0));
        }
        if !sample.total_g().is_finite() {
            return Err(DataError::new(
                file,
                format!(
                    "the masses of the sample at t = {} min{} total {} g: too large to add up",
                    sample.time_min,
                    component_note(&sample.component),
                    sample.total_g()
                ),
            )
            .at_line(sample.first_line)
            .in_test(&key.0));
        }
        if sample.total_g() <= 0.0 {
            return Err(DataError::new(
                file,
                format!(
                    "the sample at t = {} min{} has zero total mass",
                    sample.time_min,
                    component_note(&sample.component)
                ),
            )
            .at_line(sample.first_line)
            .in_test(&key.0));
        }
        let test = match tests.iter_mut().find(|t| t.id == key.0) {
            Some(t) => t,
            None => {
                tests.push(TestSieves {
                    id: key.0.clone(),
                    samples: Vec::new(),
                    component_samples: Vec::new(),
                    closure: Vec::new(),
                });
                tests.last_mut().expect("just pushed")
            }
        };
        if sample.component.is_some() {
            test.component_samples.push(sample);
        } else {
            test.samples.push(sample);
        }
    }
    Ok(tests)
}

/// Orders a test's samples by time, finds its feed, checks that every sample uses the
/// feed's sieves, and computes the closures: outside [`CLOSURE_LIMITS`] an error unless
/// accepted, beyond [`CLOSURE_WARNING`] a warning.
fn finish_test(
    file: &Path,
    test: &mut TestSieves,
    accept: Acceptance,
    warnings: &mut Vec<DataWarning>,
) -> Result<(), DataError> {
    test.samples
        .sort_by(|a, b| a.time_min.total_cmp(&b.time_min));
    test.component_samples.sort_by(|a, b| {
        a.component
            .cmp(&b.component)
            .then(a.time_min.total_cmp(&b.time_min))
    });
    let Some(feed) = test.samples.first().filter(|s| s.time_min == 0.0) else {
        let line = test
            .samples
            .first()
            .or(test.component_samples.first())
            .map_or(0, |s| s.first_line);
        return Err(DataError::new(
            file,
            "no feed: every test needs a whole-sample analysis at time_min = 0",
        )
        .at_line(line)
        .in_test(&test.id));
    };
    let sieves = feed.sieves_mm.clone();
    let feed_total = feed.total_g();
    for s in test.samples.iter().chain(&test.component_samples) {
        if !same_sieves(&s.sieves_mm, &sieves) {
            return Err(DataError::new(
                file,
                format!(
                    "the sample at t = {} min{} uses sieves {:?} mm but the feed uses {:?} mm; \
                     all samples of a test must use the same sieves",
                    s.time_min,
                    component_note(&s.component),
                    s.sieves_mm,
                    sieves
                ),
            )
            .at_line(s.first_line)
            .in_test(&test.id));
        }
    }
    test.closure = test
        .samples
        .iter()
        .map(|s| s.total_g() / feed_total)
        .collect();
    for (s, &c) in test.samples.iter().zip(&test.closure) {
        let outside = !(CLOSURE_LIMITS.0..=CLOSURE_LIMITS.1).contains(&c);
        let totals = format!(
            "the sample at t = {} min totals {:.2} g against {:.2} g of feed (closure {:.1} %)",
            s.time_min,
            s.total_g(),
            feed_total,
            100.0 * c
        );
        if outside && !accept.closure {
            return Err(DataError::new(
                file,
                format!(
                    "{totals}, outside the {:.0}-{:.0} % a sieving loss can explain: a typing \
                     or weighing error? Correct it, or pass --accept-closure (or closure = \
                     true in the [accept] table of dataset.toml) to use the data as they are",
                    100.0 * CLOSURE_LIMITS.0,
                    100.0 * CLOSURE_LIMITS.1
                ),
            )
            .at_line(s.first_line)
            .in_test(&test.id));
        }
        if (c - 1.0).abs() > CLOSURE_WARNING {
            let accepted = if outside {
                " (accepted on purpose)"
            } else {
                ""
            };
            warnings.push(DataWarning {
                file: file.to_path_buf(),
                test: Some(test.id.clone()),
                message: format!("{totals}{accepted}; it is normalised to its own total"),
            });
        }
    }
    Ok(())
}

fn same_sieves(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-9 * x.max(*y))
}

fn component_note(c: &Option<String>) -> String {
    c.as_ref()
        .map(|c| format!(" (component {c})"))
        .unwrap_or_default()
}

/// One row to write to a `sieves.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct SieveRecord {
    /// Test id.
    pub test: String,
    /// Grinding time \[min\].
    pub time_min: f64,
    /// Aperture retained on \[mm\]; 0 for the pan.
    pub size_mm: f64,
    /// Mass retained \[g\].
    pub retained_g: f64,
    /// Blend component, or `None` for the whole sample.
    pub component: Option<String>,
}

/// Renders sieve rows as `sieves.csv` text (the `component` column only if some row has one).
pub fn to_csv(records: &[SieveRecord]) -> String {
    let with_component = records.iter().any(|r| r.component.is_some());
    let mut out = String::from(if with_component {
        "test,time_min,size_mm,retained_g,component\n"
    } else {
        "test,time_min,size_mm,retained_g\n"
    });
    for r in records {
        out.push_str(&format!(
            "{},{},{},{:.2}",
            r.test, r.time_min, r.size_mm, r.retained_g
        ));
        if with_component {
            out.push(',');
            out.push_str(r.component.as_deref().unwrap_or(""));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "test,time_min,size_mm,retained_g\n\
        A,0,2.36,100\nA,0,1.70,0\nA,0,0,0\n\
        A,1,2.36,60\nA,1,1.70,25\nA,1,0,14\n\
        A,2,2.36,36\nA,2,1.70,30\nA,2,0,30\n";

    fn parse(text: &str) -> Result<SieveData, DataError> {
        parse_sieves(Path::new("sieves.csv"), text)
    }

    #[test]
    fn reads_a_valid_file_and_reports_closure() {
        let d = parse(GOOD).unwrap();
        let t = d.test("A").unwrap();
        assert_eq!(t.times_min(), vec![0.0, 1.0, 2.0]);
        assert_eq!(t.sieves_mm(), &[2.36, 1.70]);
        assert!((t.closure[1] - 0.99).abs() < 1e-12);
        // 96 g of 100 g at t = 2: a closure warning, fractions still normalised.
        assert_eq!(d.warnings.len(), 1);
        assert!(
            d.warnings[0].message.contains("96.0 %"),
            "{}",
            d.warnings[0]
        );
        let f = t.samples[2].fractions();
        assert!((f.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    }

    fn error_of(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    #[test]
    fn each_bad_input_is_named() {
        let e = error_of("test,time_min,size_mm,retained_g\nA,0,2.36,-5\nA,0,0,1\n");
        assert!(
            e.contains("sieves.csv:2") && e.contains("'A'") && e.contains("retained_g = -5"),
            "{e}"
        );
        let e = error_of("test,time_min,size_mm,retained_g\nA,0,2.36,NaN\nA,0,0,1\n");
        assert!(e.contains(":2") && e.contains("not finite"), "{e}");
        let e = error_of("test,time_min,size_mm,retained_g\nA,0,2.36,\nA,0,0,1\n");
        assert!(e.contains(":2") && e.contains("missing retained_g"), "{e}");
        let e = error_of("test,time_min,size_mm,retained_g\nA,0,2.36,abc\n");
        assert!(e.contains("'abc' is not a number"), "{e}");
        let e = error_of("test,time_min,size,retained_g\nA,0,2.36,1\n");
        assert!(
            e.contains(":1") && e.contains("unknown column 'size'"),
            "{e}"
        );
        let e = error_of("test,time_min,size_mm,retained_g\nA,0,2.36,1\nA,0,2.36,2\nA,0,0,1\n");
        assert!(
            e.contains(":3") && e.contains("duplicate row") && e.contains("line 2"),
            "{e}"
        );
        let e = error_of("test,time_min,size_mm,retained_g\nA,0,1.70,1\nA,0,2.36,2\nA,0,0,1\n");
        assert!(
            e.contains(":3") && e.contains("not strictly decreasing"),
            "{e}"
        );
        let e = error_of(
            "test,time_min,size_mm,retained_g\nA,0,2.36,1\nA,0,0,1\nA,1,2.00,1\nA,1,0,1\n",
        );
        assert!(e.contains(":4") && e.contains("same sieves"), "{e}");
        let e = error_of("test,time_min,size_mm,retained_g\nA,1,2.36,1\nA,1,0,1\n");
        assert!(e.contains("'A'") && e.contains("no feed"), "{e}");
        let e = error_of("test,time_min,size_mm,retained_g\nA,0,2.36,1\nA,0,1.7,1\n");
        assert!(e.contains("no pan row"), "{e}");
        let e = error_of("test,time_min,size_mm,retained_g\nA,-1,2.36,1\n");
        assert!(e.contains("time_min = -1 min is negative"), "{e}");
        let e = error_of("test,time_min,size_mm,retained_g\nA,0,2.36,0\nA,0,0,0\n");
        assert!(e.contains("zero total mass"), "{e}");
    }

    #[test]
    fn component_rows_are_kept_apart_and_round_trip() {
        let records = vec![
            SieveRecord {
                test: "B".into(),
                time_min: 0.0,
                size_mm: 2.36,
                retained_g: 10.0,
                component: None,
            },
            SieveRecord {
                test: "B".into(),
                time_min: 0.0,
                size_mm: 0.0,
                retained_g: 0.0,
                component: None,
            },
            SieveRecord {
                test: "B".into(),
                time_min: 0.0,
                size_mm: 2.36,
                retained_g: 5.0,
                component: Some("S".into()),
            },
            SieveRecord {
                test: "B".into(),
                time_min: 0.0,
                size_mm: 0.0,
                retained_g: 0.0,
                component: Some("S".into()),
            },
        ];
        let d = parse(&to_csv(&records)).unwrap();
        let t = d.test("B").unwrap();
        assert_eq!(t.samples.len(), 1);
        assert_eq!(t.component_samples.len(), 1);
        assert_eq!(t.components(), vec!["S".to_string()]);
    }
}
