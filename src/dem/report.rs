//! Pictures of a DEM run, each as PNG and SVG: the drive torque against time, the
//! occupancy of the layer next to the shell by angle with the shoulder and toe found on
//! it, and a front view of the charge coloured by ball speed. The only module of
//! [`crate::dem`] that writes files; the numbers behind each picture are in the run's
//! CSV and JSON outputs.

use super::geometry::DrumGeometry;
use super::run::{Phase, RunOutput};
use crate::io::atomic::Overwrite;
use crate::plot::{Legend, LineChart, Mark, PlotError, Series};
use std::path::{Path, PathBuf};

/// Speed classes of the front view, as fractions of the drum's tip speed omega R: a
/// ball slower than half the tip speed moves with the bed, one faster than the tip
/// speed has been thrown or is cascading.
const SPEED_CLASSES: [(f64, &str); 4] = [
    (0.5, "< 0.5 ωR"),
    (1.0, "0.5-1 ωR"),
    (1.5, "1-1.5 ωR"),
    (f64::INFINITY, "> 1.5 ωR"),
];

/// File stems of the pictures [`write_plots`] writes, each as `.png` and `.svg`.
pub const PLOT_STEMS: [&str; 3] = ["torque", "charge_profile", "charge"];

/// Writes the pictures of [`PLOT_STEMS`] (`.png` and `.svg`) into `dir` and returns
/// their paths.
pub fn write_plots(
    geometry: &DrumGeometry,
    output: &RunOutput,
    dir: &Path,
    overwrite: Overwrite,
) -> Result<Vec<PathBuf>, PlotError> {
    let mut written = Vec::new();
    let charts = [
        torque_chart(output),
        profile_chart(output),
        charge_chart(geometry, output),
    ];
    for (name, chart) in PLOT_STEMS.iter().zip(charts) {
        written.extend(chart.save(&dir.join(name), overwrite)?);
    }
    Ok(written)
}

/// Drive torque of each sampling interval against time, warm-up and measured window,
/// with the window's mean.
fn torque_chart(output: &RunOutput) -> LineChart {
    let s = &output.summary;
    let phase = |p: Phase| -> Vec<(f64, f64)> {
        output
            .samples
            .iter()
            .filter(|x| x.phase == p)
            .map(|x| (x.time_s, x.torque_nm))
            .collect()
    };
    let measured = phase(Phase::Measure);
    let mut series = vec![
        Series::new("warm-up", phase(Phase::Warmup), Mark::Line, 7),
        Series::new("measured", measured.clone(), Mark::Line, 0),
    ];
    if let (Some(first), Some(last)) = (measured.first(), measured.last()) {
        series.push(Series::new(
            format!(
                "mean {:.2} N m ({:.1} W), std {:.2}",
                s.torque_nm, s.power_w, s.torque_std_nm
            ),
            vec![(first.0, s.torque_nm), (last.0, s.torque_nm)],
            Mark::Dashed,
            1,
        ));
    }
    // the start-up transient (the charge set in motion) is clipped: the scale is the
    // measured window's
    let (lo, hi) = measured
        .iter()
        .fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
    LineChart {
        title: "Drive torque (means over the sampling interval)".into(),
        x_label: "time [s]".into(),
        y_label: "torque on the charge [N m]".into(),
        y_range: (hi > lo).then_some((lo, lo + 1.5 * (hi - lo))),
        series,
        legend: Legend::UpperRight,
        ..Default::default()
    }
}

/// Occupancy of the near-shell layer by angle, the 0.5 threshold and the shoulder and
/// toe angles found where it is crossed.
fn profile_chart(output: &RunOutput) -> LineChart {
    let s = &output.summary;
    let top = output
        .charge_profile
        .iter()
        .map(|p| p.1)
        .fold(1.0, f64::max)
        * 1.05;
    let mut series = vec![
        Series::new("occupancy", output.charge_profile.clone(), Mark::Line, 0),
        Series::new(
            "threshold 0.5",
            vec![(0.0, 0.5), (360.0, 0.5)],
            Mark::Dashed,
            7,
        ),
    ];
    for (name, angle, color) in [("shoulder", s.shoulder_deg, 1), ("toe", s.toe_deg, 2)] {
        if let Some(a) = angle {
            series.push(Series::new(
                format!("{name} {a:.1}°"),
                vec![(a, 0.0), (a, top)],
                Mark::Dashed,
                color,
            ));
        }
    }
    LineChart {
        title: "Charge next to the shell (layer of 4 ball diameters)".into(),
        x_label: "angle from 3 o'clock, counter-clockwise [°]".into(),
        y_label: "occupancy / mean over 210-270° [-]".into(),
        x_range: Some((0.0, 360.0)),
        y_range: Some((0.0, top)),
        series,
        legend: Legend::UpperLeft,
        ..Default::default()
    }
}

/// Front view of the charge at the end of the run: ball centres (all along the axis)
/// by speed class, the drum and lifters, and rays to the shoulder and toe.
fn charge_chart(geometry: &DrumGeometry, output: &RunOutput) -> LineChart {
    let snap = &output.snapshot;
    let s = &output.summary;
    let cross = geometry.cross_section(snap.drum_angle_rad);
    let mm = |p: &(f64, f64)| (1e3 * p.0, 1e3 * p.1);
    let mut series = vec![Series::new(
        "",
        cross.shell_m.iter().map(mm).collect(),
        Mark::Line,
        7,
    )];
    for l in &cross.lifters_m {
        series.push(Series::new("", l.iter().map(mm).collect(), Mark::Line, 7));
    }
    let mut lower = 0.0;
    for (k, &(upper, label)) in SPEED_CLASSES.iter().enumerate() {
        let points: Vec<(f64, f64)> = snap
            .balls
            .iter()
            .filter(|b| {
                let f = b.speed_m_s / snap.tip_speed_m_s.max(f64::MIN_POSITIVE);
                f >= lower && f < upper
            })
            .map(|b| (1e3 * b.x_m, 1e3 * b.y_m))
            .collect();
        if !points.is_empty() {
            let label = format!("{label} ({})", points.len());
            series.push(Series::new(label, points, Mark::Points, [0, 2, 3, 1][k]));
        }
        lower = upper;
    }
    let r = 1e3 * geometry.circumscribed_radius_m();
    for (name, angle) in [("shoulder", s.shoulder_deg), ("toe", s.toe_deg)] {
        if let Some(a) = angle {
            let t = a.to_radians();
            series.push(Series::new(
                format!("{name} {a:.1}°"),
                vec![(0.0, 0.0), (r * t.cos(), r * t.sin())],
                Mark::Dashed,
                4,
            ));
        }
    }
    LineChart {
        title: format!(
            "Charge at t = {:.2} s, {:.1} rpm ({:.0} % critical), seen from the front",
            snap.time_s,
            s.rpm,
            100.0 * s.speed_fraction_critical
        ),
        x_label: "x [mm]".into(),
        y_label: "y [mm]".into(),
        x_range: Some((-1.05 * r, 1.05 * r)),
        y_range: Some((-1.05 * r, 1.05 * r)),
        equal_aspect: true,
        series,
        legend: Legend::UpperRight,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::config::tests::THESIS;
    use crate::dem::config::DemCase;
    use crate::dem::events::NoEvents;
    use crate::dem::run::{run_case, NoProgress};

    #[test]
    fn a_run_draws_three_pictures_in_two_formats() {
        // the thesis rig's materials in a small drum with 4 lifters and 120 balls
        let text = THESIS
            .replace(
                "diameter_m = 0.35\nlength_m = 0.355",
                "diameter_m = 0.12\nlength_m = 0.03\nlifters = 4\nlifter_height_m = 0.005\nlifter_width_m = 0.008",
            )
            .replace("diameter_m = 0.01215", "diameter_m = 0.008")
            .replace("mass_kg = 39.0", "count = 120")
            .replace(
                "speed_fraction_critical = 0.75",
                "speed_fraction_critical = 0.75\nsettle_s = 0.1\nwarmup_revolutions = 0.2\nrevolutions = 0.3",
            );
        assert!(text.contains("count = 120") && text.contains("lifters = 4"));
        let case = DemCase::from_toml_str(&text).unwrap();
        let out = run_case(&case, &mut NoProgress, &mut NoEvents).unwrap();
        assert_eq!(out.snapshot.balls.len(), 120);
        assert!(out.snapshot.tip_speed_m_s > 0.0);
        let dir = tempfile::tempdir().unwrap();
        let paths = write_plots(&case.geometry, &out, dir.path(), Overwrite::Refuse).unwrap();
        assert_eq!(paths.len(), 6);
        for p in &paths {
            let bytes = std::fs::metadata(p).unwrap().len();
            assert!(bytes > 1000, "{} is {bytes} bytes", p.display());
        }
        // refuses to replace them unless told to
        assert!(write_plots(&case.geometry, &out, dir.path(), Overwrite::Refuse).is_err());
        write_plots(&case.geometry, &out, dir.path(), Overwrite::Replace).unwrap();
    }
}
