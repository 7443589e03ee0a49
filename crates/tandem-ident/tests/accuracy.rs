//! Accuracy on records made by an independent route (tests/common: superposition of
//! closed-form step responses, not the estimator's recursion), with fixed seeds.
mod common;

use approx::assert_relative_eq;
use common::{open_loop, Rng};
use tandem_ident::synth::{synthesize, to_csv, SynthSpec};
use tandem_ident::{
    identify, Columns, Dataset, IdentOptions, Identification, IntervalMethod, Parameter,
    WarningCode,
};
use tandem_plant::Fopdt;

/// A record of `truth`: time grid, input, offsets, white noise of std `noise`.
fn record(truth: &Fopdt, t: Vec<f64>, u: Vec<f64>, y0: f64, noise: f64, seed: u64) -> Dataset {
    let clean = open_loop(&t, &u, truth.k(), truth.h(), truth.t());
    let mut rng = Rng::new(seed);
    let y = clean
        .iter()
        .map(|c| y0 + c + noise * rng.normal())
        .collect();
    Dataset::new(t, u, y, "test").unwrap()
}

fn step(n: usize, dt: f64, at: f64, u0: f64, amp: f64) -> (Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let u = t
        .iter()
        .map(|&t| if t >= at { u0 + amp } else { u0 })
        .collect();
    (t, u)
}

fn fit(d: &Dataset) -> Identification {
    identify(d, &IdentOptions::default(), |_, _| {}).unwrap()
}

fn check(id: &Identification, truth: &Fopdt, rel: f64, h_abs: f64) {
    let p = id.plant;
    assert_relative_eq!(p.k(), truth.k(), max_relative = rel);
    assert_relative_eq!(p.t(), truth.t(), max_relative = rel);
    approx::assert_abs_diff_eq!(p.h(), truth.h(), epsilon = h_abs);
}

#[test]
fn noise_free_recovers_to_1e_6() {
    for truth in [Fopdt::seed_right(), Fopdt::seed_left()] {
        let (t, u) = step(1501, 1e-3, 0.15, 2.0, 1.0);
        let id = fit(&record(&truth, t, u, 0.5, 0.0, 1));
        check(&id, &truth, 1e-6, 1e-8);
        assert_relative_eq!(id.offsets.y0, 0.5, max_relative = 1e-8);
        assert_relative_eq!(id.offsets.u0, 2.0);
        assert!(id.fit_percent > 99.9999, "{}", id.fit_percent);
        assert!(id.warnings.is_empty(), "{:?}", id.warnings);
    }
}

#[test]
fn step_1khz_one_percent_noise_with_offset() {
    let truth = Fopdt::seed_right();
    for seed in [1, 2, 3] {
        let (t, u) = step(1501, 1e-3, 0.15, 3.0, 1.0);
        let id = fit(&record(&truth, t, u, 1.2, 0.01 * truth.k(), seed));
        check(&id, &truth, 0.02, 2e-3);
        assert!(id.search.optimum_established && id.warnings.is_empty());
    }
}

#[test]
fn multi_level_500hz_two_percent_noise() {
    let truth = Fopdt::seed_left();
    let t: Vec<f64> = (0..2001).map(|i| i as f64 * 2e-3).collect();
    let levels = [0.0, 0.7, -0.4, 1.0, 0.2, -0.9, 0.5, -0.1];
    let u = t
        .iter()
        .map(|&t| levels[((t / 0.5) as usize).min(7)])
        .collect();
    let id = fit(&record(&truth, t, u, -0.3, 0.02 * truth.k(), 11));
    check(&id, &truth, 0.02, 2e-3);
}

#[test]
fn dead_time_dominant_plant() {
    // h = 3 T: same relative accuracy; h tolerance scaled (2.4 % of 0.3 s).
    let truth = Fopdt::new(0.8, 0.3, 0.1).unwrap();
    let (t, u) = step(3001, 1e-3, 0.3, 0.0, 1.0);
    check(
        &fit(&record(&truth, t, u, 0.0, 0.008, 5)),
        &truth,
        0.02,
        0.024 * 0.3,
    );
}

#[test]
fn non_uniform_sampling_prbs() {
    let truth = Fopdt::seed_right();
    let mut rng = Rng::new(9);
    let t: Vec<f64> = (0..3001)
        .map(|i| {
            (i as f64
                + if i == 0 {
                    0.0
                } else {
                    0.6 * (rng.uniform() - 0.5)
                })
                * 1e-3
        })
        .collect();
    let mut level = 1.0;
    let u = t
        .iter()
        .enumerate()
        .map(|(i, _)| {
            if i >= 300 && i % 50 == 0 && rng.uniform() < 0.5 {
                level = -level;
            }
            if i < 300 {
                0.0
            } else {
                level
            }
        })
        .collect();
    let id = fit(&record(&truth, t, u, 0.0, 0.01 * truth.k(), 9));
    assert!(!id.uniform_sampling);
    check(&id, &truth, 0.02, 2e-3);
}

#[test]
fn same_seed_same_result_and_csv_round_trip() {
    let spec = SynthSpec {
        noise: 0.01,
        seed: 4,
        ..SynthSpec::step(Fopdt::seed_left())
    };
    let d = synthesize(&spec).unwrap();
    let a = fit(&d);
    let b = fit(&d);
    assert_eq!(a.plant, b.plant);
    assert_eq!(a.pso.evaluations, b.pso.evaluations);
    let d2 = Dataset::from_csv_bytes(to_csv(&d).as_bytes(), "rt", &Columns::default()).unwrap();
    let c = fit(&d2);
    assert_relative_eq!(c.plant.k(), a.plant.k(), max_relative = 1e-6);
}

/// The README's Monte Carlo claim, asserted: 30 noise seeds of the 1 kHz seed-right step with
/// 1 % noise. For each of k, h, T: the bias is within 3 standard errors of the mean
/// (3σ/√30 ≈ 0.55σ), the reported standard errors match the spread within a factor 1.5
/// (30 samples give the spread to about ±13 %), and the 95 % interval covers the truth at
/// least 26 times in 30 (P(X ≤ 25) ≈ 1.6 % for a true 95 % interval).
#[test]
fn monte_carlo_30_seeds_bias_spread_and_coverage() {
    let truth = Fopdt::seed_right();
    let mut est: Vec<[f64; 3]> = Vec::new();
    let mut se: Vec<[f64; 3]> = Vec::new();
    let mut covered = [0usize; 3];
    let mut reported_corr: Vec<[f64; 3]> = Vec::new();
    for seed in 1000..1030 {
        let (t, u) = step(1501, 1e-3, 0.15, 3.0, 1.0);
        let id = fit(&record(&truth, t, u, 1.2, 0.01 * truth.k(), seed));
        let p = [id.plant.k(), id.plant.h(), id.plant.t()];
        let s = id.std_errors.unwrap();
        let c = id.ci95.unwrap();
        for (i, (ci, v)) in [(c.k, truth.k()), (c.h, truth.h()), (c.t, truth.t())]
            .iter()
            .enumerate()
        {
            covered[i] += usize::from(ci[0] <= *v && *v <= ci[1]);
        }
        est.push(p);
        se.push([s.k, s.h, s.t]);
        let c = id.covariance.unwrap();
        assert_eq!(
            c.order,
            [Parameter::K, Parameter::H, Parameter::T, Parameter::Y0]
        );
        for (i, sd) in [s.k, s.h, s.t, s.y0].iter().enumerate() {
            assert_relative_eq!(c.matrix[i][i].sqrt(), *sd, max_relative = 1e-12);
        }
        let r = |i: usize, j: usize| c.matrix[i][j] / (c.matrix[i][i] * c.matrix[j][j]).sqrt();
        reported_corr.push([r(0, 1), r(0, 2), r(1, 2)]);
    }
    // The covariance's correlations against the spread of the estimates themselves: with 30
    // seeds a sample correlation has a standard error of at most 1/sqrt(29) = 0.19, so they
    // must agree within 0.45 (2.4 standard errors).
    for (c, (i, j)) in [(0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
        let n = est.len() as f64;
        let mean = |k: usize| est.iter().map(|p| p[k]).sum::<f64>() / n;
        let (mi, mj) = (mean(i), mean(j));
        let cov: f64 = est.iter().map(|p| (p[i] - mi) * (p[j] - mj)).sum::<f64>();
        let vi: f64 = est.iter().map(|p| (p[i] - mi).powi(2)).sum::<f64>();
        let vj: f64 = est.iter().map(|p| (p[j] - mj).powi(2)).sum::<f64>();
        let empirical = cov / (vi * vj).sqrt();
        let reported = reported_corr.iter().map(|r| r[c]).sum::<f64>() / n;
        eprintln!("corr({i},{j}): empirical {empirical:+.3}, reported {reported:+.3}");
        assert!(
            (empirical - reported).abs() <= 0.45,
            "corr({i},{j}): empirical {empirical} vs reported {reported}"
        );
    }
    let n = est.len() as f64;
    let tv = [truth.k(), truth.h(), truth.t()];
    for i in 0..3 {
        let mean = est.iter().map(|p| p[i]).sum::<f64>() / n;
        let sd = (est.iter().map(|p| (p[i] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let se_mean = se.iter().map(|s| s[i]).sum::<f64>() / n;
        let bias = (mean - tv[i]) / sd;
        eprintln!(
            "param {i}: bias {bias:+.3} sd, spread/reported {:.3}, covered {}/30",
            sd / se_mean,
            covered[i]
        );
        assert!(bias.abs() <= 3.0 / n.sqrt(), "param {i}: bias {bias} sd");
        assert!(
            (1.0 / 1.5..=1.5).contains(&(sd / se_mean)),
            "param {i}: {sd} vs {se_mean}"
        );
        assert!(covered[i] >= 26, "param {i}: covered {}", covered[i]);
    }
}

/// Where the likelihood is regular (a clear delay, 1 % noise), the profile-likelihood interval
/// of `h` agrees with the Jacobian's `± 1.96 σ` (two independent routes to the same
/// asymptotic interval).
#[test]
fn profile_interval_of_h_matches_wald_when_regular() {
    let truth = Fopdt::seed_right();
    let (t, u) = step(1501, 1e-3, 0.15, 3.0, 1.0);
    let id = fit(&record(&truth, t, u, 1.2, 0.01 * truth.k(), 2));
    assert_eq!(id.ci95_h_method, IntervalMethod::ProfileLikelihood);
    let ci = id.ci95.unwrap().h;
    let s = id.std_errors.unwrap().h;
    assert_relative_eq!(ci[1] - ci[0], 2.0 * 1.96 * s, max_relative = 0.05);
    assert_relative_eq!(0.5 * (ci[0] + ci[1]), id.plant.h(), epsilon = 0.05 * s);
}

/// A delay-free plant: the `h` interval respects `h >= 0` (no negative delays) and says so.
#[test]
fn regression_issue8_h_interval_respects_zero() {
    let truth = Fopdt::new(1.0, 0.0, 0.05).unwrap();
    let (t, u) = step(1000, 1e-3, 0.1, 0.0, 1.0);
    let id = fit(&record(&truth, t, u, 0.0, 0.02, 8));
    let ci = id.ci95.unwrap();
    assert!(ci.h[0] >= 0.0 && ci.h[1] > id.plant.h(), "{ci:?}");
    assert!(ci.t[0] > 0.0);
    assert_eq!(
        ci.h[0] == 0.0,
        id.ci95_clipped.contains(&Parameter::H),
        "{:?}",
        id.ci95_clipped
    );
    if ci.h[0] == 0.0 {
        assert!(id.warning_codes.contains(&WarningCode::IntervalClipped));
    }
    // The estimate at h = 0 is on its bound: said too.
    if id.plant.h() == 0.0 {
        assert!(
            id.warning_codes.contains(&WarningCode::OnBound),
            "{:?}",
            id.warnings
        );
    }
}

/// Absurdly wide bounds neither thin the scan nor flag an estimate as "on a bound".
#[test]
fn regression_issue8_huge_bounds_still_find_the_optimum() {
    let truth = Fopdt::seed_right();
    let (t, u) = step(1501, 1e-3, 0.15, 3.0, 1.0);
    let d = record(&truth, t, u, 1.2, 0.01 * truth.k(), 1);
    let base = fit(&d);
    let opts = IdentOptions {
        bounds: tandem_ident::Bounds::parse("h=0:1e300,T=1e-300:1e300").unwrap(),
        ..IdentOptions::default()
    };
    let wide = identify(&d, &opts, |_, _| {}).unwrap();
    assert_relative_eq!(wide.sse, base.sse, max_relative = 1e-6);
    assert!(
        !wide.warning_codes.contains(&WarningCode::OnBound),
        "{:?}",
        wide.warnings
    );
}
