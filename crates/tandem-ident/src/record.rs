//! Stage 0 of [`identify`](crate::identify()): the record as the estimator sees it.
//!
//! * [`prepare`] turns a [`Dataset`] and the options into a [`Problem`]: the full record
//!   (input as a deviation from its first sample), the decimated search copy for long
//!   records, and the search box with its defaults.
//! * [`Rec`] evaluates the model on a record by **variable projection** (Golub & Pereyra,
//!   *SIAM J. Numer. Anal.* 10(2), 1973): for fixed `(h, T)` the model `y0 + k x(t; h, T)` is
//!   linear in `k` and `y0`, so both follow from centred sums in one pass ([`Rec::project`]);
//!   it also gives the SSE of a full parameter vector and the normal equations `JᵀJ`, `Jᵀr`
//!   of the Levenberg–Marquardt refinement ([`Rec::normal`]).

use std::borrow::Cow;
use std::cell::RefCell;

use nalgebra::{Matrix4, Vector4};

use crate::data::Dataset;
use crate::identify::{check_swarm, IdentOptions, SEARCH_SAMPLES};
use crate::model::{is_uniform, unit_response, ZohDelay};
use crate::IdentError;

/// `(k, y0, SSE)` for fixed `(h, T)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Proj {
    /// Projected gain.
    pub(crate) k: f64,
    /// Projected output offset.
    pub(crate) y0: f64,
    /// SSE at the projection.
    pub(crate) sse: f64,
}

/// A record prepared for the search: input deviation, output, grid.
pub(crate) struct Rec<'a> {
    t: Cow<'a, [f64]>,
    du: Cow<'a, [f64]>,
    y: Cow<'a, [f64]>,
    /// Sample period of a uniform grid.
    dt: Option<f64>,
    /// Mean sample interval.
    pub(crate) step: f64,
    ymean: f64,
    /// Centred output `y − ȳ`.
    yc: Vec<f64>,
    /// `Σ (y − ȳ)²`.
    pub(crate) syy: f64,
    k_bounds: Option<(f64, f64)>,
}

thread_local! {
    static BUF: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

impl<'a> Rec<'a> {
    fn new(
        t: Cow<'a, [f64]>,
        du: Cow<'a, [f64]>,
        y: Cow<'a, [f64]>,
        uniform: bool,
        k_bounds: Option<(f64, f64)>,
    ) -> Self {
        let n = t.len();
        let step = (t[n - 1] - t[0]) / (n - 1) as f64;
        let ymean = y.iter().sum::<f64>() / n as f64;
        let yc: Vec<f64> = y.iter().map(|v| v - ymean).collect();
        let syy = yc.iter().map(|v| v * v).sum();
        Self {
            yc,
            dt: uniform.then_some(step),
            step,
            t,
            du,
            y,
            ymean,
            syy,
            k_bounds,
        }
    }

    /// Samples.
    pub(crate) fn n(&self) -> usize {
        self.t.len()
    }

    /// The unit-gain model response `x(t; h, T)` into `out`.
    pub(crate) fn response(&self, h: f64, tc: f64, out: &mut Vec<f64>) {
        match self.dt {
            Some(dt) => ZohDelay::new(dt, h, tc).fill(&self.du, out),
            None => unit_response(&self.t, &self.du, h, tc, out),
        }
    }

    /// Variable projection: best `k`, `y0` and the SSE for `(h, T)`, in one pass.
    pub(crate) fn project(&self, h: f64, tc: f64) -> Proj {
        let sums = match self.dt {
            Some(dt) => ZohDelay::new(dt, h, tc).sums(&self.du, &self.yc),
            None => BUF.with(|b| {
                let mut b = b.borrow_mut();
                unit_response(&self.t, &self.du, h, tc, &mut b);
                b.iter()
                    .zip(self.yc.iter())
                    .fold((0.0, 0.0, 0.0), |(a, c, d), (&x, &w)| {
                        (a + x, c + x * x, d + x * w)
                    })
            }),
        };
        self.finish(sums)
    }

    /// The start of a refinement at `(h, T)`: the parameter vector `(k, h, T, y0)` with `k`
    /// and `y0` projected, and its SSE.
    pub(crate) fn start_point(&self, h: f64, tc: f64) -> ([f64; 4], f64) {
        let pr = self.project(h, tc);
        ([pr.k, h, tc, pr.y0], pr.sse)
    }

    /// Projected SSE of one delay and several time constants (four per pass on a uniform
    /// grid).
    pub(crate) fn project_row(&self, h: f64, ts: &[f64]) -> Vec<f64> {
        let Some(dt) = self.dt else {
            return ts.iter().map(|&tc| self.project(h, tc).sse).collect();
        };
        let mut out = Vec::with_capacity(ts.len());
        for c in ts.chunks(4) {
            if c.len() == 4 {
                let z: [ZohDelay; 4] = std::array::from_fn(|i| ZohDelay::new(dt, h, c[i]));
                for s in ZohDelay::sums4(&z, &self.du, &self.yc) {
                    out.push(self.finish(s).sse);
                }
            } else {
                out.extend(c.iter().map(|&tc| self.project(h, tc).sse));
            }
        }
        out
    }

    /// `(k, y0, SSE)` from the sums `(Σx, Σx², Σx (y − ȳ))`.
    fn finish(&self, (sx, sxx, sxy): (f64, f64, f64)) -> Proj {
        let ym = self.ymean;
        let n = self.n() as f64;
        let xbar = sx / n;
        let sxx_c = (sxx - sx * xbar).max(0.0);
        let mut k = if sxx_c > 1e-300 { sxy / sxx_c } else { 0.0 };
        if let Some((lo, hi)) = self.k_bounds {
            k = k.clamp(lo, hi);
        }
        let sse = (self.syy - 2.0 * k * sxy + k * k * sxx_c).max(0.0);
        Proj {
            k,
            y0: ym - k * xbar,
            sse,
        }
    }

    /// SSE of the full parameter vector `(k, h, T, y0)`, residual by residual.
    pub(crate) fn sse(&self, p: &[f64; 4], buf: &mut Vec<f64>) -> f64 {
        self.response(p[1], p[2], buf);
        buf.iter()
            .zip(self.y.iter())
            .map(|(x, y)| (p[3] + p[0] * x - y).powi(2))
            .sum()
    }

    /// `JᵀJ`, `Jᵀr` and SSE at `p`; `J` rows `[x, k ∂x/∂h, k ∂x/∂T, 1]` (central differences of
    /// the exact model in `h` and `T`, one-sided at the lower `h` bound).
    pub(crate) fn normal(
        &self,
        p: &[f64; 4],
        h_lo: f64,
        bufs: &mut [Vec<f64>; 5],
    ) -> (Matrix4<f64>, Vector4<f64>, f64) {
        let (k, h, tc, y0) = (p[0], p[1], p[2], p[3]);
        let dh = 1e-3 * self.step;
        let (ha, hb) = if h - dh < h_lo {
            (h, h + dh)
        } else {
            (h - dh, h + dh)
        };
        let dtc = 1e-5 * tc;
        let [x, xa, xb, xc, xd] = bufs;
        self.response(h, tc, x);
        self.response(ha, tc, xa);
        self.response(hb, tc, xb);
        self.response(h, tc - dtc, xc);
        self.response(h, tc + dtc, xd);
        // Upper triangle of JᵀJ (the last column of J is 1) and Jᵀr, in scalars.
        let mut a = [0.0f64; 10];
        let mut g = [0.0f64; 4];
        let mut sse = 0.0;
        let (ih, it) = (k / (hb - ha), k / (2.0 * dtc));
        for i in 0..x.len() {
            let (j0, j1, j2) = (x[i], ih * (xb[i] - xa[i]), it * (xd[i] - xc[i]));
            let r = y0 + k * j0 - self.y[i];
            a[0] += j0 * j0;
            a[1] += j0 * j1;
            a[2] += j0 * j2;
            a[3] += j0;
            a[4] += j1 * j1;
            a[5] += j1 * j2;
            a[6] += j1;
            a[7] += j2 * j2;
            a[8] += j2;
            g[0] += j0 * r;
            g[1] += j1 * r;
            g[2] += j2 * r;
            g[3] += r;
            sse += r * r;
        }
        a[9] = x.len() as f64;
        let jtj = Matrix4::new(
            a[0], a[1], a[2], a[3], a[1], a[4], a[5], a[6], a[2], a[5], a[7], a[8], a[3], a[6],
            a[8], a[9],
        );
        (jtj, Vector4::from(g), sse)
    }

    /// Decimated copy: every `m`-th sample of time and output, the input averaged over each
    /// block of `m` samples and held.
    fn decimate(&self, m: usize) -> Rec<'static> {
        let n = self.n();
        let nc = n.div_ceil(m);
        let t: Vec<f64> = (0..nc).map(|j| self.t[j * m]).collect();
        let y: Vec<f64> = (0..nc).map(|j| self.y[j * m]).collect();
        let du: Vec<f64> = (0..nc)
            .map(|j| {
                let s = &self.du[j * m..((j + 1) * m).min(n)];
                s.iter().sum::<f64>() / s.len() as f64
            })
            .collect();
        Rec::new(
            Cow::Owned(t),
            Cow::Owned(du),
            Cow::Owned(y),
            self.dt.is_some(),
            self.k_bounds,
        )
    }
}

/// The search box and the scales of the record it was derived from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SearchBox {
    /// Dead-time bounds (given, or `[0, span/2]`).
    pub(crate) h: (f64, f64),
    /// Time-constant bounds (given, or [`SearchBox::t_default`]).
    pub(crate) t: (f64, f64),
    /// Gain bounds, if given.
    pub(crate) k: Option<(f64, f64)>,
    /// The default time-constant range `[max(Δt_min/10, 1e-5 span), 2 span]`.
    pub(crate) t_default: (f64, f64),
    /// Time span of the record.
    pub(crate) span: f64,
}

/// Output of [`prepare`]: what every later stage works on.
pub(crate) struct Problem<'a> {
    /// The full record.
    pub(crate) full: Rec<'a>,
    /// Its decimated copy when the record is longer than [`SEARCH_SAMPLES`].
    coarse: Option<Rec<'static>>,
    /// Decimation factor of the search record (1: none).
    pub(crate) decimation: usize,
    /// The search box.
    pub(crate) bounds: SearchBox,
    /// Input operating point, the first input sample.
    pub(crate) u0: f64,
    /// Whether the time grid is uniform.
    pub(crate) uniform: bool,
    /// Evaluate in parallel (asked for, and a search record of at least 500 samples).
    pub(crate) parallel: bool,
}

impl Problem<'_> {
    /// The record the global phase searches: the decimated copy, or the full record.
    pub(crate) fn search_record(&self) -> &Rec<'_> {
        self.coarse.as_ref().unwrap_or(&self.full)
    }
}

/// Check the swarm settings against the caps, fill in the default search box and prepare
/// the full record and (for records longer than [`SEARCH_SAMPLES`]) its decimated search
/// copy, the coarse half of the coarse-to-fine scheme.
pub(crate) fn prepare<'a>(
    data: &'a Dataset,
    opts: &IdentOptions,
) -> Result<Problem<'a>, IdentError> {
    let n = data.len();
    let decimation = n.div_ceil(SEARCH_SAMPLES);
    let search_n = n.div_ceil(decimation);
    check_swarm(&opts.pso, search_n)?;
    let span = data.span();
    let t_default = ((data.min_interval() / 10.0).max(1e-5 * span), 2.0 * span);
    let bounds = SearchBox {
        h: opts.bounds.h.unwrap_or((0.0, 0.5 * span)),
        t: opts.bounds.t.unwrap_or(t_default),
        k: opts.bounds.k,
        t_default,
        span,
    };
    let u0 = data.u()[0];
    let uniform = is_uniform(data.t());
    let full = Rec::new(
        Cow::Borrowed(data.t()),
        Cow::Owned(data.u().iter().map(|u| u - u0).collect()),
        Cow::Borrowed(data.y()),
        uniform,
        opts.bounds.k,
    );
    let coarse = (decimation > 1).then(|| full.decimate(decimation));
    let search_len = coarse.as_ref().map_or(full.n(), Rec::n);
    Ok(Problem {
        full,
        coarse,
        decimation,
        bounds,
        u0,
        uniform,
        parallel: opts.pso.parallel && search_len >= 500,
    })
}
