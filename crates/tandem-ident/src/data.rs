//! Measured records: time, input (voltage) and output (wheel speed), validated.
//!
//! CSV files are read as a stream with the `csv` crate, within caps that bound memory:
//! at most [`MAX_FILE_BYTES`] bytes, [`MAX_RECORD_BYTES`] per line and [`MAX_SAMPLES`] rows.
//! Anything beyond is refused with the cap named.

use std::io::Read;
use std::path::Path;

use crate::IdentError;

/// Fewest samples accepted: four parameters plus enough to judge the fit.
pub const MIN_SAMPLES: usize = 10;
/// Most data rows accepted (memory bound: about 24 bytes per row held, plus the estimator's
/// working buffers, see [`crate::identify`](mod@crate::identify)).
pub const MAX_SAMPLES: usize = 10_000_000;
/// Largest CSV file accepted \[bytes\] (1 GiB).
pub const MAX_FILE_BYTES: u64 = 1 << 30;
/// Longest record (line) accepted \[bytes\] (64 KiB).
pub const MAX_RECORD_BYTES: usize = 1 << 16;
/// Largest magnitude accepted for a value: squares and sums of squares of 1e7 such values
/// stay finite.
pub const MAX_ABS_VALUE: f64 = 1e100;
/// Most characters of user text quoted in an error message.
pub const MAX_QUOTED_CHARS: usize = 64;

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

impl Columns {
    /// The three names must differ: one column cannot be both time and input, say.
    pub fn check(&self) -> Result<(), IdentError> {
        let all = [
            (&self.time, "time"),
            (&self.input, "input"),
            (&self.output, "output"),
        ];
        for i in 0..3 {
            for j in i + 1..3 {
                if all[i].0 == all[j].0 {
                    return Err(IdentError::SameColumn {
                        name: quote(all[i].0),
                        role_a: all[i].1,
                        role_b: all[j].1,
                    });
                }
            }
        }
        Ok(())
    }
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
    /// Validate samples (finite, `|v| <=` [`MAX_ABS_VALUE`], time strictly increasing, at
    /// least [`MIN_SAMPLES`], an input that moves); `source` names them in errors.
    pub fn new(t: Vec<f64>, u: Vec<f64>, y: Vec<f64>, source: &str) -> Result<Self, IdentError> {
        if t.len() != u.len() || t.len() != y.len() {
            return Err(IdentError::LengthMismatch {
                what: source.to_string(),
                t: t.len(),
                u: u.len(),
                y: y.len(),
            });
        }
        let n = t.len();
        if n < MIN_SAMPLES {
            return Err(IdentError::TooFewSamples {
                what: source.to_string(),
                got: n,
                needed: MIN_SAMPLES,
            });
        }
        for (i, (&a, (&b, &c))) in t.iter().zip(u.iter().zip(&y)).enumerate() {
            for (name, v) in [("time", a), ("input", b), ("output", c)] {
                if !(v.is_finite() && v.abs() <= MAX_ABS_VALUE) {
                    return Err(IdentError::BadValue {
                        path: source.to_string(),
                        line: i as u64 + 1,
                        column: name.into(),
                        value: tandem_json::Num(v).to_string(),
                        max_abs: MAX_ABS_VALUE,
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
        let (ylo, yhi) = y
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if yhi - ylo <= 1e-12 * ylo.abs().max(yhi.abs()) {
            return Err(IdentError::ConstantOutput {
                what: source.to_string(),
                value: y[0],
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

    /// Load a CSV file with a header row, columns chosen by name. The file is read as a
    /// stream (never whole into memory) within the caps [`MAX_FILE_BYTES`],
    /// [`MAX_RECORD_BYTES`] and [`MAX_SAMPLES`], so devices and FIFOs cannot exhaust memory.
    pub fn from_csv(path: &Path, cols: &Columns) -> Result<Self, IdentError> {
        let p = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|e| IdentError::Io {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        Self::from_csv_reader(std::io::BufReader::with_capacity(1 << 16, file), &p, cols)
    }

    /// Parse CSV text (header row first); `source` names it in errors.
    pub fn from_csv_bytes(bytes: &[u8], source: &str, cols: &Columns) -> Result<Self, IdentError> {
        Self::from_csv_reader(bytes, source, cols)
    }

    /// Parse CSV from any reader, streaming, within the default caps; `source` names it in
    /// errors.
    pub fn from_csv_reader<R: Read>(
        reader: R,
        source: &str,
        cols: &Columns,
    ) -> Result<Self, IdentError> {
        Self::from_csv_reader_with(reader, source, cols, &ReadLimits::default())
    }

    /// [`Dataset::from_csv_reader`] with explicit caps.
    pub fn from_csv_reader_with<R: Read>(
        reader: R,
        source: &str,
        cols: &Columns,
        limits: &ReadLimits,
    ) -> Result<Self, IdentError> {
        cols.check()?;
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(CappedReader::new(reader, *limits));
        let mut rec = csv::ByteRecord::new();
        let read = |rdr: &mut csv::Reader<CappedReader<R>>,
                    rec: &mut csv::ByteRecord|
         -> Result<bool, IdentError> {
            rdr.read_byte_record(rec)
                .map_err(|e| csv_err(source, &e, rdr.get_ref()))
        };
        // Header: the first record that is not blank.
        let header: Vec<String> = loop {
            if !read(&mut rdr, &mut rec)? {
                return Err(IdentError::Empty {
                    path: source.into(),
                    what: "empty file",
                });
            }
            if rec.iter().any(|f| !f.is_empty()) {
                break rec
                    .iter()
                    .map(|f| String::from_utf8_lossy(f).into_owned())
                    .collect();
            }
        };
        for (i, a) in header.iter().enumerate() {
            if a.is_empty() {
                continue;
            }
            if let Some(j) = header[i + 1..].iter().position(|b| b == a) {
                return Err(IdentError::DuplicateHeader {
                    path: source.into(),
                    name: quote(a),
                    first: i + 1,
                    second: i + j + 2,
                });
            }
        }
        let find = |name: &str, role: &'static str| {
            header
                .iter()
                .position(|h| h == name)
                .ok_or_else(|| IdentError::MissingColumn {
                    path: source.into(),
                    wanted: quote(name),
                    role,
                    found: quote(&header.join(", ")),
                })
        };
        let idx = [
            find(&cols.time, "time")?,
            find(&cols.input, "input")?,
            find(&cols.output, "output")?,
        ];
        let names = [&cols.time, &cols.input, &cols.output];
        let (mut t, mut u, mut y) = (Vec::new(), Vec::new(), Vec::new());
        while read(&mut rdr, &mut rec)? {
            let line = rec.position().map_or(0, csv::Position::line);
            if rec.len() == 1 && rec.get(0).is_some_and(<[u8]>::is_empty) {
                continue; // blank line
            }
            if t.len() >= limits.max_rows {
                return Err(IdentError::TooManySamples {
                    path: source.into(),
                    max: limits.max_rows,
                });
            }
            let mut v = [0.0; 3];
            for k in 0..3 {
                let text = rec.get(idx[k]).unwrap_or(b"");
                v[k] = parse_value(text).ok_or_else(|| IdentError::BadValue {
                    path: source.into(),
                    line,
                    column: quote(names[k]),
                    value: quote(&String::from_utf8_lossy(text)),
                    max_abs: MAX_ABS_VALUE,
                })?;
            }
            if let Some(&prev) = t.last() {
                if v[0] <= prev {
                    return Err(IdentError::TimeNotIncreasing {
                        path: source.into(),
                        line,
                        time: v[0],
                        previous: prev,
                    });
                }
            }
            t.push(v[0]);
            u.push(v[1]);
            y.push(v[2]);
        }
        if t.is_empty() {
            return Err(IdentError::Empty {
                path: source.into(),
                what: "header only, no data rows",
            });
        }
        t.shrink_to_fit();
        u.shrink_to_fit();
        y.shrink_to_fit();
        Self::new(t, u, y, source)
    }
}

fn parse_value(text: &[u8]) -> Option<f64> {
    std::str::from_utf8(text)
        .ok()?
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && v.abs() <= MAX_ABS_VALUE)
}

/// Quote user text in a message: control characters escaped, at most [`MAX_QUOTED_CHARS`]
/// characters kept, the rest summarised.
#[must_use]
pub fn quote(s: &str) -> String {
    let mut out = String::new();
    for (kept, c) in s.chars().enumerate() {
        if kept == MAX_QUOTED_CHARS {
            out.push_str(&format!("... ({} bytes in all)", s.len()));
            return out;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// Caps on what a CSV read may consume (defaults: [`MAX_FILE_BYTES`], [`MAX_RECORD_BYTES`],
/// [`MAX_SAMPLES`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadLimits {
    /// Bytes in all.
    pub max_bytes: u64,
    /// Bytes in one record (line).
    pub max_record_bytes: usize,
    /// Data rows.
    pub max_rows: usize,
}

impl Default for ReadLimits {
    fn default() -> Self {
        Self {
            max_bytes: MAX_FILE_BYTES,
            max_record_bytes: MAX_RECORD_BYTES,
            max_rows: MAX_SAMPLES,
        }
    }
}

/// Why the capped reader stopped.
#[derive(Debug, Clone, Copy)]
enum Cap {
    File,
    Record(u64),
}

impl std::fmt::Display for Cap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cap::File => write!(f, "file size cap"),
            Cap::Record(line) => write!(f, "record size cap at line {line}"),
        }
    }
}

impl std::error::Error for Cap {}

/// A reader that fails once the whole input exceeds [`MAX_FILE_BYTES`] or one record (a line,
/// newlines inside quotes included) exceeds [`MAX_RECORD_BYTES`]: the CSV parser's buffers
/// stay bounded whatever the input.
struct CappedReader<R> {
    inner: R,
    limits: ReadLimits,
    total: u64,
    record: usize,
    line: u64,
    in_quote: bool,
    tripped: Option<Cap>,
}

impl<R> CappedReader<R> {
    fn new(inner: R, limits: ReadLimits) -> Self {
        Self {
            inner,
            limits,
            total: 0,
            record: 0,
            line: 1,
            in_quote: false,
            tripped: None,
        }
    }
}

impl<R: Read> Read for CappedReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if let Some(c) = self.tripped {
            return Err(std::io::Error::other(c));
        }
        let n = self.inner.read(buf)?;
        for &b in &buf[..n] {
            self.record += 1;
            match b {
                b'"' => self.in_quote = !self.in_quote,
                b'\n' => {
                    self.line += 1;
                    if !self.in_quote {
                        self.record = 0;
                    }
                }
                _ => {}
            }
            if self.record > self.limits.max_record_bytes {
                let c = Cap::Record(self.line);
                self.tripped = Some(c);
                return Err(std::io::Error::other(c));
            }
        }
        self.total += n as u64;
        if self.total > self.limits.max_bytes {
            self.tripped = Some(Cap::File);
            return Err(std::io::Error::other(Cap::File));
        }
        Ok(n)
    }
}

fn csv_err<R>(source: &str, e: &csv::Error, rdr: &CappedReader<R>) -> IdentError {
    match rdr.tripped {
        Some(Cap::File) => IdentError::FileTooLarge {
            path: source.into(),
            max_bytes: rdr.limits.max_bytes,
        },
        Some(Cap::Record(line)) => IdentError::LineTooLong {
            path: source.into(),
            line,
            max_bytes: rdr.limits.max_record_bytes,
        },
        None => IdentError::Csv {
            path: source.into(),
            line: e.position().map_or(0, csv::Position::line),
            reason: quote(&e.to_string()),
        },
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
                if i > 2 { 1 } else { 0 },
                i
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
        let bad = rows(20).replacen("0.05,1,5", "0.05,NaN,5", 1);
        let e = parse(&bad).unwrap_err();
        assert!(matches!(e, IdentError::BadValue { line: 7, .. }), "{e}");
        let back = rows(20).replacen("0.07,1,7", "0.01,1,7", 1);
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

    #[test]
    fn regression_issue7_duplicate_header_refused() {
        let text = rows(20).replacen("time,input,output", "time,output,input,output", 1);
        let text = text
            .lines()
            .map(|l| {
                if l.starts_with("time") {
                    l.to_string()
                } else {
                    format!("{l},9")
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let e = parse(&text).unwrap_err();
        assert!(
            matches!(&e, IdentError::DuplicateHeader { name, first: 2, second: 4, .. } if name == "output"),
            "{e}"
        );
    }

    #[test]
    fn regression_issue8_same_column_twice_refused() {
        let cols = Columns {
            input: "output".into(),
            ..Columns::default()
        };
        let e = Dataset::from_csv_bytes(rows(20).as_bytes(), "x", &cols).unwrap_err();
        assert!(
            matches!(
                e,
                IdentError::SameColumn {
                    role_a: "input",
                    role_b: "output",
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn regression_issue8_constant_output_refused() {
        let text: String = rows(20)
            .lines()
            .enumerate()
            .map(|(i, l)| {
                if i == 0 {
                    format!("{l}\n")
                } else {
                    let mut p: Vec<&str> = l.split(',').collect();
                    p[2] = "3.5";
                    format!("{}\n", p.join(","))
                }
            })
            .collect();
        let e = parse(&text).unwrap_err();
        assert!(matches!(e, IdentError::ConstantOutput { .. }), "{e}");
    }

    #[test]
    fn regression_issue8_huge_outlier_refused() {
        let text = rows(20).replacen("0.07,1,7", "0.07,1,1e308", 1);
        let e = parse(&text).unwrap_err();
        assert!(matches!(e, IdentError::BadValue { line: 9, .. }), "{e}");
        assert!(e.to_string().contains("1e100"), "{e}");
    }

    #[test]
    fn regression_issue7_dev_zero_is_capped() {
        // An endless stream of NUL bytes (what /dev/zero gives): refused at the record cap,
        // having buffered at most a record, not the stream.
        let e =
            Dataset::from_csv_reader(std::io::repeat(0), "zero", &Columns::default()).unwrap_err();
        assert!(
            matches!(
                e,
                IdentError::LineTooLong {
                    line: 1,
                    max_bytes: MAX_RECORD_BYTES,
                    ..
                }
            ),
            "{e}"
        );
        // An endless stream of short lines is refused at the file cap (small caps here to keep
        // the test fast; the defaults are the same code path).
        let limits = ReadLimits {
            max_bytes: 1 << 20,
            ..ReadLimits::default()
        };
        let head = b"time,input,output\n"
            .as_slice()
            .chain(std::io::repeat(b'\n'));
        let e =
            Dataset::from_csv_reader_with(head, "nl", &Columns::default(), &limits).unwrap_err();
        assert!(
            matches!(
                e,
                IdentError::FileTooLarge {
                    max_bytes: 1048576,
                    ..
                }
            ),
            "{e}"
        );
        // Endless data rows are refused at the row cap.
        let limits = ReadLimits {
            max_rows: 1000,
            ..ReadLimits::default()
        };
        let mut i = 0u64;
        let gen = std::iter::from_fn(|| {
            i += 1;
            Some(format!("{i},{},{i}\n", i % 2))
        })
        .flat_map(String::into_bytes);
        let endless = IterReader(gen);
        let head = b"time,input,output\n".as_slice().chain(endless);
        let e =
            Dataset::from_csv_reader_with(head, "rows", &Columns::default(), &limits).unwrap_err();
        assert!(
            matches!(e, IdentError::TooManySamples { max: 1000, .. }),
            "{e}"
        );
    }

    #[test]
    fn regression_issue7_long_line_error_is_short() {
        // A 1 MB one-line file: the message names the cap and quotes nothing of the line.
        let line = "x".repeat(1_000_000);
        let e = parse(&line).unwrap_err();
        assert!(e.to_string().len() < 200, "{}", e.to_string().len());
        // A long header within the record cap is quoted truncated.
        let header = format!("{},b\n0,1\n", "h".repeat(60_000));
        let e = parse(&header).unwrap_err();
        assert!(matches!(e, IdentError::MissingColumn { .. }));
        assert!(e.to_string().len() < 400, "{}", e.to_string().len());
        // A quoted field spanning lines cannot grow past the record cap either.
        let open = format!("\"{}", "a\n".repeat(40_000));
        let e = parse(&open).unwrap_err();
        assert!(matches!(e, IdentError::LineTooLong { .. }), "{e}");
    }

    struct IterReader<I>(I);
    impl<I: Iterator<Item = u8>> Read for IterReader<I> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let mut n = 0;
            for slot in buf.iter_mut() {
                match self.0.next() {
                    Some(b) => *slot = b,
                    None => break,
                }
                n += 1;
            }
            Ok(n)
        }
    }

    #[test]
    fn quote_truncates_and_escapes() {
        assert_eq!(quote("ab\u{1}"), "ab\\u{1}");
        let q = quote(&"z".repeat(1000));
        assert!(q.starts_with(&"z".repeat(MAX_QUOTED_CHARS)) && q.ends_with("(1000 bytes in all)"));
    }
}
