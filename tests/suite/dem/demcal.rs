//! `grindkin dem calibrate | validate | diagnose` against measured tables made by the DEM
//! itself, where the right answer is known.
//!
//! Every table here comes from runs of a tiny mill (150 balls of 10 mm in a 0.15 m drum,
//! moduli scaled by 1e-3, one warm-up and two measured revolutions: about a second a
//! run), made with coefficients, or an effect, hidden from the command that reads it:
//!
//! - a calibration of two coefficients on one condition recovers the hidden values
//!   within their 95 % intervals, its model within the run-to-run scatter of the
//!   measured values, and a rerun into the same folder runs no DEM run at all;
//! - a validation reports every row and the RMS the rows imply;
//! - a diagnosis names `none` for a table made with the case itself and the drive-train
//!   loss for one with a no-load torque added to its power. The confusion matrix over
//!   every hidden effect is `#[ignore]`d (minutes): run it with
//!   `cargo test --release --test suite dem::demcal::confusion -- --ignored --nocapture`
//!   (docs/dem.md, "Does the diagnosis find the hidden effect").

use super::common::case_toml;
use crate::support::json_of;
use grindkin::demcal::case::{CaseTemplate, RunProtocol};
use grindkin::demcal::diagnose::{diagnose, Candidate, DemDiagnosis, DiagnosisSetup};
use grindkin::demcal::runs::{Executor, MemoryStore, RunStore, Silent, StoredRun};
use grindkin::demcal::validate::{validate, ValidationSetup};
use grindkin::demcal::AngleSource;
use grindkin::io::measured::parse_measured;
use std::path::Path;

/// A test mill: 10 mm steel balls in a 0.15 m drum, moduli scaled by 1e-3, the thesis's
/// coefficients, one warm-up revolution.
#[derive(Clone, Copy, Debug)]
struct Mill {
    /// Drum length [m].
    length_m: f64,
    /// Number of balls.
    balls: usize,
    /// Measured revolutions of every run.
    revolutions: f64,
    /// Whether the diagnosis tables have a fourth condition (half the charge at 95 rpm
    /// besides 85 rpm: both fillings at two speeds).
    four_conditions: bool,
    /// Whether the diagnosis tables give the toe angle besides the shoulder.
    with_toe: bool,
    /// Replicate measurements per row of the diagnosis tables: each row the mean of this
    /// many runs with other seeds, with their standard deviation (`power_sd_w`,
    /// `shoulder_sd_deg`) and count (`replicates`), as a rig that repeats each test
    /// would report it. 1: a single run per row, no sd columns.
    replicates: usize,
    /// Seeds the diagnosis averages in each candidate run (`node_seeds`).
    node_seeds: usize,
}

/// The tiny mill: 150 balls in a 0.05 m slice, two measured revolutions (about a second a
/// run). Its shoulder scatters by about 4.5 deg from seed to seed.
const TINY: Mill = Mill {
    length_m: 0.05,
    balls: 150,
    revolutions: 2.0,
    four_conditions: false,
    with_toe: false,
    replicates: 1,
    node_seeds: 1,
};

/// The confusion matrix's mill: 600 balls in a drum 10 ball diameters long, four measured
/// revolutions, so the shoulder scatters less than the shoulder-borne effects move it and
/// the end-wall layer differs from the bulk.
const LONG: Mill = Mill {
    length_m: 0.10,
    balls: 600,
    revolutions: 4.0,
    four_conditions: false,
    with_toe: false,
    replicates: 1,
    node_seeds: 1,
};

/// [`LONG`] with every table row the mean of four replicate runs: what replicated
/// measurements buy the diagnosis.
const LONG_REPLICATED: Mill = Mill {
    replicates: 4,
    ..LONG
};

/// [`TINY`] with every table row the mean of four replicate runs.
const TINY_REPLICATED: Mill = Mill {
    replicates: 4,
    ..TINY
};

/// [`LONG_REPLICATED`] diagnosed with four seeds in every candidate run: both sides of
/// each comparison averaged.
const LONG_AVERAGED: Mill = Mill {
    node_seeds: 4,
    ..LONG_REPLICATED
};

/// [`TINY_REPLICATED`] diagnosed with four seeds in every candidate run.
const TINY_AVERAGED: Mill = Mill {
    node_seeds: 4,
    ..TINY_REPLICATED
};

/// [`LONG`] with the toe angle measured too: what one more quantity buys the diagnosis.
const LONG_TOE: Mill = Mill {
    with_toe: true,
    ..LONG
};

/// [`LONG`] measured at four conditions: what one more condition buys the diagnosis.
const LONG_FOUR: Mill = Mill {
    four_conditions: true,
    ..LONG
};

/// Mass of the 150 balls of the tiny mill [kg] (10 mm steel).
const CHARGE_KG: f64 = 0.6126;

impl Mill {
    /// Mass of the charge [kg].
    fn charge_kg(self) -> f64 {
        CHARGE_KG * self.balls as f64 / 150.0
    }

    /// The case with the thesis's coefficients, `contact` replacing some of them
    /// (`key = value` lines).
    fn case(self, contact: &[(&str, f64)], drum_diameter_m: f64) -> String {
        let mut text = case_toml(
            &format!(
                "diameter_m = {drum_diameter_m}\nlength_m = {}",
                self.length_m
            ),
            &format!("diameter_m = 0.01\ncount = {}", self.balls),
            &format!(
                "speed_fraction_critical = 0.75\nsettle_s = 0.15\nwarmup_revolutions = 1\n\
                 revolutions = {}\nshear_modulus_scale = 1e-3\nseed = 1",
                self.revolutions
            ),
        );
        for (key, value) in contact {
            let start = text.find(&format!("{key} = ")).expect("a contact key");
            let end = start + text[start..].find('\n').unwrap();
            text.replace_range(start..end, &format!("{key} = {value}"));
        }
        text
    }

    fn protocol(self) -> RunProtocol {
        RunProtocol {
            warmup_revolutions: 1.0,
            revolutions: self.revolutions,
        }
    }
}

/// A measured condition of the tiny mill: id, ball mass [kg], speed [rpm].
type Condition = (&'static str, f64, f64);

/// The DEM's values at each condition of `case_text` with seed `seed` (a realisation
/// other than the commands' own seeds).
fn dem_values(
    case_text: &str,
    protocol: RunProtocol,
    conditions: &[Condition],
    seed: u64,
) -> Vec<DemValues> {
    dem_values_in(
        case_text,
        protocol,
        conditions,
        seed,
        &mut MemoryStore::default(),
    )
}

/// [`dem_values`] with its runs taken from and kept in `store`.
fn dem_values_in(
    case_text: &str,
    protocol: RunProtocol,
    conditions: &[Condition],
    seed: u64,
    store: &mut MemoryStore,
) -> Vec<DemValues> {
    let csv = table(conditions, &vec![(1.0, None); conditions.len()]);
    let table = parse_measured(Path::new("made.csv"), &csv).unwrap();
    let case = CaseTemplate::parse(case_text).unwrap().with_seed(seed);
    let mut run = |angles| {
        let setup = ValidationSetup {
            case: case.clone(),
            table: table.clone(),
            protocol: Some(protocol),
            replicates: 1,
            angles,
            losses: Vec::new(),
            executor: Executor::default(),
        };
        validate(&setup, store, &mut Silent).unwrap()
    };
    let bulk = run(AngleSource::Bulk);
    let wall = run(AngleSource::EndWall);
    bulk.rows
        .iter()
        .zip(&wall.rows)
        .map(|(b, w)| DemValues {
            power_w: b.power_w_model,
            bulk: [
                b.shoulder_deg_model.unwrap(),
                b.toe_deg_model.unwrap_or(f64::NAN),
            ],
            end_wall: [
                w.shoulder_deg_model.unwrap(),
                w.toe_deg_model.unwrap_or(f64::NAN),
            ],
        })
        .collect()
}

/// What one DEM run of a condition gives: power [W], shoulder and toe [deg] of the bulk
/// and of the end-wall layer (NaN where a run found no toe).
#[derive(Clone, Copy, Debug)]
struct DemValues {
    power_w: f64,
    bulk: [f64; 2],
    end_wall: [f64; 2],
}

/// A measured.csv of `conditions` with power [W] and shoulder [deg] per row.
fn table(conditions: &[Condition], values: &[(f64, Option<f64>)]) -> String {
    let rows: Vec<(f64, Option<f64>, Option<f64>)> =
        values.iter().map(|&(p, s)| (p, s, None)).collect();
    table_with_toe(conditions, &rows)
}

/// A measured.csv of `conditions` with power [W], shoulder and toe [deg] per row (the
/// toe column only if some row has one).
fn table_with_toe(conditions: &[Condition], values: &[(f64, Option<f64>, Option<f64>)]) -> String {
    let toe = values.iter().any(|v| v.2.is_some());
    let mut csv = String::from("id,mass_kg,rpm,power_w,shoulder_deg");
    csv += if toe { ",toe_deg\n" } else { "\n" };
    // a toe the run did not find (NaN) is left empty, as a rig's log would
    let angle = |a: Option<f64>| {
        a.filter(|s| s.is_finite())
            .map_or(String::new(), |s| format!("{s:.3}"))
    };
    for ((id, mass, rpm), &(power, shoulder, toe_deg)) in conditions.iter().zip(values) {
        csv += &format!("{id},{mass},{rpm},{power:.5},{}", angle(shoulder));
        if toe {
            csv += &format!(",{}", angle(toe_deg));
        }
        csv += "\n";
    }
    csv
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn calibration_of_two_coefficients_recovers_the_hidden_ones_and_a_rerun_runs_nothing() {
    let hidden = [("rolling_ball_wall", 0.04), ("friction_ball_ball", 0.3)];
    let condition = [("c1", CHARGE_KG, 85.0)];
    let made = dem_values(&TINY.case(&hidden, 0.15), TINY.protocol(), &condition, 101);
    let dir = tempfile::tempdir().unwrap();
    let measured = write(
        dir.path(),
        "measured.csv",
        &table(&condition, &[(made[0].power_w, Some(made[0].bulk[0]))]),
    );
    let base = write(dir.path(), "base.toml", &TINY.case(&[], 0.15));
    let out = dir.path().join("cal");
    let args = |out: &Path| {
        vec![
            "dem".to_string(),
            "calibrate".into(),
            base.display().to_string(),
            "--measured".into(),
            measured.display().to_string(),
            "--vary".into(),
            "rolling_ball_wall=0.01:0.1,friction_ball_ball=0.15:0.6".into(),
            "--out".into(),
            out.display().to_string(),
            "--json".into(),
        ]
    };
    let first = json_of(&args(&out));
    eprintln!(
        "{}",
        serde_json::to_string_pretty(&first["estimates"]).unwrap()
    );
    eprintln!("points {}", first["points"]);
    eprintln!("scatter {}", first["scatter"]);
    for (name, value) in hidden {
        let e = first["estimates"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["name"] == name)
            .unwrap();
        let (lo, hi) = (
            e["ci95"][0].as_f64().unwrap(),
            e["ci95"][1].as_f64().unwrap(),
        );
        assert!(
            lo <= value && value <= hi,
            "{name}: hidden {value} outside [{lo}, {hi}] (fitted {})",
            e["value"]
        );
    }
    let p = &first["points"][0];
    let power_sd = first["scatter"]["power_w"].as_f64().unwrap();
    let shoulder_sd = first["scatter"]["shoulder_deg"].as_f64().unwrap();
    let dp = p["power_w_model"].as_f64().unwrap() - p["power_w_measured"].as_f64().unwrap();
    let ds =
        p["shoulder_deg_model"].as_f64().unwrap() - p["shoulder_deg_measured"].as_f64().unwrap();
    assert!(
        dp.abs() < 3.0 * power_sd,
        "power off by {dp} W, scatter {power_sd} W"
    );
    assert!(
        ds.abs() < 3.0 * shoulder_sd,
        "shoulder off by {ds} deg, scatter {shoulder_sd}"
    );
    let runs = first["runs"].as_u64().unwrap();
    eprintln!("{runs} runs");
    assert!(runs >= 9, "{runs} runs");
    assert_eq!(first["reused_runs"], 0);

    let again = json_of(&args(&out));
    assert_eq!(again["runs"], runs);
    assert_eq!(again["reused_runs"], runs, "a rerun ran DEM runs again");
    assert_eq!(again["parameters"], first["parameters"]);
    assert!(out.join("calibrated.toml").is_file());
}

#[test]
fn validation_reports_every_row_and_the_rms_they_imply() {
    let conditions = [("slow", CHARGE_KG, 75.0), ("fast", CHARGE_KG, 95.0)];
    let dir = tempfile::tempdir().unwrap();
    // measured: 10 % above and 5 % below what the case gives, shoulders 4 deg off
    let made = dem_values(&TINY.case(&[], 0.15), TINY.protocol(), &conditions, 1);
    let values = [
        (made[0].power_w * 1.1, Some(made[0].bulk[0] + 4.0)),
        (made[1].power_w * 0.95, Some(made[1].bulk[0] - 4.0)),
    ];
    let measured = write(dir.path(), "measured.csv", &table(&conditions, &values));
    let case = write(dir.path(), "case.toml", &TINY.case(&[], 0.15));
    let v = json_of(&[
        "dem",
        "validate",
        case.to_str().unwrap(),
        "--measured",
        measured.to_str().unwrap(),
        "--out",
        dir.path().join("val").to_str().unwrap(),
        "--warmup-revolutions",
        "1",
        "--revolutions",
        "2",
        "--json",
    ]);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["id"], "slow");
    assert_eq!(rows[1]["id"], "fast");
    let mut power_sq = 0.0;
    let mut shoulder_sq = 0.0;
    for (row, (power, _)) in rows.iter().zip(values) {
        let model = row["power_w_model"].as_f64().unwrap();
        let measured = row["power_w_measured"].as_f64().unwrap();
        assert!((measured - power).abs() < 1e-4);
        power_sq += (100.0 * (model / measured - 1.0)).powi(2);
        shoulder_sq += (row["shoulder_deg_model"].as_f64().unwrap()
            - row["shoulder_deg_measured"].as_f64().unwrap())
        .powi(2);
    }
    let power_rms = (power_sq / 2.0).sqrt();
    let shoulder_rms = (shoulder_sq / 2.0).sqrt();
    assert!((v["power_rms_pct"].as_f64().unwrap() - power_rms).abs() < 1e-9 * power_rms);
    assert!((v["shoulder_rms_deg"].as_f64().unwrap() - shoulder_rms).abs() < 1e-9);
    // the same seeds as the table: only the stated offsets remain, -9.09 % and +5.26 %
    let expected = ((1.0f64 / 1.1 - 1.0).powi(2) + (1.0f64 / 0.95 - 1.0).powi(2)) / 2.0;
    let expected = 100.0 * expected.sqrt();
    assert!(
        (power_rms - expected).abs() < 1e-3,
        "power RMS {power_rms} %, not {expected}"
    );
    assert!(
        (shoulder_rms - 4.0).abs() < 2e-3,
        "shoulder RMS {shoulder_rms} deg"
    );
}

/// The conditions of the diagnosis tables in `mill`: id, ball mass [kg], speed [rpm] (two
/// speeds, two fillings).
fn diagnosis_conditions(mill: Mill) -> Vec<Condition> {
    let charge = mill.charge_kg();
    let mut conditions = vec![
        ("j-75", charge, 75.0),
        ("j-95", charge, 95.0),
        ("half-85", 0.5 * charge, 85.0),
    ];
    if mill.four_conditions {
        conditions.push(("half-95", 0.5 * charge, 95.0));
    }
    conditions
}

/// A hidden effect and its size.
#[derive(Clone, Copy, Debug)]
enum Hidden {
    None,
    /// No-load torque [N m] added to the measured power.
    NoLoadTorque(f64),
    /// A contact coefficient of the mill: its key and value.
    Contact(&'static str, f64),
    /// The true speed is this times the quoted one.
    SpeedBasis(f64),
    /// The true drum diameter [m].
    Diameter(f64),
    /// The shoulder measured at the front end wall.
    CameraShoulder,
}

impl Hidden {
    fn expected(self) -> &'static str {
        match self {
            Hidden::None => "none",
            Hidden::NoLoadTorque(_) => "drive_train_loss",
            Hidden::Contact(key, _) => key,
            Hidden::SpeedBasis(_) => "critical_speed_basis",
            Hidden::Diameter(_) => "drum_diameter",
            Hidden::CameraShoulder => "camera_shoulder",
        }
    }
}

/// A measured table of [`diagnosis_conditions`] of `mill` with `hidden` in it, made with
/// seed `seed`; its runs are taken from and kept in `store`.
fn hidden_table(mill: Mill, hidden: Hidden, seed: u64, store: &mut MemoryStore) -> String {
    let conditions = diagnosis_conditions(mill);
    let contact = match hidden {
        Hidden::Contact(key, value) => vec![(key, value)],
        _ => vec![],
    };
    let diameter = match hidden {
        Hidden::Diameter(d) => d,
        _ => 0.15,
    };
    let speed = match hidden {
        Hidden::SpeedBasis(s) => s,
        _ => 1.0,
    };
    let run_at: Vec<Condition> = conditions
        .iter()
        .map(|&(id, m, rpm)| (id, m, rpm * speed))
        .collect();
    // replicate j is made with seed `seed + 100 j`: apart from the other tables' seeds
    // (77, 91) and the commands' own (1 and up)
    let replicates: Vec<Vec<(f64, f64, f64)>> = (0..mill.replicates.max(1) as u64)
        .map(|j| {
            let made = dem_values_in(
                &mill.case(&contact, diameter),
                mill.protocol(),
                &run_at,
                seed + 100 * j,
                store,
            );
            made.iter()
                .zip(&run_at)
                .map(|(v, c)| {
                    let power = match hidden {
                        Hidden::NoLoadTorque(t) => {
                            v.power_w + t * c.2 * std::f64::consts::PI / 30.0
                        }
                        _ => v.power_w,
                    };
                    let [shoulder, toe] = match hidden {
                        Hidden::CameraShoulder => v.end_wall,
                        _ => v.bulk,
                    };
                    (power, shoulder, toe)
                })
                .collect()
        })
        .collect();
    if mill.replicates > 1 {
        assert!(
            !mill.with_toe,
            "replicated tables carry power and shoulder only"
        );
        return replicated_table(&conditions, &replicates);
    }
    let values: Vec<(f64, Option<f64>, Option<f64>)> = replicates[0]
        .iter()
        .map(|&(power, shoulder, toe)| (power, Some(shoulder), mill.with_toe.then_some(toe)))
        .collect();
    table_with_toe(&conditions, &values)
}

/// A measured.csv of `conditions` whose rows are the means of `replicates` (per
/// replicate, per condition: power [W], shoulder and toe [deg]; the toe is not written),
/// with the replicates' standard deviations and their count.
fn replicated_table(conditions: &[Condition], replicates: &[Vec<(f64, f64, f64)>]) -> String {
    let n = replicates.len() as f64;
    let mean_sd = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
        (m, var.sqrt())
    };
    let mut csv =
        String::from("id,mass_kg,rpm,power_w,shoulder_deg,power_sd_w,shoulder_sd_deg,replicates\n");
    for (c, (id, mass, rpm)) in conditions.iter().enumerate() {
        let power: Vec<f64> = replicates.iter().map(|r| r[c].0).collect();
        let shoulder: Vec<f64> = replicates.iter().map(|r| r[c].1).collect();
        let (p, p_sd) = mean_sd(&power);
        let (s, s_sd) = mean_sd(&shoulder);
        csv += &format!(
            "{id},{mass},{rpm},{p:.5},{s:.3},{p_sd:.5},{s_sd:.3},{}\n",
            replicates.len()
        );
    }
    csv
}

/// The diagnosis of `hidden`'s table in `mill`, made with seed `table_seed`, with
/// `candidates`: the effect named and the parameters of the first effect found. Runs
/// are taken from and kept in `store`: the tables of one matrix share their baseline
/// and candidate runs (the same case and seeds give the same run), so only the tables'
/// own runs and the verifications differ.
fn diagnosis_of(
    mill: Mill,
    hidden: Hidden,
    table_seed: u64,
    candidates: Vec<Candidate>,
    store: &mut MemoryStore,
) -> (String, String, DemDiagnosis) {
    let csv = hidden_table(mill, hidden, table_seed, store);
    let setup = DiagnosisSetup {
        case: CaseTemplate::parse(&mill.case(&[], 0.15)).unwrap(),
        table: parse_measured(Path::new("hidden.csv"), &csv).unwrap(),
        protocol: mill.protocol(),
        replicates: 0,
        node_seeds: mill.node_seeds,
        candidates,
        executor: Executor::default(),
    };
    let d = diagnose(&setup, store, &mut Silent).unwrap();
    let parameters = d
        .effects
        .first()
        .map(|e| format!("{:?}", e))
        .unwrap_or_default();
    (d.effect.clone(), parameters, d)
}

#[test]
fn diagnosis_names_none_for_the_case_itself_and_a_hidden_no_load_torque() {
    let cheap = vec![
        Candidate::DriveTrainLoss,
        Candidate::SpeedDependentLoss,
        Candidate::CameraShoulder,
    ];
    let mut store = MemoryStore::default();
    let (effect, _, _) = diagnosis_of(TINY, Hidden::None, 77, cheap.clone(), &mut store);
    assert_eq!(effect, "none");
    let (effect, found, _) = diagnosis_of(TINY, Hidden::NoLoadTorque(0.05), 77, cheap, &mut store);
    eprintln!("{found}");
    assert_eq!(effect, "drive_train_loss", "{found}");
}

#[test]
fn candidate_runs_average_the_node_seeds_asked_for() {
    // a hidden speed basis of 1.06 in the tiny mill (power 5 % up at every condition),
    // with only the speed basis to try: with two node seeds its two grid nodes and each
    // verification are the mean of two runs per condition
    let candidates = vec![Candidate::CriticalSpeedBasis];
    let conditions = diagnosis_conditions(TINY).len();
    let mut store = MemoryStore::default();
    let mut candidate_runs = [0usize; 2];
    for (k, seeds) in [1usize, 2].into_iter().enumerate() {
        let mill = Mill {
            node_seeds: seeds,
            ..TINY
        };
        let (effect, found, d) = diagnosis_of(
            mill,
            Hidden::SpeedBasis(1.06),
            77,
            candidates.clone(),
            &mut store,
        );
        assert_eq!(effect, "critical_speed_basis", "{found}");
        assert_eq!(d.node_seeds, seeds);
        candidate_runs[k] = d.runs - d.replicates * conditions;
    }
    // every candidate run is made `seeds` times at each condition: two nodes and at
    // least one verification (how many the refinement takes depends on the runs)
    for (k, seeds) in [1usize, 2].into_iter().enumerate() {
        assert_eq!(
            candidate_runs[k] % (seeds * conditions),
            0,
            "{candidate_runs:?}"
        );
        assert!(
            candidate_runs[k] >= 3 * seeds * conditions,
            "{candidate_runs:?}"
        );
    }
}

/// The hidden effects of the matrix the diagnosis was developed on (tables made with
/// seed 77): each at two sizes where it has them, and none.
const DEVELOPED_ON: [Hidden; 9] = [
    Hidden::None,
    Hidden::NoLoadTorque(0.03),
    Hidden::NoLoadTorque(0.08),
    Hidden::Contact("rolling_ball_wall", 0.003),
    Hidden::Contact("rolling_ball_wall", 0.05),
    Hidden::SpeedBasis(1.05),
    Hidden::SpeedBasis(0.94),
    Hidden::Diameter(0.16),
    Hidden::CameraShoulder,
];

/// Hidden effects not looked at while the diagnosis was made (tables made with seed
/// 91): other sizes, and two coefficients the first matrix does not hide.
const HELD_OUT: [Hidden; 9] = [
    Hidden::None,
    Hidden::NoLoadTorque(0.05),
    Hidden::Contact("rolling_ball_wall", 0.03),
    Hidden::Contact("rolling_ball_ball", 0.06),
    Hidden::Contact("friction_ball_ball", 0.3),
    Hidden::SpeedBasis(1.04),
    Hidden::SpeedBasis(0.97),
    Hidden::Diameter(0.145),
    Hidden::CameraShoulder,
];

/// Every hidden effect of `cases` in tables made with seed `table_seed`, with every
/// candidate, in `mill`: prints the confusion matrix (docs/dem.md) and fails below the
/// issue's 90 % right.
fn confusion_in(mill: Mill, cases: &[Hidden], table_seed: u64) {
    // GRINDKIN_DEM_RUNS names a JSON file of kept runs, read before and written after
    // each table (a rerun of the matrix then runs only what changed), and a folder
    // beside it gets each table's diagnosis
    let cache = std::env::var_os("GRINDKIN_DEM_RUNS").map(std::path::PathBuf::from);
    let mut store = match cache.as_deref().filter(|p| p.is_file()) {
        Some(p) => MemoryStore::with(
            serde_json::from_str::<Vec<StoredRun>>(&std::fs::read_to_string(p).unwrap()).unwrap(),
        ),
        None => MemoryStore::default(),
    };
    // right: named alone; tied: named, with rivals the data cannot tell from it;
    // among: another named, the hidden one among its rivals; wrong; missed (none)
    let mut tally = std::collections::BTreeMap::<&str, usize>::new();
    for &hidden in cases {
        let t0 = std::time::Instant::now();
        let (effect, _, d) = diagnosis_of(mill, hidden, table_seed, Candidate::all(), &mut store);
        if let Some(p) = &cache {
            std::fs::write(p, serde_json::to_string(&store.runs()).unwrap()).unwrap();
            let dir = p.with_extension("diagnoses");
            std::fs::create_dir_all(&dir).unwrap();
            let name = format!(
                "{}-{}c{}x{}n{}-{table_seed}-{hidden:?}",
                mill.balls,
                diagnosis_conditions(mill).len(),
                if mill.with_toe { "-toe" } else { "" },
                mill.replicates,
                mill.node_seeds
            )
            .replace(['(', ')', '.', '"', ',', ' '], "_");
            std::fs::write(
                dir.join(name + ".json"),
                serde_json::to_string_pretty(&d).unwrap(),
            )
            .unwrap();
        }
        let rivals = d
            .effects
            .first()
            .map(|e| e.indistinguishable_from.clone())
            .unwrap_or_default();
        let verdict = if effect == hidden.expected() {
            if rivals.is_empty() {
                "right"
            } else {
                "tied"
            }
        } else if rivals.iter().any(|r| r == hidden.expected()) {
            "among"
        } else if effect == "none" {
            "missed"
        } else {
            "wrong"
        };
        *tally.entry(verdict).or_default() += 1;
        let parameters: Vec<String> = d
            .effects
            .first()
            .map(|e| {
                e.parameters
                    .iter()
                    .map(|p| match p.ci95 {
                        Some((lo, hi)) => format!("{} {:.4} ({lo:.4}-{hi:.4})", p.name, p.value),
                        None => format!("{} {:.4}", p.name, p.value),
                    })
                    .collect()
            })
            .unwrap_or_default();
        eprintln!(
            "| {hidden:?} | {} | {effect} | {verdict} | {} | {} | {:.2} -> {:.2} % | {} runs | {:.0} s",
            hidden.expected(),
            rivals.join(", "),
            parameters.join("; "),
            d.baseline_rms_pct,
            d.final_rms_pct,
            d.runs,
            t0.elapsed().as_secs_f64()
        );
    }
    let right = tally.get("right").copied().unwrap_or(0) + tally.get("tied").copied().unwrap_or(0);
    eprintln!(
        "{tally:?}: the hidden effect named in {right} of {}",
        cases.len()
    );
    assert!(
        10 * right >= 9 * cases.len(),
        "{right} of {} right in {mill:?}: {tally:?}",
        cases.len()
    );
}

/// The confusion matrix in the tiny mill (docs/dem.md).
#[test]
#[ignore]
fn confusion() {
    confusion_in(TINY, &DEVELOPED_ON, 77);
}

/// The confusion matrix in the 600-ball mill (docs/dem.md).
#[test]
#[ignore]
fn confusion_long_mill() {
    confusion_in(LONG, &DEVELOPED_ON, 77);
}

/// The held-out matrix in the 600-ball mill.
#[test]
#[ignore]
fn confusion_long_mill_held_out() {
    confusion_in(LONG, &HELD_OUT, 91);
}

/// The held-out matrix in the 600-ball mill with a fourth condition.
#[test]
#[ignore]
fn confusion_long_mill_four_conditions() {
    confusion_in(LONG_FOUR, &HELD_OUT, 91);
}

/// The held-out matrix in the 600-ball mill with the toe measured.
#[test]
#[ignore]
fn confusion_long_mill_with_toe() {
    confusion_in(LONG_TOE, &HELD_OUT, 91);
}

/// The held-out matrix in the tiny mill.
#[test]
#[ignore]
fn confusion_held_out() {
    confusion_in(TINY, &HELD_OUT, 91);
}

/// The held-out matrix in the 600-ball mill, every row the mean of four replicates.
#[test]
#[ignore]
fn confusion_long_mill_replicated() {
    confusion_in(LONG_REPLICATED, &HELD_OUT, 91);
}

/// The held-out matrix in the tiny mill, every row the mean of four replicates.
#[test]
#[ignore]
fn confusion_replicated() {
    confusion_in(TINY_REPLICATED, &HELD_OUT, 91);
}

/// The replicated held-out matrix in the 600-ball mill, every candidate run the mean of
/// four seeds.
#[test]
#[ignore]
fn confusion_long_mill_averaged() {
    confusion_in(LONG_AVERAGED, &HELD_OUT, 91);
}

/// The replicated held-out matrix in the tiny mill, every candidate run the mean of four
/// seeds.
#[test]
#[ignore]
fn confusion_averaged() {
    confusion_in(TINY_AVERAGED, &HELD_OUT, 91);
}
