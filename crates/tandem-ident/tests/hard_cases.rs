//! The hard records of issue 8, made by an independent route (tests/common), each fitted with
//! swarm seeds 1 to 20: every seed must reach the reference optimum within 0.1 % SSE.
//!
//! The reference ("the optimum") comes from `common::reference_optimum`: a brute-force grid
//! over the whole default search box, every quarter sample in `h` for the first 64 samples
//! and every sample beyond, 48 log-spaced `T`, then Nelder–Mead from the 6 best cells. It
//! shares the model function with the estimator (tested against closed forms elsewhere) but
//! no search code. The test also fails if the estimator beats the reference by more than
//! 0.1 %, which would mean the reference is not the optimum.
mod common;

use common::{closed_loop, open_loop, reference_optimum, Rng};
use tandem_ident::pso::PsoOptions;
use tandem_ident::{identify, Dataset, IdentOptions, WarningCode};

fn sweep(name: &str, t: Vec<f64>, u: Vec<f64>, y: Vec<f64>) {
    let (sse_ref, p_ref) = reference_optimum(&t, &u, &y);
    let d = Dataset::new(t, u, y, name).unwrap();
    let mut established = 0;
    for seed in 1..=20 {
        let opts = IdentOptions {
            pso: PsoOptions {
                seed,
                ..PsoOptions::default()
            },
            ..IdentOptions::default()
        };
        let id = identify(&d, &opts, |_, _| {}).unwrap();
        let ratio = id.sse / sse_ref;
        assert!(
            ratio <= 1.0 + 1e-3,
            "{name}, seed {seed}: SSE {} vs optimum {sse_ref} ({p_ref:?}); got k {} h {} T {}",
            id.sse,
            id.plant.k(),
            id.plant.h(),
            id.plant.t()
        );
        assert!(
            ratio >= 1.0 - 1e-3,
            "{name}, seed {seed}: estimator {} below the reference {sse_ref} ({p_ref:?}): the reference search is flawed",
            id.sse
        );
        assert!(id.sse.is_finite() && id.fit_percent.is_finite());
        established += usize::from(id.search.optimum_established);
    }
    assert_eq!(established, 20, "{name}: swarm and scan disagreed");
    eprintln!("{name}: optimum {sse_ref:.6e} at {p_ref:?}; swarm agreed with the scan on {established} of 20 seeds");
}

/// A 50 Hz PRBS lab motor: h = 0.6 samples, output quantised to 0.05 rad/s, 30 s.
#[test]
fn hard_case_subsample_delay_prbs_50hz_quantised_all_seeds() {
    let dt = 0.02;
    let t: Vec<f64> = (0..1500).map(|i| i as f64 * dt).collect();
    let mut rng = Rng::new(50);
    let mut level = 1.0;
    let u: Vec<f64> = (0..t.len())
        .map(|i| {
            if i >= 10 && i % 2 == 0 && rng.uniform() < 0.5 {
                level = -level;
            }
            6.0 + level
        })
        .collect();
    let clean = open_loop(&t, &u, 2.0, 0.6 * dt, 0.15);
    let y: Vec<f64> = clean
        .iter()
        .map(|c| ((3.0 + c + 0.02 * rng.normal()) / 0.05).round() * 0.05)
        .collect();
    sweep("prbs-50Hz", t.clone(), u.clone(), y.clone());
    // A crippled swarm (2 particles, 1 iteration) is not the only safeguard: the profile
    // scan still reaches the optimum, and the disagreement is reported, not hidden.
    let (sse_ref, _) = reference_optimum(&t, &u, &y);
    let d = Dataset::new(t, u, y, "prbs").unwrap();
    let opts = IdentOptions {
        pso: PsoOptions {
            swarm: 2,
            iterations: 1,
            ..PsoOptions::default()
        },
        ..IdentOptions::default()
    };
    let id = identify(&d, &opts, |_, _| {}).unwrap();
    approx::assert_relative_eq!(id.sse, sse_ref, max_relative = 1e-3);
    assert!(!id.pso.converged);
    assert_eq!(
        id.search.optimum_established,
        !id.warning_codes
            .contains(&WarningCode::OptimumNotEstablished),
        "{:?}",
        id.search
    );
}

/// A thermal-like step: T = 300 s, h = 30 s (10 % of T), 1 s sampling, 3000 s, 0.1 K noise.
#[test]
fn hard_case_slow_thermal_step_all_seeds() {
    let t: Vec<f64> = (0..3001).map(|i| i as f64).collect();
    let u: Vec<f64> = t
        .iter()
        .map(|&t| if t >= 100.0 { 40.0 } else { 0.0 })
        .collect();
    let clean = open_loop(&t, &u, 0.6, 30.0, 300.0);
    let mut rng = Rng::new(7);
    let y: Vec<f64> = clean
        .iter()
        .map(|c| 21.0 + c + 0.1 * rng.normal())
        .collect();
    sweep("thermal", t, u, y);
}

/// Closed-loop motor data: PI with brief saturation at 5.5 V, setpoint steps, 1 kHz, 2 s.
#[test]
fn hard_case_closed_loop_with_saturation_all_seeds() {
    let t: Vec<f64> = (0..2000).map(|i| i as f64 * 1e-3).collect();
    let mut rng = Rng::new(3);
    let (u, y) = closed_loop(
        &t,
        |t| {
            if t < 0.1 {
                0.0
            } else if t < 1.0 {
                5.0
            } else {
                2.0
            }
        },
        (1.0646, 0.084, 0.056),
        (1.2, 6.0),
        (-5.5, 5.5),
        0.01,
        &mut rng,
    );
    let saturated = u.iter().filter(|v| v.abs() >= 5.5).count();
    assert!(
        (5..300).contains(&saturated),
        "saturated for {saturated} samples"
    );
    sweep("closed-loop", t, u, y);
}

/// A record that starts while the plant still responds to an earlier input change.
#[test]
fn hard_case_non_steady_start_all_seeds() {
    // Simulate from t = -0.15 s (input 0 -> 1 V there), record from t = 0.
    let full_t: Vec<f64> = (0..1650).map(|i| -0.15 + i as f64 * 1e-3).collect();
    let full_u: Vec<f64> = full_t
        .iter()
        .map(|&t| {
            if t < -0.15 + 1e-9 {
                0.0
            } else if t < 0.3 {
                1.0
            } else {
                2.0
            }
        })
        .collect();
    let clean = open_loop(&full_t, &full_u, 1.1257, 0.0954, 0.0333);
    let mut rng = Rng::new(11);
    let keep = 150..full_t.len();
    let t = full_t[keep.clone()].to_vec();
    let u = full_u[keep.clone()].to_vec();
    let y: Vec<f64> = clean[keep]
        .iter()
        .map(|c| c + 0.01 * rng.normal())
        .collect();
    sweep("non-steady", t, u, y);
}
