//! # `measured.csv`: a mill's measured power and charge angles, one row per condition
//!
//! The data `grindkin dem calibrate`, `dem validate` and `dem diagnose` compare the DEM
//! with. One row per operating condition of one mill:
//!
//! ```text
//! id,mass_kg,speed_fraction_critical,critical_speed_rpm,lifters,power_w,shoulder_deg
//! thesis-39kg,39,0.75,73.19,0,136.88,159.9
//! ```
//!
//! | column | meaning |
//! |---|---|
//! | `id` | the condition's name (unique) |
//! | `mass_kg` or `filling` | the ball charge: its mass \[kg\], or the ball filling J of D10 (0-1) |
//! | `rpm`, or `speed_fraction_critical` with `critical_speed_rpm` | the drum speed: in rpm, or as the fraction of critical the measurements quote together with the critical speed \[rpm\] they quote it against (the thesis: 73.19 rpm, docs/theory.md §5.1); the DEM then turns at fraction x that speed |
//! | `lifters` | optional: number of lifters (default: the base case's) |
//! | `shape`, `sides` | optional: `cylinder` or `polygon` and the polygon's sides (default: the base case's) |
//! | `power_w` | the measured drive power \[W\] |
//! | `shoulder_deg`, `toe_deg` | optional: the charge's shoulder and toe \[deg\], counter-clockwise from 3 o'clock seen from the front, the drum turning clockwise (docs/theory.md §8.2): the shoulder on the rising left side (90-270 deg), the toe on the lower right (180-360 deg) |
//! | `power_sd_w`, `shoulder_sd_deg`, `toe_sd_deg` | optional: the standard deviation of one replicate measurement (the scatter from one repeat of the test to the next) |
//! | `replicates` | optional: how many replicate measurements the row's values are the means of (default 1); a value is then known to the sd over the square root of this count |
//!
//! Blank cells of optional columns take the default. Every refusal names the file, the
//! line, the row's id, the column and the value ([`DataError`]).

use super::{read_text, DataError};
use crate::io::hints::nearest_key;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Every column `measured.csv` may have.
pub const COLUMNS: [&str; 16] = [
    "id",
    "mass_kg",
    "filling",
    "rpm",
    "speed_fraction_critical",
    "critical_speed_rpm",
    "lifters",
    "shape",
    "sides",
    "power_w",
    "shoulder_deg",
    "toe_deg",
    "power_sd_w",
    "shoulder_sd_deg",
    "toe_sd_deg",
    "replicates",
];

/// The highest speed fraction a row may give (the DEM refuses faster drums, docs/dem.md).
pub const MAX_SPEED_FRACTION: f64 = 1.5;

/// How much charge a row's condition holds.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MeasuredCharge {
    /// Ball mass \[kg\].
    MassKg(f64),
    /// Ball filling J of D10 [-].
    Filling(f64),
}

/// A row's drum speed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MeasuredSpeed {
    /// Revolutions per minute.
    Rpm(f64),
    /// A fraction of the critical speed the measurements quote.
    FractionOf {
        /// The fraction [-].
        fraction: f64,
        /// The critical speed it is a fraction of \[rpm\].
        critical_speed_rpm: f64,
    },
}

impl MeasuredSpeed {
    /// The drum speed \[rpm\].
    pub fn rpm(&self) -> f64 {
        match *self {
            MeasuredSpeed::Rpm(r) => r,
            MeasuredSpeed::FractionOf {
                fraction,
                critical_speed_rpm,
            } => fraction * critical_speed_rpm,
        }
    }
}

/// A row's drum shell, where it differs from the base case's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MeasuredShape {
    /// A cylinder.
    Cylinder,
    /// A regular polygon of this many sides (`None`: the base case's).
    Polygon(Option<u32>),
}

/// One measured condition.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MeasuredRow {
    /// The condition's id.
    pub id: String,
    /// Its line in the file.
    pub line: u64,
    /// The ball charge.
    pub charge: MeasuredCharge,
    /// The drum speed.
    pub speed: MeasuredSpeed,
    /// Lifters (`None`: the base case's).
    pub lifters: Option<u32>,
    /// Shell shape (`None`: the base case's).
    pub shape: Option<MeasuredShape>,
    /// Measured drive power \[W\].
    pub power_w: f64,
    /// Measured shoulder \[deg\] (docs/theory.md §8.2).
    pub shoulder_deg: Option<f64>,
    /// Measured toe \[deg\].
    pub toe_deg: Option<f64>,
    /// Standard deviation of replicate power measurements \[W\].
    pub power_sd_w: Option<f64>,
    /// Standard deviation of replicate shoulder measurements \[deg\].
    pub shoulder_sd_deg: Option<f64>,
    /// Standard deviation of replicate toe measurements \[deg\].
    pub toe_sd_deg: Option<f64>,
    /// Number of replicate measurements the row's values are the means of (`None`: one).
    /// The standard deviations above are those of one replicate; a mean of `n` is known
    /// to `sd / sqrt(n)`.
    pub replicates: Option<u32>,
}

/// The content of a `measured.csv`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MeasuredTable {
    /// The file it came from.
    pub file: PathBuf,
    /// The rows in file order.
    pub rows: Vec<MeasuredRow>,
}

/// Reads and validates a `measured.csv`.
pub fn read_measured(path: &Path) -> Result<MeasuredTable, DataError> {
    parse_measured(path, &read_text(path)?)
}

/// The header's columns by name, checked: known names, no duplicates, the required ones
/// present.
fn column_index<'h>(
    file: &Path,
    headers: &'h csv::StringRecord,
) -> Result<HashMap<&'h str, usize>, DataError> {
    let mut index = HashMap::new();
    for (k, h) in headers.iter().enumerate() {
        if !COLUMNS.contains(&h) {
            let hint = nearest_key(h, &COLUMNS)
                .map_or(String::new(), |n| format!(" (did you mean '{n}'?)"));
            return Err(DataError::new(
                file,
                format!(
                    "unknown column '{h}'{hint}; the columns are {}",
                    COLUMNS.join(",")
                ),
            )
            .at_line(1));
        }
        if index.insert(h, k).is_some() {
            return Err(DataError::new(file, format!("column '{h}' appears twice")).at_line(1));
        }
    }
    let need = |names: &[&str], what: &str| -> Result<(), DataError> {
        if names.iter().any(|n| index.contains_key(n)) {
            Ok(())
        } else {
            Err(DataError::new(file, format!("missing column {what}")).at_line(1))
        }
    };
    need(&["id"], "'id'")?;
    need(
        &["mass_kg", "filling"],
        "'mass_kg' (or 'filling'): the ball charge",
    )?;
    need(
        &["rpm", "speed_fraction_critical"],
        "'rpm' (or 'speed_fraction_critical' with 'critical_speed_rpm'): the drum speed",
    )?;
    need(&["power_w"], "'power_w': the measured drive power in W")?;
    Ok(index)
}

/// Parses and validates `measured.csv` text; `file` names it in errors.
pub fn parse_measured(file: &Path, text: &str) -> Result<MeasuredTable, DataError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| DataError::new(file, format!("cannot read the header: {e}")).at_line(1))?
        .clone();
    let index = column_index(file, &headers)?;
    let mut rows: Vec<MeasuredRow> = Vec::new();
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
            return Err(super::sieves::field_count_error(
                file,
                text,
                start,
                record.len(),
                &headers,
            )
            .at_line(line));
        }
        let cells = Cells {
            file,
            line,
            index: &index,
            record: &record,
            id: record.get(index["id"]).unwrap_or("").to_string(),
        };
        let row = cells.row()?;
        if let Some(first) = rows.iter().find(|r| r.id == row.id) {
            return Err(cells.error(format!(
                "id '{}' is already used on line {}: give every condition its own id",
                row.id, first.line
            )));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(DataError::new(file, "no measured rows"));
    }
    Ok(MeasuredTable {
        file: file.to_path_buf(),
        rows,
    })
}

/// The cells of one row, with the location its errors name.
struct Cells<'a> {
    file: &'a Path,
    line: u64,
    index: &'a HashMap<&'a str, usize>,
    record: &'a csv::StringRecord,
    id: String,
}

/// What a number must be.
#[derive(Clone, Copy)]
enum Range {
    Positive,
    NonNegative,
    Within(f64, f64),
}

impl Cells<'_> {
    fn error(&self, message: String) -> DataError {
        let e = DataError::new(self.file, message).at_line(self.line);
        if self.id.is_empty() {
            e
        } else {
            e.in_test(&self.id)
        }
    }

    /// The cell of `column`, empty if the column is absent.
    fn raw(&self, column: &str) -> &str {
        self.index
            .get(column)
            .and_then(|&k| self.record.get(k))
            .unwrap_or("")
    }

    /// The number in `column`, `None` if blank, checked against `range`.
    fn number(&self, column: &str, unit: &str, range: Range) -> Result<Option<f64>, DataError> {
        let raw = self.raw(column);
        if raw.is_empty() {
            return Ok(None);
        }
        let v: f64 = raw
            .parse()
            .map_err(|_| self.error(format!("{column} = '{raw}' is not a number")))?;
        let ok = v.is_finite()
            && match range {
                Range::Positive => v > 0.0,
                Range::NonNegative => v >= 0.0,
                Range::Within(lo, hi) => v > lo && v < hi,
            };
        if !ok {
            let must = match range {
                Range::Positive => "must be a positive number".to_string(),
                Range::NonNegative => "must be zero or a positive number".to_string(),
                Range::Within(lo, hi) => format!("must lie between {lo} and {hi}"),
            };
            return Err(self.error(format!("{column} = {raw} {unit}: {must}")));
        }
        Ok(Some(v))
    }

    /// The whole number in `column`, `None` if blank, at least `min`.
    fn count(&self, column: &str, min: u32) -> Result<Option<u32>, DataError> {
        let raw = self.raw(column);
        if raw.is_empty() {
            return Ok(None);
        }
        match raw.parse::<u32>() {
            Ok(n) if n >= min => Ok(Some(n)),
            _ => Err(self.error(format!(
                "{column} = '{raw}' must be a whole number of at least {min}"
            ))),
        }
    }

    fn required(&self, column: &str, v: Option<f64>, what: &str) -> Result<f64, DataError> {
        v.ok_or_else(|| self.error(format!("{column} is blank: give {what}")))
    }

    fn charge(&self) -> Result<MeasuredCharge, DataError> {
        let mass = self.number("mass_kg", "kg", Range::Positive)?;
        let filling = self.number("filling", "", Range::Within(0.0, 1.0))?;
        match (mass, filling) {
            (Some(m), None) => Ok(MeasuredCharge::MassKg(m)),
            (None, Some(j)) => Ok(MeasuredCharge::Filling(j)),
            (Some(_), Some(_)) => Err(self
                .error("mass_kg and filling are both given: give the charge one way".to_string())),
            (None, None) => Err(self.error(
                "the ball charge is blank: give mass_kg (kg) or filling (J of D10, 0-1)".into(),
            )),
        }
    }

    fn speed(&self) -> Result<MeasuredSpeed, DataError> {
        let rpm = self.number("rpm", "rpm", Range::Positive)?;
        let fraction = self.number("speed_fraction_critical", "", Range::Positive)?;
        let critical = self.number("critical_speed_rpm", "rpm", Range::Positive)?;
        match (rpm, fraction) {
            (Some(_), Some(_)) => Err(self.error(
                "rpm and speed_fraction_critical are both given: give the speed one way".into(),
            )),
            (None, None) => Err(self.error(
                "the drum speed is blank: give rpm, or speed_fraction_critical with \
                 critical_speed_rpm"
                    .into(),
            )),
            (Some(r), None) => {
                if critical.is_some() {
                    return Err(self.error(
                        "critical_speed_rpm goes with speed_fraction_critical, not with rpm".into(),
                    ));
                }
                Ok(MeasuredSpeed::Rpm(r))
            }
            (None, Some(f)) => {
                if f > MAX_SPEED_FRACTION {
                    let pct = if f >= 10.0 {
                        " (a fraction, not a percentage: 0.75 for 75 %)"
                    } else {
                        ""
                    };
                    return Err(self.error(format!(
                        "speed_fraction_critical = {f}: above {MAX_SPEED_FRACTION}, where the \
                         whole charge centrifuges{pct}"
                    )));
                }
                let critical_speed_rpm = critical.ok_or_else(|| {
                    self.error(
                        "speed_fraction_critical needs critical_speed_rpm: the critical speed \
                         the measurements quote their fractions against (the thesis: 73.19 rpm, \
                         which is not D9 on its 0.350 m drum, docs/theory.md §5.1)"
                            .into(),
                    )
                })?;
                Ok(MeasuredSpeed::FractionOf {
                    fraction: f,
                    critical_speed_rpm,
                })
            }
        }
    }

    fn shape(&self) -> Result<Option<MeasuredShape>, DataError> {
        let sides = self.count("sides", 3)?;
        match (self.raw("shape"), sides) {
            ("", None) => Ok(None),
            ("", Some(n)) | ("polygon", Some(n)) => Ok(Some(MeasuredShape::Polygon(Some(n)))),
            ("polygon", None) => Ok(Some(MeasuredShape::Polygon(None))),
            ("cylinder", None) => Ok(Some(MeasuredShape::Cylinder)),
            ("cylinder", Some(n)) => Err(self.error(format!(
                "shape = cylinder with sides = {n}: sides belong to a polygon"
            ))),
            (other, _) => Err(self.error(format!(
                "shape = '{other}' is not a drum shape: write cylinder or polygon"
            ))),
        }
    }

    /// An angle in `column`, which must lie in `(lo, hi)` degrees (`side` says where).
    fn angle(&self, column: &str, lo: f64, hi: f64, side: &str) -> Result<Option<f64>, DataError> {
        let v = self.number(column, "deg", Range::Within(-1e9, 1e9))?;
        if let Some(a) = v {
            if !(a > lo && a < hi) {
                return Err(self.error(format!(
                    "{column} = {a} deg is not on the {side} ({lo}-{hi} deg): angles are \
                     counter-clockwise from 3 o'clock seen from the front, the drum turning \
                     clockwise (docs/theory.md §8.2); an angle measured clockwise, or from 9 \
                     o'clock, is 360 - a or 180 - a"
                )));
            }
        }
        Ok(v)
    }

    fn row(&self) -> Result<MeasuredRow, DataError> {
        if self.id.is_empty() {
            return Err(self.error("id is blank: name the condition".into()));
        }
        let power = self.number("power_w", "W", Range::Positive)?;
        Ok(MeasuredRow {
            id: self.id.clone(),
            line: self.line,
            charge: self.charge()?,
            speed: self.speed()?,
            lifters: self.count("lifters", 0)?,
            shape: self.shape()?,
            power_w: self.required("power_w", power, "the measured drive power in W")?,
            shoulder_deg: self.angle("shoulder_deg", 90.0, 270.0, "rising left side")?,
            toe_deg: self.angle("toe_deg", 180.0, 360.0, "lower right")?,
            power_sd_w: self.number("power_sd_w", "W", Range::NonNegative)?,
            shoulder_sd_deg: self.number("shoulder_sd_deg", "deg", Range::NonNegative)?,
            toe_sd_deg: self.number("toe_sd_deg", "deg", Range::NonNegative)?,
            replicates: self.count("replicates", 1)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_point_reads_with_its_critical_speed() {
        let text =
            "id,mass_kg,speed_fraction_critical,critical_speed_rpm,lifters,power_w,shoulder_deg\n\
                    thesis-39kg,39,0.75,73.19,0,136.88,159.9\n";
        let t = parse_measured(Path::new("measured.csv"), text).unwrap();
        let r = &t.rows[0];
        assert_eq!(r.charge, MeasuredCharge::MassKg(39.0));
        assert!((r.speed.rpm() - 54.8925).abs() < 1e-9);
        assert_eq!(r.lifters, Some(0));
        assert_eq!(r.shoulder_deg, Some(159.9));
        assert_eq!(r.toe_deg, None);
        assert_eq!(r.line, 2);
    }

    /// The message for `text` (a header and rows), which must be refused.
    fn refusal(text: &str) -> String {
        parse_measured(Path::new("m.csv"), text)
            .expect_err("a bad table must be refused")
            .to_string()
    }

    #[test]
    fn bad_rows_are_refused_naming_file_line_row_column_and_value() {
        let head = "id,mass_kg,rpm,power_w,shoulder_deg\n";
        let cases: [(&str, &[&str]); 9] = [
            (
                "a,39,55,136.9,160\nb,x,55,1,160\n",
                &["m.csv:3", "'b'", "mass_kg = 'x'"],
            ),
            (
                "a,-3,55,136.9,160\n",
                &["m.csv:2", "'a'", "mass_kg = -3 kg", "positive"],
            ),
            ("a,39,55,,160\n", &["m.csv:2", "power_w is blank"]),
            (
                "a,39,55,136.9,40\n",
                &["m.csv:2", "shoulder_deg = 40", "counter-clockwise"],
            ),
            (
                "a,39,55,136.9,160\na,26,55,90,160\n",
                &["m.csv:3", "already used on line 2"],
            ),
            ("a,39,55,136.9\n", &["m.csv:2", "a"]),
            (",39,55,136.9,160\n", &["m.csv:2", "id is blank"]),
            ("a,39,NaN,136.9,160\n", &["m.csv:2", "rpm = NaN"]),
            ("a,39,inf,136.9,160\n", &["m.csv:2", "rpm = inf"]),
        ];
        for (rows, wanted) in cases {
            let message = refusal(&format!("{head}{rows}"));
            for w in wanted {
                assert!(message.contains(w), "'{message}' lacks '{w}'");
            }
        }
    }

    #[test]
    fn bad_headers_and_speeds_are_refused_with_the_fix() {
        let m = refusal("id,mass_kg,rpm,power_watts\na,39,55,136.9\n");
        assert!(m.contains("m.csv:1") && m.contains("'power_watts'") && m.contains("power_w"));
        let m = refusal("id,mass_kg,speed_fraction_critical,power_w\na,39,0.75,136.9\n");
        assert!(
            m.contains("m.csv:2") && m.contains("needs critical_speed_rpm"),
            "{m}"
        );
        let m = refusal(
            "id,mass_kg,speed_fraction_critical,critical_speed_rpm,power_w\na,39,75,73.19,1\n",
        );
        assert!(m.contains("speed_fraction_critical = 75") && m.contains("percentage"));
        let m = refusal("id,mass_kg,filling,rpm,power_w\na,39,0.3,55,1\n");
        assert!(m.contains("both given"), "{m}");
        let m = refusal("id,mass_kg,rpm,power_w\n");
        assert!(m.contains("no measured rows"), "{m}");
        for bad in ["0", "2.5", "-1"] {
            let m = refusal(&format!(
                "id,mass_kg,rpm,power_w,power_sd_w,replicates\na,39,55,136.9,0.5,{bad}\n"
            ));
            assert!(
                m.contains("m.csv:2") && m.contains(&format!("replicates = '{bad}'")),
                "{m}"
            );
        }
    }
}
