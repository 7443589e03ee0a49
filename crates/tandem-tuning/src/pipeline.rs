//! Several designs at once, as library calls: analyse a list of methods, pick the fastest design
//! without overshoot, write the responses as CSV. The CLI, a web server or a ROS 2 node call
//! these and only parse and print.

use std::io::Write;

use serde::Serialize;

use crate::analysis::{analyse, Analysis, AnalysisOptions, PlantContext};
use crate::robust::{worst_case, PlantBox};
use crate::{Method, TuningError};

/// A method that could not be applied to this plant, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Skipped {
    /// Method name.
    pub method: &'static str,
    /// The reason, as the library put it.
    pub reason: String,
}

/// The analysed designs and the methods that could not be applied.
#[derive(Debug, Clone)]
pub struct MethodsAnalysis {
    /// One analysis per applicable method, in the order given.
    pub analyses: Vec<Analysis>,
    /// Methods skipped, with their reason.
    pub skipped: Vec<Skipped>,
}

/// Analyse each method. A single method that fails is an error ([`TuningError::Method`]); in a
/// list, failures are skipped with their reason (e.g. lambda on an unstable plant) unless all
/// fail ([`TuningError::NoMethodApplies`]). With `uncertainty`, every design also gets its
/// worst case over the box (`report.robust`).
pub fn analyse_methods(
    ctx: &PlantContext,
    methods: &[Method],
    opts: &AnalysisOptions,
    uncertainty: Option<&PlantBox>,
) -> Result<MethodsAnalysis, TuningError> {
    let mut analyses = Vec::new();
    let mut skipped = Vec::new();
    for m in methods {
        let res = analyse(ctx, m, opts).and_then(|mut a| {
            if let Some(b) = uncertainty {
                let done = a
                    .report
                    .fastest
                    .as_ref()
                    .and_then(|f| f.box_verification.clone());
                a.report.robust = match done {
                    Some(r) => Some(r),
                    None => {
                        let g = tandem_pi::PiGains::new(a.report.kp, a.report.ki)?;
                        Some(worst_case(&g, b, opts.settling_band, 32)?)
                    }
                };
            }
            Ok(a)
        });
        match res {
            Ok(a) => analyses.push(a),
            Err(e) if methods.len() > 1 => skipped.push(Skipped {
                method: m.name(),
                reason: e.to_string(),
            }),
            Err(e) => {
                return Err(TuningError::Method {
                    method: m.name(),
                    source: Box::new(e),
                })
            }
        }
    }
    if analyses.is_empty() {
        return Err(TuningError::NoMethodApplies {
            reasons: no_method_reasons(&skipped),
        });
    }
    Ok(MethodsAnalysis { analyses, skipped })
}

/// The reasons of a failed list, said once when every method failed for the same one.
fn no_method_reasons(skipped: &[Skipped]) -> String {
    match skipped.first() {
        Some(first) if skipped.iter().all(|s| s.reason == first.reason) => {
            format!("{} (every method)", first.reason)
        }
        _ => skipped
            .iter()
            .map(|s| format!("{}: {}", s.method, s.reason))
            .collect::<Vec<_>>()
            .join("; "),
    }
}

/// The design that settles fastest among those with overshoot at most `tol_pct` percent.
#[must_use]
pub fn fastest_without_overshoot(analyses: &[Analysis], tol_pct: f64) -> Option<&Analysis> {
    let key = |x: &Analysis| {
        x.report
            .step
            .and_then(|s| s.settling_time_s)
            .unwrap_or(f64::INFINITY)
    };
    analyses
        .iter()
        .filter(|a| {
            a.report
                .step
                .is_some_and(|s| s.overshoot_pct <= tol_pct && s.settling_time_s.is_some())
        })
        .min_by(|a, b| key(a).total_cmp(&key(b)))
}

/// Write the recorded responses of several designs as CSV to `out`: columns
/// `t, r, y_<m>, u_<m>, …` for the reference step, then `yd_<m>, ud_<m>, …` for the unit load
/// disturbance. Unstable designs have no columns. `period` \[s\] keeps one row per period (the
/// nearest recorded samples); `None` keeps all. Rows stream to `out`.
pub fn responses_csv<W: Write>(
    analyses: &[Analysis],
    period: Option<f64>,
    out: W,
) -> Result<(), TuningError> {
    let stable: Vec<&Analysis> = analyses.iter().filter(|a| !a.servo.t.is_empty()).collect();
    let Some(first) = stable.first() else {
        return Err(TuningError::NothingToWrite);
    };
    let csv_err = |e: csv::Error| TuningError::Io(e.to_string());
    let mut w = csv::Writer::from_writer(out);
    let mut header = vec!["t".to_string(), "r".to_string()];
    for a in &stable {
        header.push(format!("y_{}", a.report.method));
        header.push(format!("u_{}", a.report.method));
    }
    for a in &stable {
        header.push(format!("yd_{}", a.report.method));
        header.push(format!("ud_{}", a.report.method));
    }
    w.write_record(&header).map_err(csv_err)?;
    let n = stable
        .iter()
        .map(|a| a.servo.t.len().min(a.regulator.t.len()))
        .min()
        .unwrap_or(0);
    let dt = if n > 1 {
        first.servo.t[1] - first.servo.t[0]
    } else {
        1.0
    };
    let stride = match period {
        Some(p) if p.is_finite() && p > 0.0 => ((p / dt).round() as usize).max(1),
        Some(p) => {
            return Err(TuningError::BadParameter {
                name: "csv period",
                value: p,
                accepted: "a finite number of seconds > 0",
            })
        }
        None => 1,
    };
    let f = |v: f64| format!("{v:.9e}");
    for i in (0..n).step_by(stride) {
        let mut rec = vec![f(first.servo.t[i]), f(first.servo.r[i])];
        for a in &stable {
            rec.push(f(a.servo.y[i]));
            rec.push(f(a.servo.u[i]));
        }
        for a in &stable {
            rec.push(f(a.regulator.y[i]));
            rec.push(f(a.regulator.u[i]));
        }
        w.write_record(&rec).map_err(csv_err)?;
    }
    w.flush().map_err(|e| TuningError::Io(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_plant::Fopdt;

    #[test]
    fn one_reason_said_once() {
        let s = |m| Skipped {
            method: m,
            reason: "same".into(),
        };
        assert_eq!(no_method_reasons(&[s("a"), s("b")]), "same (every method)");
    }

    #[test]
    fn csv_has_the_contract_columns_and_rows_per_period() {
        let p = Fopdt::seed_right();
        let ctx = PlantContext::new(&p);
        let opts = AnalysisOptions {
            duration: Some(1.0),
            dt: Some(1e-3),
            ..AnalysisOptions::default()
        };
        let m = analyse_methods(&ctx, &[Method::Sigma, Method::Haalman], &opts, None).unwrap();
        let mut buf = Vec::new();
        responses_csv(&m.analyses, Some(1e-2), &mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            "t,r,y_sigma,u_sigma,y_haalman,u_haalman,yd_sigma,ud_sigma,yd_haalman,ud_haalman"
        );
        // 1 s at 1 ms is 1001 samples; one row every 10: 101 rows.
        assert_eq!(lines.count(), 101);
        let best = fastest_without_overshoot(&m.analyses, 0.5).unwrap();
        assert_eq!(best.report.method, "sigma");
    }
}
