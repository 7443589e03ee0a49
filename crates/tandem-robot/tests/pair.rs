//! The paper's pair (the engine with the pair law) against closed forms and its own
//! refinements.
mod common;

use approx::assert_abs_diff_eq;
use common::{err, paper_config, robot};
use tandem_plant::Fopdt;
use tandem_robot::engine::{OwnedSample as Sample, RobotSample};
use tandem_robot::{InnerLoop, Scalar};

/// With ideal wheels, eq. (7) makes `ė = −K e` exactly in continuous time, so each error
/// component is `e_i(0) e^{−k_i t}`. The simulation holds the body rates over each control
/// period, so it matches to O(dt): check the size at 1 ms and the first-order convergence.
#[test]
fn ideal_inner_loop_errors_decay_as_exp_minus_kt() {
    let k = [0.5, 1.0, 2.0, 1.5];
    let run = |dt: f64| {
        let mut cfg = paper_config();
        cfg.inner_loop = InnerLoop::Ideal;
        cfg.duration = 6.0;
        cfg.step = dt;
        cfg.control_period = dt;
        cfg.sample_period = 0.01;
        cfg.settling_time = 0.0;
        common::pair_gains(&mut cfg, k);
        common::run(cfg.clone()).unwrap()
    };
    let dev = |s: &[Sample]| {
        let e0 = err(&s[0]);
        let mut worst = [0.0f64; 4];
        for r in s {
            for i in 0..4 {
                let exact = e0[i] * (-k[i] * r.t).exp();
                worst[i] = worst[i].max((err(r)[i] - exact).abs() / e0[i].abs());
            }
        }
        worst
    };
    let a = run(2e-3);
    let b = run(1e-3);
    let (da, db) = (dev(&a.samples), dev(&b.samples));
    eprintln!("max |e - e0 exp(-kt)| / |e0| per component: dt 2 ms {da:?}, 1 ms {db:?}");
    for i in 0..4 {
        // Relative deviation ≈ k² t dt / 2 at its worst: a few 1e-3 at dt = 1 ms.
        assert!(db[i] < 5e-3, "component {i}: deviation {} of e(0)", db[i]);
        let ratio = da[i] / db[i];
        assert!(
            (1.7..2.3).contains(&ratio),
            "component {i}: ratio {ratio} ({} / {})",
            da[i],
            db[i]
        );
    }
    assert!(!a.summary.collision && a.summary.saturation_fraction == 0.0);
}

/// With the PI-sigma wheel loops of the paper the errors stay small and converge.
#[test]
fn pi_cascade_tracks_the_paper_sine_and_converges() {
    let cfg = paper_config();
    let out = common::run(cfg.clone()).unwrap();
    let s = &out.summary;
    let e0 = err(&out.samples[0]);
    let p = s.pair().unwrap();
    assert!(!s.collision && p.singular_time_s.is_none());
    for (st, e0) in [
        (p.errors.xc, e0[0]),
        (p.errors.yc, e0[1]),
        (p.errors.distance, e0[2]),
        (p.errors.bearing, e0[3]),
    ] {
        assert!(st.max_abs <= e0.abs() * 1.5 + 0.02, "{st:?} e0 {e0}");
        assert!(st.max_abs_after_settling < 1e-3, "{st:?}");
    }
    // Converged: the last 20 s are below the earlier settled peak level.
    let tail = out.samples.iter().filter(|r| r.t > 180.0);
    for r in tail {
        assert!(err(r)[0].abs() < 5e-4 && err(r)[2].abs() < 1e-4);
    }
    // No sample carries a NaN.
    assert!(out
        .samples
        .iter()
        .all(|r| err(r).iter().all(|e| e.is_finite())
            && r.robots
                .iter()
                .all(|b| [b.x, b.y, b.phi, b.v, b.w, b.inputs[0], b.inputs[1]]
                    .iter()
                    .all(|v| v.is_finite()))));
    assert_eq!(out.samples.len(), 20_001);
}

/// The wheel plants are exact and the kinematics second order, so with the control period
/// fixed the trajectory error against a fine-step reference falls like dt². (Where the
/// delayed voltage switches inside a step, at a fraction that depends on dt, the error
/// constant varies a little between refinements; the fitted order over a factor 8 in dt is
/// what is checked.)
#[test]
fn kinematics_integration_converges_at_second_order() {
    let run = |dt: f64| {
        let mut cfg = paper_config();
        cfg.duration = 20.0;
        cfg.step = dt;
        cfg.control_period = 4e-3;
        cfg.sample_period = 0.02;
        common::run(cfg.clone()).unwrap().samples
    };
    let reference = run(1.25e-5);
    let err = |p: &[Sample]| {
        p.iter()
            .zip(&reference)
            .map(|(r, s)| {
                (r.robots[0].x - s.robots[0].x)
                    .abs()
                    .max((r.robots[1].y - s.robots[1].y).abs())
            })
            .fold(0.0, f64::max)
    };
    let (e_coarse, e_fine) = (err(&run(2e-3)), err(&run(2.5e-4)));
    let order = (e_coarse / e_fine).log2() / 3.0;
    eprintln!("position error dt 2 ms {e_coarse:.3e} m, 0.25 ms {e_fine:.3e} m, order {order:.2}");
    assert!(e_coarse < 1e-5, "{e_coarse}");
    assert!(
        (1.7..2.4).contains(&order),
        "order {order} ({e_coarse} -> {e_fine})"
    );
}

/// Large initial errors saturate the motors: voltages are scaled together (the larger one
/// sits on the limit), the run stays finite and the formation still converges.
#[test]
fn saturation_scales_both_wheels_and_recovers() {
    let mut cfg = paper_config();
    cfg.duration = 40.0;
    common::pair_gains(&mut cfg, [5.0; 4]);
    robot(&mut cfg, 0).point = [-1.5, -1.0];
    robot(&mut cfg, 1).point = [1.0, 1.5];
    let out = common::run(cfg.clone()).unwrap();
    assert!(out.summary.saturation_fraction > 0.0, "{:?}", out.summary);
    let mut seen = 0;
    for r in &out.samples {
        for (i, b) in r.robots.iter().enumerate() {
            let m = b.inputs[0].abs().max(b.inputs[1].abs());
            assert!(m <= cfg.robots[i].voltage_limit() + 1e-12);
            if b.saturated {
                seen += 1;
                assert_abs_diff_eq!(m, cfg.robots[i].voltage_limit(), epsilon = 1e-9);
            }
        }
    }
    assert!(seen > 0);
    assert!(
        out.summary
            .pair()
            .unwrap()
            .errors
            .distance
            .max_abs_after_settling
            < 1e-3
    );
}

/// Noise is seeded; a mismatched plant still converges; D → 0 is reported, never a NaN.
#[test]
fn noise_mismatch_and_singular_formation() {
    let mut cfg = paper_config();
    cfg.duration = 30.0;
    for i in 0..2 {
        let r = robot(&mut cfg, i);
        r.speed_noise = 0.05;
        r.right.actual = Fopdt::new(
            1.2 * r.right.design.k(),
            1.3 * r.right.design.h(),
            0.8 * r.right.design.t(),
        )
        .unwrap();
    }
    let a = common::run(cfg.clone()).unwrap();
    let b = common::run(cfg.clone()).unwrap();
    assert_eq!(a.samples, b.samples);
    cfg.seed = 2;
    let c = common::run(cfg.clone()).unwrap();
    assert_ne!(a.samples, c.samples);
    assert!(
        a.summary.pair().unwrap().errors.distance.rms_after_settling < 5e-3,
        "{:?}",
        a.summary.pair()
    );

    let mut cfg = paper_config();
    cfg.duration = 20.0;
    common::pair_distance(&mut cfg, Scalar::Constant { value: 0.0 });
    let e = common::run(cfg.clone()).unwrap_err();
    assert!(
        matches!(&e, tandem_robot::RobotError::DistanceNotPositive { name, .. } if name == "distance"),
        "{e}"
    );
    // A tiny positive target drives D into the singular neighbourhood.
    common::pair_distance(&mut cfg, Scalar::Constant { value: 2e-4 });
    let s = common::run(cfg.clone()).unwrap();
    assert!(s.summary.collision && s.summary.pair().unwrap().singular_time_s.is_some());
    assert!(!s.summary.passed);
    assert!(s
        .samples
        .iter()
        .all(|r| err(r).iter().all(|e| e.is_finite())));
}

/// The summary's statistics, accumulated in the loop, equal the same statistics recomputed
/// from the recorded rows when every control update is recorded.
#[test]
fn summary_statistics_match_the_recorded_rows() {
    let mut cfg = paper_config();
    cfg.duration = 15.0;
    cfg.sample_period = cfg.step;
    cfg.settling_time = 5.0;
    let out = common::run(cfg.clone()).unwrap();
    let s = &out.summary;
    let rows = &out.samples;
    assert_eq!(rows.len(), s.control_updates + 1);
    let stats = |i: usize, from: f64| {
        let v: Vec<f64> = rows
            .iter()
            .filter(|r| r.t >= from)
            .map(|r| err(r)[i])
            .collect();
        let rms = (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt();
        let max = v.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        (rms, max)
    };
    let pe = s.pair().unwrap();
    for (i, st) in [
        pe.errors.xc,
        pe.errors.yc,
        pe.errors.distance,
        pe.errors.bearing,
    ]
    .iter()
    .enumerate()
    {
        let (rms, max) = stats(i, 0.0);
        let (rms_s, max_s) = stats(i, 5.0);
        assert!((rms - st.rms).abs() <= 1e-12 * rms && (max - st.max_abs).abs() == 0.0);
        assert!((rms_s - st.rms_after_settling).abs() <= 1e-12 * rms_s);
        assert!((max_s - st.max_abs_after_settling).abs() == 0.0);
    }
    // Minimum body distance from the recorded poses (axle midpoint = P − a (cos φ, sin φ)).
    let a = robot(&mut cfg, 0).drive.point_offset();
    let min_body = rows
        .iter()
        .map(|r| {
            let c = |b: &RobotSample| (b.x - a * b.phi.cos(), b.y - a * b.phi.sin());
            let (p, q) = (c(&r.robots[0]), c(&r.robots[1]));
            (p.0 - q.0).hypot(p.1 - q.1)
        })
        .fold(f64::INFINITY, f64::min);
    assert!(
        (min_body - s.min_distance_m).abs() < 1e-12,
        "{min_body} vs {}",
        s.min_distance_m
    );
    let min_d = rows
        .iter()
        .map(|r| r.pair.unwrap().actual.distance)
        .fold(f64::INFINITY, f64::min);
    assert!((min_d - pe.min_point_distance_m).abs() == 0.0);
}

/// A run stops soon after its stop flag is set, with the time it reached.
#[test]
fn a_run_is_cancelled_by_its_stop_flag() {
    use std::sync::atomic::{AtomicBool, Ordering};
    let valid = paper_config().validate().unwrap();
    let stop = AtomicBool::new(false);
    let mut rows = 0usize;
    let e = tandem_robot::simulate_until(
        &valid,
        &mut tandem_robot::engine::Discard,
        |t| {
            rows += 1;
            if t >= 50.0 {
                stop.store(true, Ordering::Relaxed);
            }
        },
        &stop,
    )
    .unwrap_err();
    let tandem_robot::RobotError::Cancelled { time } = e else {
        panic!("{e}")
    };
    // Progress comes every 2 s of this run, the stop flag is read every 0.2 s.
    assert!((50.0..=52.5).contains(&time), "{time}");
    assert!(rows < 40);
}
