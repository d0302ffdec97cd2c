//! Dynamic angle of repose of a slowly turning drum.
//!
//! At 20 % of the critical speed a bed of steel balls rolls: its free surface is flat
//! and inclined at the dynamic angle of repose, which for steel balls with the thesis's
//! friction and rolling resistance lies around 25-40 degrees. Without friction and
//! rolling resistance the balls cannot hold a slope and the surface stays nearly flat,
//! which shows the measurement responds to the physics.

use grindkin::dem::config::DemCase;
use grindkin::dem::events::NoEvents;
use grindkin::dem::run::{run_case, NoProgress};

fn case(friction: f64, rolling: f64) -> DemCase {
    let text = format!(
        r#"
[drum]
diameter_m = 0.16
length_m = 0.05
periodic = true
[balls]
diameter_m = 0.008
density = 7800.0
youngs_modulus = 2.08e11
poisson = 0.3
filling = 0.35
[wall]
density = 1522.0
youngs_modulus = 3.33e11
poisson = 0.5
[contact]
restitution_ball_ball = 0.75
restitution_ball_wall = 0.45
friction_ball_ball = {friction}
friction_ball_wall = {friction}
rolling_ball_ball = {rolling}
rolling_ball_wall = {rolling}
[run]
speed_fraction_critical = 0.2
settle_s = 0.4
warmup_revolutions = 0.1
revolutions = 0.25
shear_modulus_scale = 1e-3
seed = 3
"#
    );
    DemCase::from_toml_str(&text).unwrap()
}

#[test]
fn steel_balls_roll_at_a_plausible_angle() {
    let out = run_case(&case(0.5, 0.02), &mut NoProgress, &mut NoEvents).unwrap();
    let a = out.summary.charge_inclination_deg;
    eprintln!("dynamic angle of repose at 20 % critical: {a:.2} deg");
    assert!(
        (25.0..=40.0).contains(&a),
        "dynamic angle of repose {a} deg"
    );
    // the drum lifts the charge: positive power
    assert!(out.summary.power_w > 0.0);
}

#[test]
fn frictionless_balls_keep_a_flat_surface() {
    let out = run_case(&case(0.0, 0.0), &mut NoProgress, &mut NoEvents).unwrap();
    let a = out.summary.charge_inclination_deg;
    eprintln!("frictionless: {a:.2} deg");
    assert!(a.abs() < 12.0, "frictionless surface inclined at {a} deg");
}
