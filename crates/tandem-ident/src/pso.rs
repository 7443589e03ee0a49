//! Global-best particle swarm optimisation with constriction (Clerc & Kennedy, *IEEE Trans.
//! Evol. Comput.* 6(1):58–73, 2002, doi:10.1109/4235.985692):
//!
//! `v ← χ (v + c1 r1 (p − x) + c2 r2 (g − x))`, `x ← x + v`, with `χ = 0.7298`,
//! `c1 = c2 = 2.05`, `r1, r2 ~ U(0,1)` per dimension; positions clamped to the box, velocities
//! to its width. Seeded, so the same seed gives the same result; cost evaluations of a swarm
//! run in parallel (rayon) and are gathered in order, so parallelism does not change results.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use tandem_plant::noise::SplitMix64;

/// Swarm settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsoOptions {
    /// Particles.
    pub swarm: usize,
    /// Maximum iterations.
    pub iterations: usize,
    /// Seed of the random generator.
    pub seed: u64,
    /// Stop when the best cost improved by less than this fraction over `patience` iterations.
    pub tolerance: f64,
    /// See `tolerance`.
    pub patience: usize,
    /// Evaluate costs in parallel.
    pub parallel: bool,
}

impl Default for PsoOptions {
    fn default() -> Self {
        Self {
            swarm: 32,
            iterations: 120,
            seed: 1,
            tolerance: 1e-10,
            patience: 25,
            parallel: true,
        }
    }
}

/// Outcome of a swarm run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PsoResult {
    /// Best position found.
    pub best: Vec<f64>,
    /// Its cost.
    pub cost: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Cost evaluations.
    pub evaluations: usize,
    /// `true` when stopped by the tolerance rather than the iteration limit.
    pub converged: bool,
}

const CHI: f64 = 0.729_843_788;
const C: f64 = 2.05;

/// Minimise `cost` over the box `lo..hi` (per dimension). Non-finite costs count as +∞.
/// `progress(iteration, iterations)` is called after each iteration.
pub fn minimize<F>(
    cost: F,
    lo: &[f64],
    hi: &[f64],
    opts: &PsoOptions,
    mut progress: impl FnMut(usize, usize),
) -> PsoResult
where
    F: Fn(&[f64]) -> f64 + Sync,
{
    let d = lo.len();
    let n = opts.swarm.max(2);
    let mut rng = SplitMix64::new(opts.seed);
    let width: Vec<f64> = (0..d).map(|j| hi[j] - lo[j]).collect();
    let mut x: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..d).map(|j| lo[j] + width[j] * rng.uniform()).collect())
        .collect();
    let mut v: Vec<Vec<f64>> = (0..n)
        .map(|_| {
            (0..d)
                .map(|j| width[j] * (rng.uniform() - 0.5) * 0.2)
                .collect()
        })
        .collect();
    let eval = |xs: &[Vec<f64>]| -> Vec<f64> {
        let f = |p: &Vec<f64>| {
            let c = cost(p);
            if c.is_finite() {
                c
            } else {
                f64::INFINITY
            }
        };
        if opts.parallel {
            xs.par_iter().map(f).collect()
        } else {
            xs.iter().map(f).collect()
        }
    };
    let mut fx = eval(&x);
    let mut evaluations = n;
    let mut pbest = x.clone();
    let mut pcost = fx.clone();
    let (mut gi, _) = argmin(&pcost);
    let mut gbest = pbest[gi].clone();
    let mut gcost = pcost[gi];
    let mut last_improvement = (0usize, gcost);
    let mut iterations = 0;
    let mut converged = false;
    for it in 1..=opts.iterations {
        iterations = it;
        for i in 0..n {
            for j in 0..d {
                let (r1, r2) = (rng.uniform(), rng.uniform());
                let vel = CHI
                    * (v[i][j] + C * r1 * (pbest[i][j] - x[i][j]) + C * r2 * (gbest[j] - x[i][j]));
                v[i][j] = vel.clamp(-width[j], width[j]);
                x[i][j] = (x[i][j] + v[i][j]).clamp(lo[j], hi[j]);
            }
        }
        fx = eval(&x);
        evaluations += n;
        for i in 0..n {
            if fx[i] < pcost[i] {
                pcost[i] = fx[i];
                pbest[i].clone_from(&x[i]);
            }
        }
        (gi, _) = argmin(&pcost);
        if pcost[gi] < gcost {
            gcost = pcost[gi];
            gbest.clone_from(&pbest[gi]);
        }
        progress(it, opts.iterations);
        if gcost < last_improvement.1 * (1.0 - opts.tolerance) {
            last_improvement = (it, gcost);
        } else if it - last_improvement.0 >= opts.patience {
            converged = true;
            break;
        }
    }
    PsoResult {
        best: gbest,
        cost: gcost,
        iterations,
        evaluations,
        converged,
    }
}

fn argmin(v: &[f64]) -> (usize, f64) {
    v.iter().copied().enumerate().fold(
        (0, f64::INFINITY),
        |a, (i, c)| if c < a.1 { (i, c) } else { a },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_rosenbrock_and_himmelblau_minima() {
        // Known minima: Rosenbrock (1, 1); Himmelblau has four, all with cost 0.
        let ros = |p: &[f64]| (1.0 - p[0]).powi(2) + 100.0 * (p[1] - p[0] * p[0]).powi(2);
        let o = PsoOptions {
            iterations: 400,
            patience: 100,
            ..PsoOptions::default()
        };
        let r = minimize(ros, &[-2.0, -1.0], &[2.0, 3.0], &o, |_, _| {});
        assert!(
            (r.best[0] - 1.0).abs() < 1e-3 && (r.best[1] - 1.0).abs() < 2e-3,
            "{r:?}"
        );
        let him =
            |p: &[f64]| (p[0] * p[0] + p[1] - 11.0).powi(2) + (p[0] + p[1] * p[1] - 7.0).powi(2);
        let r = minimize(him, &[-5.0, -5.0], &[5.0, 5.0], &o, |_, _| {});
        assert!(r.cost < 1e-8, "{r:?}");
    }

    #[test]
    fn same_seed_same_result_and_parallel_equals_serial() {
        let f =
            |p: &[f64]| (p[0] - 0.3).powi(2) + (p[1] + 0.2).powi(2) + (5.0 * p[0]).sin().powi(2);
        let o = PsoOptions {
            seed: 42,
            ..PsoOptions::default()
        };
        let a = minimize(f, &[-1.0, -1.0], &[1.0, 1.0], &o, |_, _| {});
        let b = minimize(f, &[-1.0, -1.0], &[1.0, 1.0], &o, |_, _| {});
        let c = minimize(
            f,
            &[-1.0, -1.0],
            &[1.0, 1.0],
            &PsoOptions {
                parallel: false,
                ..o
            },
            |_, _| {},
        );
        assert_eq!(a, b);
        assert_eq!(a, c);
        let d = minimize(
            f,
            &[-1.0, -1.0],
            &[1.0, 1.0],
            &PsoOptions { seed: 43, ..o },
            |_, _| {},
        );
        assert_ne!(a.best, d.best);
    }
}
