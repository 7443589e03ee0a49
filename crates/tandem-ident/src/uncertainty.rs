//! Stage 5 of [`identify`](crate::identify()): the uncertainty of the estimates at the
//! optimum — covariance, standard errors, the profile-likelihood interval of `h` and the
//! 95 % intervals clipped to the physical limits.

use nalgebra::Matrix4;

use crate::identify::{Covariance, IntervalMethod, Parameter, PerParameter, PROFILE_MAX_SAMPLES};
use crate::lm::Fit;
use crate::record::{Rec, SearchBox};
use crate::residuals::FinalFit;

/// `χ²₁` 95 % quantile: the profile interval is `{h : SSE_p(h) <= SSE (1 + q/(n − 4))}`.
const CHI2_1_95: f64 = 3.841_458_820_694_124;

/// Input of [`uncertainty`].
pub(crate) struct UncertaintyInput<'a> {
    /// The full record.
    pub(crate) full: &'a Rec<'a>,
    /// The optimum as the refinement left it (its `JᵀJ`).
    pub(crate) best: &'a Fit,
    /// The fit at the optimum.
    pub(crate) fit: &'a FinalFit,
    /// The search box.
    pub(crate) bounds: &'a SearchBox,
    /// Whether the refinement ran (`IdentOptions::refine`).
    pub(crate) refine: bool,
}

/// Output of [`uncertainty`].
pub(crate) struct Uncertainty {
    /// `s² (JᵀJ)⁻¹`, `None` where `JᵀJ` is singular.
    pub(crate) covariance: Option<Covariance>,
    /// Standard errors, `None` where `JᵀJ` is singular.
    pub(crate) std_errors: Option<PerParameter<f64>>,
    /// 95 % intervals, clipped.
    pub(crate) ci95: Option<PerParameter<[f64; 2]>>,
    /// Parameters whose interval was clipped at a physical limit or search bound.
    pub(crate) clipped: Vec<Parameter>,
    /// The profile-likelihood interval of `h` and whether each end stopped at a search
    /// bound, when computed.
    pub(crate) h_profile: Option<([f64; 2], [bool; 2])>,
    /// How the `h` interval was computed.
    pub(crate) h_method: IntervalMethod,
    /// How the uncertainty was computed, in words.
    pub(crate) method: &'static str,
}

/// Profile-likelihood 95 % interval of `h` (Venzon & Moolgavkar, *Appl. Stat.* 37, 1988):
/// the delays whose profile SSE, minimised over `k`, `y0` (projection) and `T` (golden
/// section in `ln T` within ±0.5 of the optimum), stays below `SSE (1 + χ²₁,₀.₉₅/(n − 4))`.
/// Each end is bracketed outward from `h0` by doubling steps and located by 24 bisections;
/// the profile is continuous but not smooth in `h`, which bisection does not need. Returns
/// the interval and whether each end stopped at a search bound.
fn profile_h(
    rec: &Rec,
    (h0, t0, sse0): (f64, f64, f64),
    h_b: (f64, f64),
    t_b: (f64, f64),
    sigma: f64,
) -> ([f64; 2], [bool; 2]) {
    let thr = sse0 * (1.0 + CHI2_1_95 / (rec.n() as f64 - 4.0));
    let (ulo, uhi) = (
        (t0.ln() - 0.5).max(t_b.0.ln()),
        (t0.ln() + 0.5).min(t_b.1.ln()),
    );
    let prof = |h: f64| {
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let f = |u: f64| rec.project(h, u.exp()).sse;
        let (mut a, mut b) = (ulo, uhi);
        let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
        let (mut fc, mut fd) = (f(c), f(d));
        for _ in 0..25 {
            if fc < fd {
                (b, d, fd) = (d, c, fc);
                c = b - g * (b - a);
                fc = f(c);
            } else {
                (a, c, fc) = (c, d, fd);
                d = a + g * (b - a);
                fd = f(d);
            }
        }
        fc.min(fd).min(f(t0.ln()))
    };
    let mut ends = [h0; 2];
    let mut at_bound = [false; 2];
    let first = if sigma.is_finite() && sigma > 0.0 {
        2.0 * sigma
    } else {
        0.25 * rec.step
    };
    for (side, dir) in [(0usize, -1.0f64), (1, 1.0)] {
        let bound = if side == 0 { h_b.0 } else { h_b.1 };
        let mut inside = h0;
        let mut step = first.max(1e-9 * rec.step);
        let mut outside = None;
        for _ in 0..40 {
            let mut cand = h0 + dir * step;
            let last = (cand - bound) * dir >= 0.0;
            if last {
                cand = bound;
            }
            if prof(cand) > thr {
                outside = Some(cand);
                break;
            }
            inside = cand;
            if last {
                break;
            }
            step *= 2.0;
        }
        match outside {
            Some(mut out) => {
                for _ in 0..24 {
                    let mid = 0.5 * (inside + out);
                    if prof(mid) > thr {
                        out = mid;
                    } else {
                        inside = mid;
                    }
                }
                ends[side] = inside;
            }
            None => {
                ends[side] = inside;
                at_bound[side] = true;
            }
        }
    }
    (ends, at_bound)
}

/// `s² (JᵀJ)⁻¹`, symmetrised; `None` when singular or not finite.
fn covariance(jtj: &Matrix4<f64>, s2: f64) -> Option<Covariance> {
    jtj.try_inverse().and_then(|c| {
        let matrix: [[f64; 4]; 4] = std::array::from_fn(|i| {
            // Symmetrised: the inverse of a symmetric matrix is symmetric up to rounding.
            std::array::from_fn(|j| 0.5 * (c[(i, j)] + c[(j, i)]) * s2)
        });
        matrix
            .iter()
            .flatten()
            .all(|x| x.is_finite())
            .then_some(Covariance {
                order: Parameter::ALL,
                matrix,
            })
    })
}

/// `sqrt(s² diag (JᵀJ)⁻¹)`; `None` when singular or not finite.
fn std_errors(jtj: &Matrix4<f64>, s2: f64) -> Option<PerParameter<f64>> {
    jtj.try_inverse().and_then(|c| {
        let v: Vec<f64> = (0..4).map(|i| (c[(i, i)] * s2).max(0.0).sqrt()).collect();
        v.iter().all(|x| x.is_finite()).then(|| PerParameter {
            k: v[0],
            h: v[1],
            t: v[2],
            y0: v[3],
        })
    })
}

/// Wald intervals `± 1.96 σ`, the `h` interval replaced by its profile when there is one,
/// clipped at `h >= 0` (Wald) and `T > 0`; the clipped parameters are pushed on `clipped`.
fn intervals(
    fit: &FinalFit,
    s: PerParameter<f64>,
    h_profile: Option<([f64; 2], [bool; 2])>,
    clipped: &mut Vec<Parameter>,
) -> PerParameter<[f64; 2]> {
    let w = |v: f64, s: f64| [v - 1.96 * s, v + 1.96 * s];
    let mut c = PerParameter {
        k: w(fit.k, s.k),
        h: w(fit.h, s.h),
        t: w(fit.tc, s.t),
        y0: w(fit.y0, s.y0),
    };
    if let Some((ends, at_bound)) = h_profile {
        c.h = ends;
        if at_bound[0] || at_bound[1] {
            clipped.push(Parameter::H);
        }
    } else if c.h[0] < 0.0 {
        c.h[0] = 0.0;
        clipped.push(Parameter::H);
    }
    if c.t[0] <= 0.0 {
        c.t[0] = 0.0;
        clipped.push(Parameter::T);
    }
    c
}

/// The asymptotic covariance `s² (JᵀJ)⁻¹`, `s² = SSE/(n − 4)`, at the optimum (Seber & Wild,
/// *Nonlinear Regression*, §2.1; white noise assumed), `JᵀJ` that of the last
/// Levenberg–Marquardt step or, without refinement, evaluated at the optimum; standard
/// errors; for records up to [`PROFILE_MAX_SAMPLES`] (with refinement and a non-exact fit)
/// the profile-likelihood interval of `h` ([`profile_h`], Venzon & Moolgavkar 1988), else
/// its Wald interval; the 95 % intervals `± 1.96 σ` clipped to `h >= 0`, `T > 0`.
pub(crate) fn uncertainty(input: &UncertaintyInput) -> Uncertainty {
    let UncertaintyInput {
        full,
        best,
        fit,
        bounds,
        refine,
    } = *input;
    let (n, sse) = (fit.n, fit.sse);
    let jtj = if refine && best.iterations > 0 {
        best.jtj
    } else {
        let mut bufs: [Vec<f64>; 5] = std::array::from_fn(|_| Vec::new());
        full.normal(&best.p, bounds.h.0, &mut bufs).0
    };
    let s2 = sse / (n as f64 - 4.0);
    let covariance = covariance(&jtj, s2);
    let se = std_errors(&jtj, s2);
    let h_profile = (n <= PROFILE_MAX_SAMPLES && sse > 1e-20 * full.syy && refine).then(|| {
        profile_h(
            full,
            (fit.h, fit.tc, sse),
            bounds.h,
            bounds.t,
            se.map_or(f64::NAN, |s| s.h),
        )
    });
    let mut clipped = Vec::new();
    let ci95 = se.map(|s| intervals(fit, s, h_profile, &mut clipped));
    let (h_method, method) = if h_profile.is_some() {
        (
            IntervalMethod::ProfileLikelihood,
            "h: profile likelihood, SSE_p(h) <= SSE (1 + 3.84/(n - 4)); k, T, y0: jacobian, cov = s^2 (J^T J)^-1, 95 % = +-1.96 sigma, T clipped at T > 0",
        )
    } else {
        (
            IntervalMethod::Wald,
            "jacobian: cov = s^2 (J^T J)^-1 at the optimum, 95 % = +-1.96 sigma, clipped at h >= 0 and T > 0",
        )
    };
    Uncertainty {
        covariance,
        std_errors: se,
        ci95,
        clipped,
        h_profile,
        h_method,
        method,
    }
}
