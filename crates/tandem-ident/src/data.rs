//! Measured records: time, input (voltage) and output (wheel speed), validated.

use std::path::Path;

use crate::IdentError;

/// Fewest samples accepted: four parameters plus enough to judge the fit.
pub const MIN_SAMPLES: usize = 10;

/// Which CSV columns hold time, input and output (by header name).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Columns {
    /// Time column \[s\] (default `time`).
    pub time: String,
    /// Input column \[V\] (default `input`).
    pub input: String,
    /// Output column \[rad/s\] (default `output`).
    pub output: String,
}

impl Default for Columns {
    fn default() -> Self {
        Self {
            time: "time".into(),
            input: "input".into(),
            output: "output".into(),
        }
    }
}

/// A validated record: finite values, strictly increasing time, an input that moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    t: Vec<f64>,
    u: Vec<f64>,
    y: Vec<f64>,
    source: String,
}

impl Dataset {
    /// Validate samples; `source` names them in errors.
    pub fn new(t: Vec<f64>, u: Vec<f64>, y: Vec<f64>, source: &str) -> Result<Self, IdentError> {
        let n = t.len().min(u.len()).min(y.len());
        if n < MIN_SAMPLES || t.len() != u.len() || t.len() != y.len() {
            return Err(IdentError::TooFewSamples {
                what: source.to_string(),
                got: n,
                needed: MIN_SAMPLES,
            });
        }
        for (i, (&a, (&b, &c))) in t.iter().zip(u.iter().zip(&y)).enumerate() {
            for (name, v) in [("time", a), ("input", b), ("output", c)] {
                if !v.is_finite() {
                    return Err(IdentError::BadValue {
                        path: source.to_string(),
                        line: i as u64 + 1,
                        column: name.into(),
                        value: v.to_string(),
                    });
                }
            }
            if i > 0 && a <= t[i - 1] {
                return Err(IdentError::TimeNotIncreasing {
                    path: source.to_string(),
                    line: i as u64 + 1,
                    time: a,
                    previous: t[i - 1],
                });
            }
        }
        let u0 = u[0];
        let scale = u
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(f64::MIN_POSITIVE);
        if u.iter().all(|v| (v - u0).abs() <= 1e-12 * scale) {
            return Err(IdentError::ConstantInput {
                what: source.to_string(),
                value: u0,
            });
        }
        Ok(Self {
            t,
            u,
            y,
            source: source.to_string(),
        })
    }

    /// Sample times \[s\].
    #[must_use]
    pub fn t(&self) -> &[f64] {
        &self.t
    }
    /// Input samples \[V\], held constant until the next sample (zero-order hold).
    #[must_use]
    pub fn u(&self) -> &[f64] {
        &self.u
    }
    /// Output samples \[rad/s\].
    #[must_use]
    pub fn y(&self) -> &[f64] {
        &self.y
    }
    /// Where the data came from.
    #[must_use]
    pub fn source(&self) -> &str {
        &self.source
    }
    /// Number of samples.
    #[must_use]
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Always false for a validated dataset (kept for API symmetry).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// Duration `t_last − t_first` \[s\].
    #[must_use]
    pub fn span(&self) -> f64 {
        self.t[self.t.len() - 1] - self.t[0]
    }
    /// Smallest sample interval \[s\].
    #[must_use]
    pub fn min_interval(&self) -> f64 {
        self.t
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min)
    }

    /// Load a CSV file with a header row, columns chosen by name.
    pub fn from_csv(path: &Path, cols: &Columns) -> Result<Self, IdentError> {
        let p = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| IdentError::Io {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        Self::from_csv_bytes(&bytes, &p, cols)
    }

    /// Parse CSV text (header row first); `source` names it in errors.
    pub fn from_csv_bytes(bytes: &[u8], source: &str, cols: &Columns) -> Result<Self, IdentError> {
        if bytes.iter().all(|b| b.is_ascii_whitespace()) {
            return Err(IdentError::Empty {
                path: source.into(),
                what: "empty file",
            });
        }
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(bytes);
        let header = rdr
            .headers()
            .map_err(|e| csv_err(source, &e))?
            .iter()
            .map(str::to_string)
            .collect::<Vec<_>>();
        let find = |name: &str, role: &'static str| {
            header
                .iter()
                .position(|h| h == name)
                .ok_or_else(|| IdentError::MissingColumn {
                    path: source.into(),
                    wanted: name.into(),
                    role,
                    found: header.join(", "),
                })
        };
        let (it, iu, iy) = (
            find(&cols.time, "time")?,
            find(&cols.input, "input")?,
            find(&cols.output, "output")?,
        );
        let (mut t, mut u, mut y) = (Vec::new(), Vec::new(), Vec::new());
        let mut line_of = Vec::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| csv_err(source, &e))?;
            let line = rec.position().map_or(0, |p| p.line());
            let get = |i: usize, name: &str| -> Result<f64, IdentError> {
                let text = rec.get(i).unwrap_or("");
                text.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| IdentError::BadValue {
                        path: source.into(),
                        line,
                        column: name.into(),
                        value: text.into(),
                    })
            };
            t.push(get(it, &cols.time)?);
            u.push(get(iu, &cols.input)?);
            y.push(get(iy, &cols.output)?);
            line_of.push(line);
        }
        if t.is_empty() {
            return Err(IdentError::Empty {
                path: source.into(),
                what: "header only, no data rows",
            });
        }
        for i in 1..t.len() {
            if t[i] <= t[i - 1] {
                return Err(IdentError::TimeNotIncreasing {
                    path: source.into(),
                    line: line_of[i],
                    time: t[i],
                    previous: t[i - 1],
                });
            }
        }
        Self::new(t, u, y, source)
    }
}

fn csv_err(source: &str, e: &csv::Error) -> IdentError {
    IdentError::Csv {
        path: source.into(),
        line: e.position().map_or(0, |p| p.line()),
        reason: e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Dataset, IdentError> {
        Dataset::from_csv_bytes(text.as_bytes(), "x.csv", &Columns::default())
    }

    fn rows(n: usize) -> String {
        let mut s = String::from("time,input,output\n");
        for i in 0..n {
            s.push_str(&format!(
                "{},{},{}\n",
                i as f64 / 100.0,
                if i > 2 { 1.0 } else { 0.0 },
                0.0
            ));
        }
        s
    }

    #[test]
    fn loads_and_rejects_precisely() {
        assert_eq!(parse(&rows(20)).unwrap().len(), 20);
        assert!(matches!(
            parse(""),
            Err(IdentError::Empty {
                what: "empty file",
                ..
            })
        ));
        assert!(matches!(
            parse("time,input,output\n"),
            Err(IdentError::Empty {
                what: "header only, no data rows",
                ..
            })
        ));
        let e = parse("t,u,y\n0,0,0\n").unwrap_err();
        assert!(e.to_string().contains("columns found: t, u, y"), "{e}");
        let mut bad = rows(20);
        bad = bad.replacen("0.05,1,0", "0.05,NaN,0", 1);
        let e = parse(&bad).unwrap_err();
        assert!(matches!(e, IdentError::BadValue { line: 7, .. }), "{e}");
        let mut back = rows(20);
        back = back.replacen("0.07,1,0", "0.01,1,0", 1);
        assert!(matches!(
            parse(&back).unwrap_err(),
            IdentError::TimeNotIncreasing { line: 9, .. }
        ));
        assert!(matches!(
            parse(&rows(5)).unwrap_err(),
            IdentError::TooFewSamples { got: 5, .. }
        ));
        let flat = rows(20).replace(",1,", ",0,");
        assert!(matches!(
            parse(&flat).unwrap_err(),
            IdentError::ConstantInput { .. }
        ));
        let missing =
            Dataset::from_csv(Path::new("/nonexistent/x.csv"), &Columns::default()).unwrap_err();
        assert!(matches!(missing, IdentError::Io { .. }));
    }
}
