//! `grindkin ucm` and `grindkin::ucm`: breakage rates from collision spectra (docs/ucm.md).
//!
//! What is checked: the spectrum-to-rate mapping against a two-bin case computed by hand;
//! D14 against D1 (a single bin by hand, many bins by integrating D14 bin by bin); mass
//! conservation to 1e-12; a synthetic round trip (UCM rates from a known response, noisy
//! sieve data, `grindkin fit`'s back-calculation, calibration recovering the response
//! within its intervals); that collision energy scales with ball mass (two tiny DEM runs);
//! the commands' outputs and their errors on bad input.

use crate::support::{bundled, error_of, grindkin, json_of};
use approx::assert_relative_eq;
use grindkin::fit::{fit_dataset, FitData, FitOptions, ScreenWeights, SelectionChoice};
use grindkin::io::dataset::Dataset;
use grindkin::pbm::{integrate, AustinBreakage, BatchGrinding, BreakageMatrix, IntegratorSettings};
use grindkin::sizes::mono_size_feed;
use grindkin::sizes::SizeClasses;
use grindkin::synth::{rng, sample_records, SievingNoise, SyntheticDataset};
use grindkin::ucm::calibrate::{calibrate, CalibrationSettings, RateTarget};
use grindkin::ucm::capture::NipLimit;
use grindkin::ucm::file::{ore_to_toml, read_ore};
use grindkin::ucm::response::ProgenyGrid;
use grindkin::ucm::spectrum::{BallClass, SyntheticSpectrum};
use grindkin::ucm::{
    BinResolved, BreakageResponse, Capture, CaptureShare, Charge, CollisionSpectrum, ContactPair,
    EnergyKind, MillRun, Progeny, SpectrumBin, TFamily, UcmOre, UcmRates,
};
use std::fmt::Write as _;
use std::path::Path;

/// The grinding-test mill of the malachite tests (docs/theory.md §5) with the DEM's ball
/// classes for 38/25/19 mm at 30/40/30 % by mass and J = 30 %.
fn test_mill(power_w: f64) -> MillRun {
    MillRun {
        title: Some("grinding-test mill, 75 % critical".into()),
        power_w,
        rpm: 53.6,
        drum_diameter_m: 0.35,
        drum_length_m: Some(0.355),
        drum_cross_section_m2: None,
        filling_j: Some(0.3),
        speed_fraction_critical: Some(0.75),
        ball_classes: vec![
            BallClass {
                diameter_m: 0.038,
                mass_kg: 0.2241,
                count: 64,
            },
            BallClass {
                diameter_m: 0.025,
                mass_kg: 0.0638,
                count: 301,
            },
            BallClass {
                diameter_m: 0.019,
                mass_kg: 0.0280,
                count: 514,
            },
        ],
    }
}

/// A broad synthetic spectrum of that mill (not a DEM result): median event energy
/// `median_j`, log-spread 2, 47/47/6 % normal/shear/rolling, 60/30/8/2 % by pair.
fn synthetic(power_w: f64, median_j: f64) -> CollisionSpectrum {
    SyntheticSpectrum {
        run: test_mill(power_w),
        e_min_j: 1e-9,
        e_max_j: 10.0,
        bins_per_decade: 10,
        median_j,
        spread: 2.0,
        kind_share: [0.47, 0.47, 0.06],
        pair_share: [0.6, 0.3, 0.08, 0.02],
    }
    .spectrum()
    .unwrap()
}

/// The malachite tests' sieves (docs/theory.md §7), 14 classes.
fn malachite_classes() -> SizeClasses {
    SizeClasses::with_top(
        vec![
            2.36, 2.0, 1.7, 1.4, 1.0, 0.71, 0.5, 0.355, 0.25, 0.18, 0.125, 0.09, 0.063,
        ],
        3.35,
    )
    .unwrap()
}

/// Writes a spectrum as a `grindkin dem run` folder (spectra.csv + summary.json).
fn write_run(dir: &Path, s: &CollisionSpectrum) {
    std::fs::create_dir_all(dir).unwrap();
    let mut csv =
        String::from("kind,pair,e_low_j,e_high_j,events_per_s,power_w,ball_d_m,partner_d_m\n");
    for b in &s.bins {
        let kind = match b.kind {
            EnergyKind::Normal => "normal",
            EnergyKind::Shear => "shear",
            EnergyKind::Rolling => "rolling",
        };
        let d = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
        let _ = writeln!(
            csv,
            "{kind},{},{:e},{:e},{:e},{:e},{},{}",
            b.pair.label(),
            b.e_low_j,
            b.e_high_j,
            b.events_per_s,
            b.power_w,
            d(b.ball_diameter_m),
            d(b.partner_diameter_m)
        );
    }
    std::fs::write(dir.join("spectra.csv"), csv).unwrap();
    let r = &s.run;
    let classes: Vec<serde_json::Value> = r
        .ball_classes
        .iter()
        .map(|c| serde_json::json!({"diameter_m": c.diameter_m, "mass_kg": c.mass_kg, "count": c.count}))
        .collect();
    let summary = serde_json::json!({
        "title": r.title, "power_w": r.power_w, "rpm": r.rpm,
        "critical_speed_diameter_m": r.drum_diameter_m,
        "case": {"drum": {"diameter_m": r.drum_diameter_m, "length_m": r.drum_length_m}},
        "filling_j": r.filling_j, "speed_fraction_critical": r.speed_fraction_critical,
        "size_classes": classes,
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
}

/// An ore on `classes` with a Vogel-Peukert response and the fixed capture of the
/// hand-computed case.
fn vp_ore(classes: SizeClasses) -> UcmOre {
    let mut ore = UcmOre::placeholder("hand", classes);
    ore.response = BreakageResponse::VogelPeukert {
        f_mat_kg_per_j_m: 1.0,
        x_wmin_j_m_per_kg: 0.05,
    };
    ore.progeny = Progeny::Austin(AustinBreakage::normalisable(0.8, 0.9, 4.5));
    ore.capture = Capture {
        share: CaptureShare::Fixed { theta_c: 0.3 },
        ..Capture::placeholder()
    };
    ore
}

#[test]
fn two_bin_spectrum_gives_the_hand_computed_rates() {
    // Two normal ball-ball bins between 25 mm balls (R_red = 6.25 mm) and one shear bin
    // (no body breakage); 6 W dissipated, 6 W drive power.
    let bins = vec![
        SpectrumBin::new(
            EnergyKind::Normal,
            ContactPair::BallBall,
            (0.02, 0.04),
            50.0,
            1.5,
        )
        .between(0.025, Some(0.025)),
        SpectrumBin::new(
            EnergyKind::Normal,
            ContactPair::BallBall,
            (0.1, 0.2),
            10.0,
            1.5,
        )
        .between(0.025, Some(0.025)),
        SpectrumBin::new(
            EnergyKind::Shear,
            ContactPair::BallShell,
            (0.02, 0.04),
            100.0,
            3.0,
        )
        .between(0.025, None),
    ];
    let mut run = test_mill(6.0);
    run.drum_length_m = None;
    let s = CollisionSpectrum::new(bins, run, "two bins").unwrap();
    // Classes -2.83+2.00 (d = sqrt(2.828 * 2) = 2.3784 mm), -2.00+1.00 (1.4142 mm), pan.
    let ore = vp_ore(SizeClasses::new(vec![2.0, 1.0]).unwrap());
    let r = UcmRates::compute(&ore, &s, &Charge::new(5.0).unwrap()).unwrap();
    // By hand, class 1 (d = 2.3784 mm): M* = 2 pi 0.5 2700 1 0.00625 (2.3784e-3)^2
    // = 2.99895e-4 kg. Bin 1: E = 1.5/50 = 0.03 J, e = E/M* = 100.035 J/kg, W_min =
    // 0.05/2.3784e-3 = 21.022 J/kg, P = 1 - exp(-1 * 2.3784e-3 * (100.035 - 21.022)) =
    // 0.171323; lambda^DEM = 50 * 0.3 * M*/5 = 8.99684e-4 1/s; 60 lambda^DEM P =
    // 9.24820e-3 1/min. Bin 2: E = 0.15 J, e = 500.176 J/kg, P = 0.680061, lambda^DEM =
    // 1.79937e-4 1/s, 7.34208e-3 1/min. S_1 = 1.659028e-2 1/min.
    assert_relative_eq!(
        r.selection_per_min[0],
        0.01659027893932391,
        max_relative = 1e-12
    );
    // Class 2 (d = 1.4142 mm): M* = 1.06029e-4 kg; P = 0.295411 and 0.857826;
    // 5.63797e-3 + 3.27435e-3 = 8.912322e-3 1/min.
    assert_relative_eq!(
        r.selection_per_min[1],
        0.00891232175694219,
        max_relative = 1e-12
    );
    assert_eq!(r.selection_per_min[2], 0.0);
    // All of it is ball-ball body breakage; the shear bin breaks nothing.
    assert_eq!(r.body_by_pair_per_min[0], r.selection_per_min);
    assert!(r.surface_per_min.iter().all(|&x| x == 0.0));
    // Austin progeny: the averaged b is the fit's b exactly.
    let b = AustinBreakage::normalisable(0.8, 0.9, 4.5)
        .matrix(&ore.classes)
        .unwrap();
    assert_relative_eq!(
        r.breakage.distribution(2, 0),
        b.distribution(2, 0),
        epsilon = 1e-15
    );
}

#[test]
fn a_single_bin_is_d1_and_many_bins_integrate_to_d1() {
    let classes = malachite_classes();
    let n = classes.n_classes();
    let ore = UcmOre::placeholder("t10", classes.clone());
    let charge = Charge::new(4.43).unwrap();
    // One normal bin (0.1-0.2 J, 200 events/s between 38 mm balls) and the rest shear.
    let bins = vec![
        SpectrumBin::new(
            EnergyKind::Normal,
            ContactPair::BallBall,
            (0.1, 0.2),
            200.0,
            30.0,
        )
        .between(0.038, Some(0.038)),
        SpectrumBin::new(
            EnergyKind::Shear,
            ContactPair::BallBall,
            (1e-3, 2e-3),
            2e4,
            30.0,
        ),
    ];
    let s = CollisionSpectrum::new(bins, test_mill(60.0), "one bin").unwrap();
    let r = UcmRates::compute(&ore, &s, &charge).unwrap();
    // D1 by hand: S_i = 60 f theta_c M*_i / H P_i(e_i), b from the t-family at t10(e_i).
    let grid = ProgenyGrid::new(&classes);
    let mut rates = vec![0.0; n];
    let mut b = vec![0.0; n * n];
    let mut column = vec![0.0; n];
    for i in 0..n - 1 {
        let d = classes.geometric_mean_mm(i);
        let m = 2.0 * std::f64::consts::PI * 0.5 * 2700.0 * 0.0095 * (1e-3 * d).powi(2);
        let e = 0.15 / m;
        rates[i] = 60.0 * 200.0 * 0.3 * m / 4.43 * ore.response.probability(e, d);
        let e50 = ore.response.median_energy_j_per_kg(d);
        let t10 = 60.0 * (1.0 - (-0.18 * e / e50).exp());
        grid.distribution_column(&TFamily::default(), t10, i, &mut column);
        for k in i + 1..n {
            b[k * n + i] = column[k];
        }
    }
    for (ucm, hand) in r.selection_per_min.iter().zip(&rates) {
        assert_relative_eq!(*ucm, *hand, max_relative = 1e-13);
    }
    let d1 = BatchGrinding::new(rates, BreakageMatrix::from_distribution(n, b).unwrap()).unwrap();
    let times = [0.5, 1.0, 2.0, 5.0, 10.0, 30.0];
    let mut feed = vec![0.0; n];
    feed[1] = 1.0;
    let a = r.batch().unwrap().solve(&feed, &times).unwrap();
    let want = d1.solve(&feed, &times).unwrap();
    for (x, y) in a.iter().flatten().zip(want.iter().flatten()) {
        assert!((x - y).abs() < 1e-14, "{x} vs {y}");
    }
    // A full spectrum: D14 integrated bin by bin equals the exact D1 solution of the
    // reduced rates (the integrator's tolerance, 1e-11 per step).
    let s = synthetic(160.0, 3e-4);
    let r = UcmRates::compute(&ore, &s, &charge).unwrap();
    let d14 = BinResolved::new(&ore, &s, &charge).unwrap();
    assert!(d14.n_impacts() > 500, "{} impacts", d14.n_impacts());
    let exact = r.batch().unwrap().solve(&feed, &times).unwrap();
    let bins = integrate(&d14, &feed, &times, &IntegratorSettings::default()).unwrap();
    let worst = exact
        .iter()
        .flatten()
        .zip(bins.states.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "D14 bin by bin differs from D1 by {worst:e}");
    eprintln!(
        "D14 bin by bin ({} impacts) against D1: {worst:.1e}",
        d14.n_impacts()
    );
}

#[test]
fn mass_is_conserved_to_1e_12() {
    let classes = malachite_classes();
    let n = classes.n_classes();
    let charge = Charge::new(4.43).unwrap();
    let s = synthetic(160.0, 3e-4);
    let mut worst: f64 = 0.0;
    for ore in [
        UcmOre::placeholder("t10", classes.clone()),
        vp_ore(classes.clone()),
        UcmOre {
            surface: Some(grindkin::ucm::SurfaceBreakage {
                specific_energy_j_per_kg: 2e4,
                energy_share: 0.2,
                fines_ratio: 0.1,
            }),
            ..UcmOre::placeholder("surface", classes.clone())
        },
    ] {
        let r = UcmRates::compute(&ore, &s, &charge).unwrap();
        for j in 0..n - 1 {
            let col: f64 = (j + 1..n).map(|i| r.breakage.distribution(i, j)).sum();
            worst = worst.max((col - 1.0).abs());
        }
        let batch = r.batch().unwrap();
        for feed_class in [0, 3, 7] {
            let feed = mono_size_feed(&classes, feed_class, 0.97);
            let w = batch.solve(&feed, &[0.5, 2.0, 10.0, 30.0, 120.0]).unwrap();
            for x in &w {
                worst = worst.max((x.iter().sum::<f64>() - 1.0).abs());
                assert!(x.iter().all(|&v| v >= -1e-15));
            }
        }
        // The bin-resolved D14's derivative sums to zero.
        let d14 = BinResolved::new(&ore, &s, &charge).unwrap();
        let state = mono_size_feed(&classes, 2, 0.9);
        let mut dw = vec![0.0; n];
        grindkin::pbm::GrindingKinetics::rates_of_change(&d14, 0.0, &state, &mut dw);
        let scale: f64 = dw.iter().map(|v| v.abs()).sum();
        worst = worst.max(dw.iter().sum::<f64>().abs() / scale);
    }
    assert!(worst < 1e-12, "mass balance off by {worst:e}");
    eprintln!("worst mass balance: {worst:.1e}");
}

/// The known ore of the round trip: a Tavares response (E_inf = 60 J/kg, d0 = 3 mm,
/// phi = 1, sigma = 0.8, Emax/E50 = 10), theta_c = 0.5 and Austin progeny.
fn known_ore() -> UcmOre {
    let mut ore = UcmOre::placeholder("known", malachite_classes());
    ore.response = BreakageResponse::Tavares {
        e_inf_j_per_kg: 300.0,
        d0_mm: 3.0,
        phi: 1.0,
        sigma: 0.8,
        emax_ratio: 10.0,
    };
    ore.capture.share = CaptureShare::Fixed { theta_c: 0.5 };
    ore.progeny = Progeny::Austin(AustinBreakage::normalisable(0.75, 0.9, 4.0));
    ore.media_mm = Some(vec![38.0, 25.0, 19.0]);
    ore
}

/// The round trip's laboratory programme: mono-sized feeds of the top six classes,
/// ground for 0.5-20 min, sieved with the default sieving noise, as a dataset folder.
fn round_trip_dataset(dir: &Path, rates: &UcmRates, seed: u64) {
    let classes = malachite_classes();
    let batch = rates.batch().unwrap();
    let times = [0.0, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0];
    let mut records = Vec::new();
    let mut toml = String::from(
        "name = \"ucm-round-trip\"\nsource = \"synthetic\"\n\n[mill]\nball_sizes_mm = [38.0, 25.0, 19.0]\nball_mass_fractions = [0.3, 0.4, 0.3]\n",
    );
    let mut r = rng(seed);
    for j in 0..6 {
        let id = format!("T{}", j + 1);
        let feed = mono_size_feed(&classes, j, 0.97);
        let truth = batch.solve(&feed, &times).unwrap();
        records.extend(sample_records(
            &id,
            &classes,
            &times,
            &truth,
            None,
            &SievingNoise::default(),
            &mut r,
        ));
        let _ = write!(
            toml,
            "\n[[test]]\nid = \"{id}\"\nfeed_top_mm = {}\nfeed_bottom_mm = {}\n",
            classes.upper_size_mm(j),
            classes.lower_size_mm(j)
        );
    }
    SyntheticDataset {
        dataset_toml: toml,
        records,
        truth_toml: "# UCM rates of tests/suite/ucm.rs known_ore()\n".into(),
        readme: "# UCM round trip\n\nSynthetic: UCM rates of a known ore.\n".into(),
    }
    .write(dir, grindkin::io::atomic::Overwrite::Replace)
    .unwrap();
}

/// The round trip's rates as `grindkin fit` finds them from `data_dir` with `selection`
/// (back-calculation), for the six feed classes.
fn fitted_feed_rates(data_dir: &Path, selection: SelectionChoice) -> Vec<f64> {
    let dataset = Dataset::load(data_dir).unwrap();
    let data =
        FitData::from_dataset(&dataset, &ScreenWeights::from_dataset(&dataset), None).unwrap();
    let options = FitOptions {
        selection,
        ..FitOptions::default()
    };
    let fit = fit_dataset(&data, &options, None).unwrap();
    assert!(fit.converged(), "{:?}", fit.status);
    let model = fit.model.ore_model(&fit.values(), &data.reference);
    let rates = model.selection.rates(&model.classes).unwrap();
    rates[..6].to_vec()
}

/// Asserts that every `(name, true value)` of `known` lies in its calibrated 95 %
/// interval and that the calibrated rates are within 10 % of the fitted ones.
fn assert_recovered(cal: &grindkin::ucm::Calibration, known: &[(&str, f64)]) {
    for &(name, value) in known {
        let e = cal.estimates.iter().find(|e| e.name == name).unwrap();
        let (lo, hi) = e.ci95.unwrap_or_else(|| panic!("{name} has no interval"));
        eprintln!(
            "{name}: true {value}, calibrated {:.4} [{lo:.4}, {hi:.4}]",
            e.value
        );
        assert!(
            lo <= value && value <= hi,
            "{name}: {value} outside [{lo}, {hi}] (estimate {})",
            e.value
        );
    }
    assert!(cal.max_relative_error < 0.10, "{:?}", cal.relative_errors);
}

/// One round trip of `ore` on the synthetic reference spectrum: its rates, turned into
/// sieve data with noise (`seed`), fitted with `selection`, and calibrated with the
/// parameters `start` names free, started at their values there (the rest of the
/// response known). Prints the fitted rates against the true ones; returns the
/// calibration.
fn round_trip(
    ore: &UcmOre,
    seed: u64,
    selection: SelectionChoice,
    start: &[(&str, f64)],
) -> grindkin::ucm::Calibration {
    let spectrum = synthetic(160.0, 3e-4);
    let charge = Charge::new(4.43).unwrap();
    let truth = UcmRates::compute(ore, &spectrum, &charge).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let data_dir = dir.path().join("data");
    round_trip_dataset(&data_dir, &truth, seed);
    let fitted = fitted_feed_rates(&data_dir, selection);
    let target = RateTarget {
        classes: (0..6).collect(),
        rates_per_min: fitted.clone(),
    };
    let mut from = ore.clone();
    for &(name, value) in start {
        from.set(name, value);
    }
    let free: Vec<String> = start.iter().map(|(name, _)| name.to_string()).collect();
    let cal = calibrate(
        &from,
        &spectrum,
        &charge,
        &target,
        &free,
        &CalibrationSettings::default(),
    )
    .unwrap();
    eprintln!(
        "fitted rates vs true: {:?}; calibrated vs fitted: {:?}; flags {:?}",
        fitted
            .iter()
            .zip(&truth.selection_per_min)
            .map(|(f, t)| f / t - 1.0)
            .collect::<Vec<_>>(),
        cal.relative_errors,
        cal.flags
    );
    cal
}

#[test]
fn round_trip_recovers_the_known_response_within_its_intervals() {
    // Fitted as `grindkin fit` does (back-calculation, D5 form chosen automatically),
    // calibrated from the research note's placeholders (theta_c = 0.3, E_inf = 100,
    // d0 = 8 mm).
    let cal = round_trip(
        &known_ore(),
        11,
        SelectionChoice::Auto,
        &[("theta_c", 0.3), ("e_inf", 100.0), ("d0", 8.0)],
    );
    // The six classes cannot separate theta_c from E_inf and d0 well (a featureless
    // stretch of the rate curve), and the calibration says so.
    assert!(
        cal.flags
            .iter()
            .any(|f| f.kind == grindkin::fit::FlagKind::HighCorrelation),
        "{:?}",
        cal.flags
    );
    assert_recovered(&cal, &[("theta_c", 0.5), ("e_inf", 300.0), ("d0", 3.0)]);
}

/// The round trip with a nip limit (D22) in the known ore: its rates peak inside the
/// feed classes (particles above `d_nip`, about 6 mm on the shell and 3 mm between two
/// balls, escape the nip). Fitted with the free-form selection function (D23, which
/// follows the peak without D5's shape) and calibrated from the placeholders and a nip
/// limit started at twice its size and half its sharpness, the known response, nip size
/// and sharpness are recovered within their intervals. The six classes determine the
/// nip size well (measured: 0.257, interval 0.227-0.291, truth 0.25) but not theta_c,
/// E_inf and d0 apart (they trade along one valley), and the calibration says so.
#[test]
fn round_trip_with_a_nip_limit_recovers_the_nip_size_and_the_response() {
    let mut ore = known_ore();
    ore.capture.nip_limit = Some(NipLimit {
        size_ratio: 0.25,
        exponent: 6.0,
    });
    let truth =
        UcmRates::compute(&ore, &synthetic(160.0, 3e-4), &Charge::new(4.43).unwrap()).unwrap();
    let s = &truth.selection_per_min;
    let peak = (0..6).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap();
    assert!(
        0 < peak && peak < 5,
        "the rates peak at class {peak}: {s:?}"
    );
    let cal = round_trip(
        &ore,
        12,
        SelectionChoice::Free,
        &[
            ("theta_c", 0.3),
            ("e_inf", 100.0),
            ("d0", 8.0),
            ("nip_ratio", 0.5),
            ("nip_exponent", 3.0),
        ],
    );
    let nip = cal
        .estimates
        .iter()
        .find(|e| e.name == "nip_ratio")
        .unwrap();
    let (lo, hi) = nip.ci95.unwrap();
    assert!(hi / lo < 1.5, "nip_ratio interval [{lo}, {hi}]");
    assert!(
        cal.flags
            .iter()
            .any(|f| f.kind == grindkin::fit::FlagKind::NearSingular),
        "{:?}",
        cal.flags
    );
    assert_recovered(
        &cal,
        &[
            ("theta_c", 0.5),
            ("e_inf", 300.0),
            ("d0", 3.0),
            ("nip_ratio", 0.25),
            ("nip_exponent", 6.0),
        ],
    );
}

/// A short DEM run of mono-sized balls of `diameter_m` filling 30 % of a 0.35 m drum
/// (a 0.1 m slice of the grinding-test mill, 4 lifters) at 75 % of critical: the
/// energy-weighted median of the events' normal dissipated energy \[J\] (half of all
/// impact dissipation happens above it) and the mean drive power \[W\].
fn dem_energy_and_power(diameter_m: f64) -> (f64, f64) {
    use grindkin::dem::config::DemCase;
    use grindkin::dem::events::CollectEvents;
    use grindkin::dem::run::{run_case, NoProgress};
    let case = DemCase::from_toml_str(&format!(
        "[drum]\ndiameter_m = 0.35\nlength_m = 0.1\nlifters = 4\nlifter_height_m = 0.01\n\
         lifter_width_m = 0.02\n[balls]\ndiameter_m = {diameter_m}\nfilling = 0.3\n\
         density = 7800.0\nyoungs_modulus = 2.08e11\npoisson = 0.3\n[wall]\ndensity = 1522.0\n\
         youngs_modulus = 3.33e11\npoisson = 0.5\n[contact]\nrestitution_ball_ball = 0.75\n\
         restitution_ball_wall = 0.45\nfriction_ball_ball = 0.5\nfriction_ball_wall = 0.65\n\
         rolling_ball_ball = 0.02\nrolling_ball_wall = 0.01\n[run]\nspeed_fraction_critical = 0.75\n\
         settle_s = 0.3\nwarmup_revolutions = 0.5\nrevolutions = 1.0\nshear_modulus_scale = 1.78e-3\n"
    ))
    .unwrap();
    let mut events = CollectEvents::default();
    let out = run_case(&case, &mut NoProgress, &mut events).unwrap();
    let mut e: Vec<f64> = events
        .events
        .iter()
        .map(|ev| ev.normal_dissipated_j)
        .filter(|&x| x > 0.0)
        .collect();
    e.sort_by(f64::total_cmp);
    let total: f64 = e.iter().sum();
    let mut acc = 0.0;
    let median = e
        .iter()
        .find(|&&x| {
            acc += x;
            acc >= 0.5 * total
        })
        .copied()
        .unwrap();
    (median, out.summary.power_w)
}

/// Issue 12 item 6: the DEM must model the media of the tests, because collision energy
/// scales with ball mass. Same drum, speed and filling, 19 mm against 25 mm balls
/// (mass ratio 2.28): the drive power is the same, but each collision dissipates more,
/// at least in proportion to the ball mass (measured: about m^1.5, because the larger
/// balls also collide less often per ball).
#[test]
fn collision_energy_scales_with_ball_mass() {
    let (e19, p19) = dem_energy_and_power(0.019);
    let (e25, p25) = dem_energy_and_power(0.025);
    let mass_ratio = (25.0f64 / 19.0).powi(3);
    let exponent = (e25 / e19).ln() / mass_ratio.ln();
    assert!(
        (1.0..=2.0).contains(&exponent),
        "collision energy ~ m^{exponent:.2} ({e19:e} J with 19 mm, {e25:e} J with 25 mm balls)"
    );
    assert!((p25 / p19 - 1.0).abs() < 0.15, "power {p19} W vs {p25} W");
    eprintln!(
        "19 mm: {e19:.3e} J, {p19:.2} W; 25 mm: {e25:.3e} J, {p25:.2} W; energy ~ m^{exponent:.2}"
    );
}

/// A `grindkin ucm` workflow folder: the round trip's dataset, the reference run and a
/// second, more energetic run (the same mill drawing 25 % more power, with 1.6 times
/// the median event energy: a stand-in for a faster drum).
fn workflow(dir: &Path) {
    let ore = known_ore();
    let reference = synthetic(160.0, 3e-4);
    let truth = UcmRates::compute(&ore, &reference, &Charge::new(4.43).unwrap()).unwrap();
    round_trip_dataset(&dir.join("data"), &truth, 11);
    write_run(&dir.join("run75"), &reference);
    let mut faster = synthetic(200.0, 4.8e-4);
    let mut run = faster.run.clone();
    run.title = Some("faster".into());
    run.speed_fraction_critical = Some(0.85);
    faster = CollisionSpectrum::new(faster.bins, run, "x").unwrap();
    write_run(&dir.join("run85"), &faster);
}

#[test]
fn fit_then_calibrate_then_predict_and_compare_on_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    workflow(d);
    let params = d.join("params.toml");
    grindkin()
        .args(["fit"])
        .arg(d.join("data"))
        .arg("--out")
        .arg(&params)
        .assert()
        .success();
    let ore = d.join("ore.toml");
    let report = d.join("report");
    let cal = json_of(&[
        "ucm".as_ref(),
        "calibrate".as_ref(),
        "--spectra".as_ref(),
        d.join("run75").as_os_str(),
        "--fit".as_ref(),
        params.as_os_str(),
        "--data".as_ref(),
        d.join("data").as_os_str(),
        "--out".as_ref(),
        ore.as_os_str(),
        "--holdup-kg".as_ref(),
        "4.43".as_ref(),
        "--report".as_ref(),
        report.as_os_str(),
        "--json".as_ref(),
    ]);
    let c = &cal["calibration"];
    assert_eq!(c["target"]["classes"].as_array().unwrap().len(), 6);
    assert!(c["max_relative_error"].as_f64().unwrap() < 0.1, "{c}");
    for name in ["theta_c", "e_inf", "d0"] {
        let e = c["estimates"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["name"] == name)
            .unwrap();
        assert_eq!(e["provenance"], "calibrated");
        assert!(e["ci95"].is_array(), "{e}");
    }
    for f in [
        "selection.csv",
        "selection.png",
        "selection.svg",
        "spectra.png",
        "spectra_power.svg",
        "psd.png",
        "ucm.json",
        "summary.md",
    ] {
        assert!(report.join(f).is_file(), "report lacks {f}");
    }
    let summary = std::fs::read_to_string(report.join("summary.md")).unwrap();
    assert!(
        summary.contains("against a drive power of 160.00 W"),
        "{summary}"
    );
    // The calibrated ore reads back and predicts the reference grind.
    let text = std::fs::read_to_string(&ore).unwrap();
    assert!(
        text.contains("[calibration]") && text.contains("theta_c = \"calibrated\""),
        "{text}"
    );
    let p = json_of(&[
        "ucm",
        "predict",
        "--spectra",
        d.join("run75").to_str().unwrap(),
        "--ore",
        ore.to_str().unwrap(),
        "--holdup-kg",
        "4.43",
        "--feed",
        "-3.35+2.36",
        "--times",
        "1,2,5,10,15,20,25,30,40",
        "--json",
    ]);
    for key in [
        "sizes_mm",
        "selection_per_min",
        "fractions",
        "p80_mm",
        "energy_balance",
        "selection_by_pair_per_min",
    ] {
        assert!(p.get(key).is_some(), "predict JSON lacks {key}");
    }
    let s = p["selection_per_min"].as_array().unwrap();
    assert_eq!(s.len(), 14);
    for (k, fitted) in c["target"]["rates_per_min"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        let (a, b) = (s[k].as_f64().unwrap(), fitted.as_f64().unwrap());
        assert!((a / b - 1.0).abs() < 0.1, "class {k}: UCM {a} vs fit {b}");
    }
    assert_eq!(p["fractions"].as_array().unwrap().len(), 9);
    // Two conditions side by side: the more energetic run grinds faster.
    let cmp_report = d.join("compare");
    let cmp = json_of(&[
        "ucm",
        "compare",
        "--spectra",
        d.join("run75").to_str().unwrap(),
        d.join("run85").to_str().unwrap(),
        "--ore",
        ore.to_str().unwrap(),
        "--holdup-kg",
        "4.43",
        "--feed",
        "-3.35+2.36",
        "--target-p80",
        "1.0",
        "--report",
        cmp_report.to_str().unwrap(),
        "--json",
    ]);
    let conds = cmp["conditions"].as_array().unwrap();
    assert_eq!(conds.len(), 2);
    let t = |k: usize| conds[k]["time_to_target_min"].as_f64().unwrap();
    let e = |k: usize| conds[k]["energy_to_target_kwh_per_t"].as_f64().unwrap();
    assert!(
        t(1) < t(0),
        "the energetic run reaches P80 = 1 mm in {} min, the reference in {}",
        t(1),
        t(0)
    );
    // Energy = power x time / hold-up.
    assert_relative_eq!(
        e(0),
        160.0 * t(0) * 60.0 / 4.43e-3 / 3.6e6,
        max_relative = 1e-12
    );
    assert!(cmp_report.join("summary.md").is_file() && cmp_report.join("psd.svg").is_file());
}

#[test]
fn bad_inputs_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let classes = malachite_classes();
    let ore_text = ore_to_toml(&known_ore(), None, "");
    std::fs::write(d.join("ore.toml"), &ore_text).unwrap();
    let s = synthetic(160.0, 3e-4);
    let predict = |run: &Path, holdup: &str| {
        error_of(&[
            "ucm",
            "predict",
            "--spectra",
            run.to_str().unwrap(),
            "--ore",
            d.join("ore.toml").to_str().unwrap(),
            "--holdup-kg",
            holdup,
            "--feed",
            "-2.36+2.00",
            "--times",
            "1,2",
        ])
    };
    // No events.
    let mut empty = s.clone();
    for b in &mut empty.bins {
        b.events_per_s = 0.0;
        b.power_w = 0.0;
    }
    write_run(&d.join("empty"), &empty);
    let e = predict(&d.join("empty"), "4.43");
    assert!(
        e.contains("empty/spectra.csv") && e.contains("no events"),
        "{e}"
    );
    // Energies in mJ written as J (every energy and power 1000 times too large).
    let mut milli = s.clone();
    for b in &mut milli.bins {
        b.e_low_j *= 1e3;
        b.e_high_j *= 1e3;
        b.power_w *= 1e3;
    }
    milli.run.power_w *= 1e3;
    write_run(&d.join("milli"), &milli);
    let e = predict(&d.join("milli"), "4.43");
    assert!(
        e.contains("milli/spectra.csv:") && e.contains("not in joules") && e.contains("0.2241 kg"),
        "{e}"
    );
    // A hold-up of zero.
    write_run(&d.join("good"), &s);
    let e = predict(&d.join("good"), "0");
    assert!(e.contains("hold-up is 0 kg"), "{e}");
    // Balls other than the ore's: the rig's 12.15 mm media.
    let mut rig_mill = test_mill(160.0);
    rig_mill.ball_classes = vec![BallClass {
        diameter_m: 0.01215,
        mass_kg: 0.00734,
        count: 5300,
    }];
    let rig = SyntheticSpectrum {
        run: rig_mill,
        e_min_j: 1e-9,
        e_max_j: 0.1,
        bins_per_decade: 10,
        median_j: 3e-5,
        spread: 2.0,
        kind_share: [0.47, 0.47, 0.06],
        pair_share: [0.6, 0.3, 0.08, 0.02],
    }
    .spectrum()
    .unwrap();
    write_run(&d.join("rig"), &rig);
    let e = predict(&d.join("rig"), "4.43");
    assert!(
        e.contains("rig/summary.json") && e.contains("12.15 mm") && e.contains("38/25/19"),
        "{e}"
    );
    // A missing column.
    let csv = std::fs::read_to_string(d.join("good/spectra.csv")).unwrap();
    std::fs::create_dir_all(d.join("cols")).unwrap();
    std::fs::write(
        d.join("cols/spectra.csv"),
        csv.replacen("events_per_s", "events", 1),
    )
    .unwrap();
    std::fs::copy(d.join("good/summary.json"), d.join("cols/summary.json")).unwrap();
    let e = predict(&d.join("cols"), "4.43");
    assert!(e.contains("missing column 'events_per_s'"), "{e}");
    // A misspelt ore parameter names its line.
    std::fs::write(d.join("bad.toml"), ore_text.replace("sigma =", "sigmma =")).unwrap();
    let e = error_of(&[
        "ucm",
        "predict",
        "--spectra",
        d.join("good").to_str().unwrap(),
        "--ore",
        d.join("bad.toml").to_str().unwrap(),
        "--holdup-kg",
        "4.43",
        "--feed",
        "-2.36+2.00",
        "--times",
        "1",
    ]);
    assert!(e.contains("bad.toml:") && e.contains("sigmma"), "{e}");
    let _ = classes;
}

#[test]
fn the_bundled_example_ores_read_and_give_rates() {
    let s = synthetic(160.0, 3e-4);
    let charge = Charge::new(4.43).unwrap();
    for f in [
        "examples/ucm/placeholder-tavares.toml",
        "examples/ucm/placeholder-vogel-peukert.toml",
    ] {
        let ore = read_ore(&bundled(f)).unwrap().ore;
        s.check_media(ore.media_mm.as_ref().unwrap(), f).unwrap();
        let r = UcmRates::compute(&ore, &s, &charge).unwrap();
        let pan = ore.classes.pan();
        assert!(
            r.selection_per_min[..pan]
                .iter()
                .all(|&x| x > 0.0 && x.is_finite()),
            "{f}: {:?}",
            r.selection_per_min
        );
        // 4.43 kg in the grinding-test mill fills U = 0.667 of the ball bed's voids: the
        // filling law gives theta_c = 0.45 x 0.667.
        let expected = if f.contains("vogel") {
            0.45 * r.interstitial_filling.unwrap()
        } else {
            0.3
        };
        assert_relative_eq!(r.share_of_events, expected, max_relative = 1e-12);
        assert!((r.interstitial_filling.unwrap() - 0.667).abs() < 0.005);
    }
}

/// The seven bundled DEM runs of the grinding-test mill (dem-energy-spectra/), the
/// reference (the malachite tests' condition) first.
const CONDITIONS: [&str; 7] = [
    "speed-75",
    "speed-65",
    "speed-85",
    "filling-20",
    "filling-40",
    "lifters-0",
    "lifters-6",
];

/// The bundled run folder of `condition`.
fn bundled_run(condition: &str) -> std::path::PathBuf {
    bundled(&format!(
        "dem-energy-spectra/grinding-test-mill/{condition}"
    ))
}

/// The malachite hold-up of the batch tests [kg] (docs/ucm.md).
const MALACHITE_HOLDUP_KG: &str = "4.43";

/// The malachite ore calibrated at the bundled speed-75 run (docs/ucm.md "Calibration
/// at the reference"), as `grindkin ucm calibrate` wrote it.
const MALACHITE_ORE: &str = "examples/ucm/malachite.toml";

/// `grindkin fit ore-data/malachite`, then the second stage of the malachite calibration
/// (docs/ucm.md): `grindkin ucm calibrate` with the bundled speed-75 spectra against the
/// fit's rates, from the bundled ore with E_inf, d0, phi and the nip limit's ratio free
/// (theta_c at its bound 1 from the first stage, sigma held at 0.8). Returns the
/// calibration JSON; the ore is written to `dir/ore.toml`.
fn malachite_at_the_reference(dir: &Path) -> serde_json::Value {
    let params = dir.join("params.toml");
    grindkin()
        .args(["fit", "ore-data/malachite", "--out"])
        .arg(&params)
        .assert()
        .success();
    let ore = dir.join("ore.toml");
    json_of(&[
        "ucm".as_ref(),
        "calibrate".as_ref(),
        "--spectra".as_ref(),
        bundled_run("speed-75").as_os_str(),
        "--fit".as_ref(),
        params.as_os_str(),
        "--data".as_ref(),
        "ore-data/malachite".as_ref(),
        "--holdup-kg".as_ref(),
        MALACHITE_HOLDUP_KG.as_ref(),
        "--start".as_ref(),
        MALACHITE_ORE.as_ref(),
        "--free".as_ref(),
        "e_inf,d0,phi,nip_ratio".as_ref(),
        "--out".as_ref(),
        ore.as_os_str(),
        "--json".as_ref(),
    ])
}

#[test]
fn malachite_calibrated_at_the_bundled_reference_run() {
    let dir = tempfile::tempdir().unwrap();
    let cal = malachite_at_the_reference(dir.path());
    let c = &cal["calibration"];
    let classes = c["target"]["classes"].as_array().unwrap();
    assert_eq!(
        classes.len(),
        5,
        "the five mono-sized feed classes have data"
    );
    let errors: Vec<f64> = c["relative_errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_f64().unwrap())
        .collect();
    let worst = c["max_relative_error"].as_f64().unwrap();
    println!(
        "malachite at speed-75: UCM against fitted S per class {:?} %, worst {:.1} %",
        errors
            .iter()
            .map(|e| (1000.0 * e).round() / 10.0)
            .collect::<Vec<_>>(),
        100.0 * worst
    );
    // Measured 20.0 % with the nip limit of D22 and sigma held at 0.8 (31.7 % without
    // the nip limit): issue 12's 10 % is not met (docs/ucm.md: it takes sigma >= 3, at
    // which the rates stop following the impact energy). This bound keeps the measured
    // state; a model change that loses it fails here.
    assert!(worst < 0.21, "worst class error {worst}");
    assert!(
        c["rms_log_residual"].as_f64().unwrap() < 0.12,
        "{}",
        c["rms_log_residual"]
    );
    // Every free parameter is tagged calibrated, with an interval around its value, and
    // the weak identification is not hidden: e_inf trades against d0 and nip_ratio
    // (measured r = -0.985 and +0.976) and the flags say so.
    let estimates = c["estimates"].as_array().unwrap();
    let estimate = |name: &str| estimates.iter().find(|e| e["name"] == name).unwrap();
    for name in ["e_inf", "d0", "phi", "nip_ratio"] {
        assert_eq!(estimate(name)["provenance"], "calibrated", "{name}");
        let ci = estimate(name)["ci95"].as_array().unwrap();
        let value = estimate(name)["value"].as_f64().unwrap();
        assert!(
            ci[0].as_f64().unwrap() < value && value < ci[1].as_f64().unwrap(),
            "{name}"
        );
    }
    assert_eq!(estimate("nip_exponent")["provenance"], "derived");
    // The bundled ore is what the command gives (to 1e-3: the optimum is flat along the
    // correlated directions).
    let bundled_ore = read_ore(&bundled(MALACHITE_ORE)).unwrap().ore;
    for p in bundled_ore.parameters() {
        let value = estimate(&p.name)["value"].as_f64().unwrap();
        assert_relative_eq!(value, p.start, max_relative = 1e-3);
    }
    let flags: Vec<&str> = c["flags"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["message"].as_str().unwrap())
        .collect();
    assert!(
        flags
            .iter()
            .any(|f| f.contains("e_inf and d0 are correlated")),
        "{flags:?}"
    );
    assert!(
        cal["energy_balance"].is_object(),
        "the energy balance is stated"
    );
}

/// The power of the normal impacts whose energy is at least `energy_j` [W] (summed over
/// pairs and size classes, by bin centre).
fn impact_power_above_w(s: &CollisionSpectrum, energy_j: f64) -> f64 {
    s.bins
        .iter()
        .filter(|b| b.kind == EnergyKind::Normal && b.e_low_j > 0.0)
        .filter(|b| {
            let centre = if b.e_high_j.is_finite() {
                (b.e_low_j * b.e_high_j).sqrt()
            } else {
                b.e_low_j
            };
            centre >= energy_j
        })
        .map(|b| b.power_w)
        .sum()
}

#[test]
fn rates_across_speed_filling_and_lifters_follow_the_dem_impact_energy() {
    let ore = read_ore(&bundled(MALACHITE_ORE)).unwrap().ore;
    let charge = Charge::new(MALACHITE_HOLDUP_KG.parse().unwrap()).unwrap();
    // The energy that gives a top-class particle bed between two 25 mm balls its median
    // breakage energy: E50(d) M*(d) / eta.
    let d_top = ore.classes.geometric_mean_mm(0);
    let r_red = grindkin::ucm::capture::reduced_radius_m(0.025, Some(0.025));
    let threshold_j = ore.response.median_energy_j_per_kg(d_top)
        * ore.capture.captured_mass_kg(r_red, d_top)
        / ore.capture.energy_share;
    let mut top_rate = Vec::new();
    let mut impact_power = Vec::new();
    let mut drive_power = Vec::new();
    let mut report = format!(
        "top class {d_top:.2} mm breaks at E = {threshold_j:.4} J\n{:<12}{:>12}{:>14}{:>12}\n",
        "condition", "S_top/75", "P(E>E*) [W]", "drive [W]"
    );
    for c in CONDITIONS {
        let s = CollisionSpectrum::read(&bundled_run(c)).unwrap();
        let r = UcmRates::compute(&ore, &s, &charge).unwrap();
        top_rate.push(r.selection_per_min[0]);
        impact_power.push(impact_power_above_w(&s, threshold_j));
        drive_power.push(s.run.power_w);
    }
    for (k, c) in CONDITIONS.iter().enumerate() {
        let _ = writeln!(
            report,
            "{c:<12}{:>12.3}{:>14.2}{:>12.1}",
            top_rate[k] / top_rate[0],
            impact_power[k],
            drive_power[k]
        );
    }
    println!("{report}");
    // The rates follow the DEM's energy where it breaks ore: wherever the power of the
    // impacts able to break the top class differs by more than IMPACT_POWER_CONTRAST
    // between two conditions, their S_top are in the same order. (Closer than that,
    // the caught mass, the nip limit of each contact kind and the spread of fracture
    // energies decide, which one energy threshold E* does not resolve.)
    const IMPACT_POWER_CONTRAST: f64 = 1.3;
    let mut compared = 0;
    for a in 0..CONDITIONS.len() {
        for b in 0..CONDITIONS.len() {
            if impact_power[a] > IMPACT_POWER_CONTRAST * impact_power[b] {
                compared += 1;
                assert!(
                    top_rate[a] > top_rate[b],
                    "{} has {:.2} W of breaking impacts against {:.2} W in {} but not the higher rate\n{report}",
                    CONDITIONS[a],
                    impact_power[a],
                    impact_power[b],
                    CONDITIONS[b]
                );
            }
        }
    }
    assert!(
        compared >= 6,
        "too few contrasting pairs ({compared})\n{report}"
    );
    // The drive power does not: without lifters the charge slides and the drive power
    // rises while the breaking impacts fall to a sixth, and the rate with them.
    let (reference, no_lifters) = (0, 5);
    assert!(drive_power[no_lifters] > drive_power[reference], "{report}");
    assert!(
        impact_power[no_lifters] < 0.2 * impact_power[reference],
        "{report}"
    );
    assert!(top_rate[no_lifters] < 0.6 * top_rate[reference], "{report}");
}
