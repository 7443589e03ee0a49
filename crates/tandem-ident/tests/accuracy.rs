//! The accuracy requirements on synthetic data with fixed seeds.
use tandem_ident::synth::{synthesize, to_csv, Signal, SynthSpec};
use tandem_ident::{identify, Columns, Dataset, IdentOptions};
use tandem_plant::Fopdt;

fn fit(spec: &SynthSpec) -> tandem_ident::Identification {
    let d = synthesize(spec).unwrap();
    identify(&d, &IdentOptions::default(), |_, _| {}).unwrap()
}

fn check(id: &tandem_ident::Identification, truth: &Fopdt, rel: f64, h_abs: f64) {
    let p = id.plant;
    assert!(
        (p.k() / truth.k() - 1.0).abs() < rel,
        "k {} vs {}",
        p.k(),
        truth.k()
    );
    assert!(
        (p.t() / truth.t() - 1.0).abs() < rel,
        "T {} vs {}",
        p.t(),
        truth.t()
    );
    assert!(
        (p.h() - truth.h()).abs() < h_abs,
        "h {} vs {}",
        p.h(),
        truth.h()
    );
}

#[test]
fn noise_free_recovers_to_1e_4() {
    for truth in [Fopdt::seed_right(), Fopdt::seed_left()] {
        let id = fit(&SynthSpec {
            u0: 2.0,
            y0: 0.5,
            ..SynthSpec::step(truth)
        });
        let p = id.plant;
        for (a, b) in [(p.k(), truth.k()), (p.h(), truth.h()), (p.t(), truth.t())] {
            assert!((a / b - 1.0).abs() < 1e-4, "{a} vs {b}");
        }
        assert!((id.offsets.y0 - 0.5).abs() < 1e-6 && (id.offsets.u0 - 2.0).abs() < 1e-15);
        assert!(id.fit_percent > 99.99);
    }
}

#[test]
fn step_1khz_one_percent_noise_with_offset() {
    // 1.5 s step at 1 kHz, noise 1 % of the output change k·A, offsets on input and output.
    let truth = Fopdt::seed_right();
    for seed in [1, 2, 3] {
        let id = fit(&SynthSpec {
            u0: 3.0,
            y0: 1.2,
            noise: 0.01 * truth.k(),
            seed,
            ..SynthSpec::step(truth)
        });
        check(&id, &truth, 0.02, 2e-3);
        // The reported 95 % interval covers the truth for k (asymptotic theory, 3 seeds).
        let ci = id.ci95.unwrap();
        assert!(ci.k[0] < truth.k() && truth.k() < ci.k[1], "{ci:?}");
    }
}

#[test]
fn multi_level_500hz_two_percent_noise() {
    let truth = Fopdt::seed_left();
    let spec = SynthSpec {
        signal: Signal::Steps,
        duration: 4.0,
        sample_period: 2e-3,
        noise: 0.02 * truth.k(),
        y0: -0.3,
        seed: 11,
        ..SynthSpec::step(truth)
    };
    check(&fit(&spec), &truth, 0.02, 2e-3);
}

#[test]
fn dead_time_dominant_plant() {
    // h = 3 T: same relative accuracy; h tolerance scaled (2 ms on a 0.084 s delay ≈ 2.4 %).
    let truth = Fopdt::new(0.8, 0.3, 0.1).unwrap();
    let spec = SynthSpec {
        duration: 3.0,
        noise: 0.01 * 0.8,
        seed: 5,
        ..SynthSpec::step(truth)
    };
    check(&fit(&spec), &truth, 0.02, 0.024 * 0.3);
}

#[test]
fn non_uniform_sampling_prbs() {
    let truth = Fopdt::seed_right();
    let spec = SynthSpec {
        signal: Signal::Prbs,
        duration: 3.0,
        jitter: 0.3,
        noise: 0.01 * truth.k(),
        prbs_period: Some(0.05),
        seed: 9,
        ..SynthSpec::step(truth)
    };
    let id = fit(&spec);
    assert!(!id.uniform_sampling);
    check(&id, &truth, 0.02, 2e-3);
}

#[test]
fn same_seed_same_result_and_csv_round_trip() {
    let truth = Fopdt::seed_left();
    let spec = SynthSpec {
        noise: 0.01,
        seed: 4,
        ..SynthSpec::step(truth)
    };
    let d = synthesize(&spec).unwrap();
    let a = identify(&d, &IdentOptions::default(), |_, _| {}).unwrap();
    let b = identify(&d, &IdentOptions::default(), |_, _| {}).unwrap();
    assert_eq!(a.plant, b.plant);
    assert_eq!(a.pso.evaluations, b.pso.evaluations);
    let d2 = Dataset::from_csv_bytes(to_csv(&d).as_bytes(), "rt", &Columns::default()).unwrap();
    let c = identify(&d2, &IdentOptions::default(), |_, _| {}).unwrap();
    assert!((c.plant.k() / a.plant.k() - 1.0).abs() < 1e-6);
}

#[test]
fn standard_errors_match_monte_carlo_spread() {
    // Independent route to the uncertainty: the spread of estimates over 12 noise seeds must
    // agree with the Jacobian standard error within a factor 1.6 (12 samples give the sample
    // standard deviation to roughly ±25 %).
    let truth = Fopdt::seed_right();
    let ks: Vec<(f64, f64)> = (100..112)
        .map(|seed| {
            let id = fit(&SynthSpec {
                noise: 0.02,
                seed,
                ..SynthSpec::step(truth)
            });
            (id.plant.t(), id.std_errors.unwrap().t)
        })
        .collect();
    let mean = ks.iter().map(|p| p.0).sum::<f64>() / ks.len() as f64;
    let sd = (ks.iter().map(|p| (p.0 - mean).powi(2)).sum::<f64>() / (ks.len() - 1) as f64).sqrt();
    let se = ks.iter().map(|p| p.1).sum::<f64>() / ks.len() as f64;
    assert!(sd / se < 1.6 && se / sd < 1.6, "spread {sd}, reported {se}");
}
