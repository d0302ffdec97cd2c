//! # What is compared, and how noisy it is
//!
//! An [`Observation`] is one measured value of one row (power, shoulder or toe). A DEM
//! run's value of it ([`model_value`]) scatters from run to run: the charge is chaotic,
//! so another placement seed gives another trajectory and, over a finite window, other
//! means. [`Scatter`] is that run-to-run standard deviation, pooled over groups of runs
//! that differ only in their seed ([`Scatter::estimate`]). (The two halves of one run's
//! window are no substitute: on the small test mill their differences overstate the
//! seed-to-seed scatter of the power threefold, the halves being anti-correlated, and
//! that of the sparse end-wall profile's shoulder more; docs/dem.md.)
//!
//! The noise of a comparison ([`Scatter::comparison_sd`]) adds the measured value's own
//! ([`Observation::value_sd`]): the replicate scatter when the table gives it
//! (`power_sd_w`, ...), and without it the scatter of one DEM run (exact for tables made
//! by the DEM, an assumption for a rig, stated in every report), divided by the square
//! root of the number of replicates the value is the mean of (`replicates`, default 1).

use super::runs::RunRecord;
use super::{AngleSource, Quantity};
use crate::io::measured::{MeasuredRow, MeasuredTable};
use serde::Serialize;

/// One measured value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observation {
    /// Index of its row in the table.
    pub row: usize,
    /// The row's id.
    pub id: String,
    /// What.
    pub quantity: Quantity,
    /// The measured value [W or deg].
    pub measured: f64,
    /// The standard deviation of one replicate measurement, if given.
    pub measured_sd: Option<f64>,
    /// How many replicates `measured` is the mean of (at least 1).
    pub replicates: u32,
}

impl Observation {
    /// The standard deviation of the measured value [W or deg]: that of one replicate
    /// (the table's, or `run_sd`, one DEM run's, when the table gives none) over the
    /// square root of the number of replicates averaged.
    pub fn value_sd(&self, run_sd: f64) -> f64 {
        self.measured_sd.unwrap_or(run_sd) / f64::from(self.replicates.max(1)).sqrt()
    }
}

/// The measured value of `q` in `row`, with its standard deviation.
pub fn measured(row: &MeasuredRow, q: Quantity) -> Option<(f64, Option<f64>)> {
    match q {
        Quantity::Power => Some((row.power_w, row.power_sd_w)),
        Quantity::Shoulder => row.shoulder_deg.map(|v| (v, row.shoulder_sd_deg)),
        Quantity::Toe => row.toe_deg.map(|v| (v, row.toe_sd_deg)),
    }
}

/// Every measured value of `table`, row by row (power, shoulder, toe).
pub fn observations(table: &MeasuredTable) -> Vec<Observation> {
    let mut out = Vec::new();
    for (r, row) in table.rows.iter().enumerate() {
        for q in Quantity::ALL {
            if let Some((m, sd)) = measured(row, q) {
                out.push(Observation {
                    row: r,
                    id: row.id.clone(),
                    quantity: q,
                    measured: m,
                    measured_sd: sd,
                    replicates: row.replicates.unwrap_or(1),
                });
            }
        }
    }
    out
}

/// A run's value of `q`, with the angles taken from `angles`.
pub fn model_value(record: &RunRecord, q: Quantity, angles: AngleSource) -> Option<f64> {
    match (q, angles) {
        (Quantity::Power, _) => Some(record.power_w),
        (Quantity::Shoulder, AngleSource::Bulk) => record.shoulder_deg,
        (Quantity::Toe, AngleSource::Bulk) => record.toe_deg,
        (Quantity::Shoulder, AngleSource::EndWall) => record.end_wall_shoulder_deg,
        (Quantity::Toe, AngleSource::EndWall) => record.end_wall_toe_deg,
    }
}

/// The run-to-run standard deviation of each quantity.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scatter {
    /// Standard deviation per quantity ([`Quantity::ALL`] order) [W, deg, deg]; `None`
    /// where no group had two values.
    pub sd: [Option<f64>; 3],
    /// Degrees of freedom of each.
    pub dof: [usize; 3],
    /// The power's run-to-run standard deviation as a share of its group's mean [-],
    /// pooled over the groups (dof as `dof[0]`): the noise the diagnosis gives a power
    /// value, `power_cv` times the power. The power scatters by a fixed share, not a
    /// fixed number of watts: 0.39, 0.37 and 0.37 % at three conditions of the 600-ball
    /// test mill whose powers differ twofold (117 dof each, docs/dem.md), so one
    /// absolute pool would overweigh the low-power conditions and underweigh the high.
    pub power_cv: Option<f64>,
}

/// Smallest relative power scatter used as noise [-] (as [`SCATTER_FLOOR`]).
pub const POWER_CV_FLOOR: f64 = 1e-4;

/// Smallest scatter used as noise, per quantity (W, deg, deg): a floor so that a
/// comparison never divides by zero when a few repeats happen to agree closely.
pub const SCATTER_FLOOR: [f64; 3] = [1e-3, 0.05, 0.05];

impl Scatter {
    /// The pooled scatter of `groups`, each the records of runs that differ only in their
    /// seed, with angles from `angles`.
    pub fn estimate(groups: &[Vec<&RunRecord>], angles: AngleSource) -> Scatter {
        let values: Vec<Vec<[Option<f64>; 3]>> = groups
            .iter()
            .map(|g| {
                g.iter()
                    .map(|r| Quantity::ALL.map(|q| model_value(r, q, angles)))
                    .collect()
            })
            .collect();
        Scatter::pooled(&values)
    }

    /// The pooled scatter of `groups`: per group, the values of runs that differ only in
    /// their seed, per quantity.
    pub fn pooled(groups: &[Vec<[Option<f64>; 3]>]) -> Scatter {
        let mut sd = [None; 3];
        let mut dof = [0usize; 3];
        let (mut rel_ss, mut rel_n) = (0.0, 0usize);
        for g in groups {
            let v: Vec<f64> = g.iter().filter_map(|x| x[0]).collect();
            let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
            if v.len() < 2 || m <= 0.0 {
                continue;
            }
            rel_ss += v.iter().map(|x| (x / m - 1.0).powi(2)).sum::<f64>();
            rel_n += v.len() - 1;
        }
        let power_cv = (rel_n > 0).then(|| (rel_ss / rel_n as f64).sqrt().max(POWER_CV_FLOOR));
        for q in 0..3 {
            let (mut ss, mut n) = (0.0, 0usize);
            for g in groups {
                let v: Vec<f64> = g.iter().filter_map(|x| x[q]).collect();
                if v.len() < 2 {
                    continue;
                }
                let m = v.iter().sum::<f64>() / v.len() as f64;
                ss += v.iter().map(|x| (x - m) * (x - m)).sum::<f64>();
                n += v.len() - 1;
            }
            if n > 0 {
                sd[q] = Some((ss / n as f64).sqrt().max(SCATTER_FLOOR[q]));
                dof[q] = n;
            }
        }
        Scatter { sd, dof, power_cv }
    }

    /// The run-to-run standard deviation of `q`.
    pub fn of(&self, q: Quantity) -> Option<f64> {
        self.sd[q.index()]
    }

    /// The noise of comparing one DEM value with observation `o`: the run-to-run scatter
    /// and the measured value's own ([`Observation::value_sd`], see the module docs).
    /// `model_runs` DEM runs are averaged.
    pub fn comparison_sd(&self, o: &Observation, model_runs: usize) -> Option<f64> {
        let run = self.of(o.quantity)?;
        let measured = o.value_sd(run);
        Some((run * run / model_runs.max(1) as f64 + measured * measured).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mean_of_replicates_is_known_to_the_sd_over_the_root_of_their_count() {
        let text = "id,mass_kg,rpm,power_w,shoulder_deg,power_sd_w,replicates\n\
                    a,1,80,20,170,0.6,4\n\
                    b,1,90,22,172,,\n\
                    c,1,70,18,168,,9\n";
        let table =
            crate::io::measured::parse_measured(std::path::Path::new("m.csv"), text).unwrap();
        let obs = observations(&table);
        let scatter = Scatter {
            sd: [Some(0.4), Some(2.0), None],
            dof: [8, 8, 0],
            power_cv: None,
        };
        let sd = |id: &str, q: Quantity| {
            let o = obs.iter().find(|o| o.id == id && o.quantity == q).unwrap();
            scatter.comparison_sd(o, 1).unwrap()
        };
        // the table's replicate sd 0.6 W over sqrt(4), beside one run's 0.4 W
        assert!((sd("a", Quantity::Power) - (0.16f64 + 0.09).sqrt()).abs() < 1e-12);
        // no sd given: one run's scatter stands for one replicate's
        assert!((sd("a", Quantity::Shoulder) - (4.0f64 + 1.0).sqrt()).abs() < 1e-12);
        assert!((sd("b", Quantity::Power) - (2.0f64 * 0.16).sqrt()).abs() < 1e-12);
        assert!((sd("c", Quantity::Shoulder) - (4.0f64 + 4.0 / 9.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn pooled_scatter_uses_every_group_with_two_values() {
        let g1 = vec![
            [Some(1.0), Some(160.0), None],
            [Some(3.0), Some(162.0), None],
        ];
        let g2 = vec![
            [Some(10.0), None, None],
            [Some(12.0), None, None],
            [Some(14.0), None, None],
        ];
        let s = Scatter::pooled(&[g1, g2]);
        // power: (2 + 8) / (1 + 2) ; shoulder: 2 / 1
        assert!((s.sd[0].unwrap() - (10.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(s.dof, [3, 1, 0]);
        assert!((s.sd[1].unwrap() - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.sd[2], None);
        // relative to each group's mean: 0.5^2 + 0.5^2 in the first, (1/6)^2 + 0 +
        // (1/6)^2 in the second, over 1 + 2 dof
        let rel: f64 = (2.0 * 0.25 + 2.0 / 36.0) / 3.0;
        assert!((s.power_cv.unwrap() - rel.sqrt()).abs() < 1e-12, "{s:?}");
    }
}
