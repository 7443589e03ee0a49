//! Where a run's samples go: `timeseries.csv` as a stream, and a bounded, decimated copy for
//! plots and previews.
//!
//! `timeseries.csv` has one layout per kind of law (contracts):
//! * the pair: [`FORMATION_COLUMNS`] (`t, xc, yc, distance, bearing, xc_d, …, e_bearing`),
//!   then per robot [`ROBOT_COLUMNS`] suffixed `_1`, `_2`;
//! * the N-robot laws: `t, xc, yc, xc_d, yc_d` (the centroid and its desired value), then per
//!   robot `i = 1..N`: `x_i, y_i, phi_i, v_i, w_i, x_i_d, y_i_d`, its actuator columns
//!   ([`actuator_columns`]) and `saturated_i`.

use std::io::Write;

use serde::{Deserialize, Serialize};
use tandem_robot::engine::{OwnedSample, RobotSample, Sample, SampleSink};
use tandem_robot::kinds::Kind;
use tandem_robot::{FormationConfig, Law, RobotError};

/// Per-robot columns of a pair's `timeseries.csv`, suffixed `_1`, `_2` (a contract).
pub const ROBOT_COLUMNS: [&str; 12] = [
    "x",
    "y",
    "phi",
    "v",
    "w",
    "wr_ref",
    "wl_ref",
    "wr",
    "wl",
    "ur",
    "ul",
    "saturated",
];

/// Formation columns of a pair's `timeseries.csv` (a contract).
pub const FORMATION_COLUMNS: [&str; 13] = [
    "t",
    "xc",
    "yc",
    "distance",
    "bearing",
    "xc_d",
    "yc_d",
    "distance_d",
    "bearing_d",
    "e_xc",
    "e_yc",
    "e_distance",
    "e_bearing",
];

/// The columns of a pair's `timeseries.csv` for `robots` robots.
#[must_use]
pub fn timeseries_header(robots: usize) -> Vec<String> {
    let mut h: Vec<String> = FORMATION_COLUMNS.iter().map(|s| (*s).to_string()).collect();
    for i in 1..=robots {
        h.extend(ROBOT_COLUMNS.iter().map(|c| format!("{c}_{i}")));
    }
    h
}

/// The actuator columns of a robot kind, after `x, y, phi, v, w, x_d, y_d`: wheel speed
/// references, speeds and voltages of a differential robot; drive speed, steering angle
/// and voltages of a steered one.
#[must_use]
pub fn actuator_columns(kind: Kind) -> [&'static str; 6] {
    match kind {
        Kind::Differential => ["wr_ref", "wl_ref", "wr", "wl", "ur", "ul"],
        Kind::Ackermann | Kind::Tricycle => ["wd_ref", "delta_ref", "wd", "delta", "ud", "us"],
    }
}

/// The columns of an N-robot law's `timeseries.csv` (see the module docs).
#[must_use]
pub fn fleet_header(cfg: &FormationConfig) -> Vec<String> {
    let mut h: Vec<String> = ["t", "xc", "yc", "xc_d", "yc_d"]
        .iter()
        .map(|s| (*s).to_string())
        .collect();
    for (i, v) in cfg.robots.iter().enumerate() {
        let i = i + 1;
        for c in ["x", "y", "phi", "v", "w"] {
            h.push(format!("{c}_{i}"));
        }
        h.push(format!("x_{i}_d"));
        h.push(format!("y_{i}_d"));
        for c in actuator_columns(v.kind()) {
            h.push(format!("{c}_{i}"));
        }
        h.push(format!("saturated_{i}"));
    }
    h
}

/// One robot's part of a pair row, in [`ROBOT_COLUMNS`] order.
#[derive(Serialize, Deserialize)]
struct PairRobotRow {
    x: f64,
    y: f64,
    phi: f64,
    v: f64,
    w: f64,
    wr_ref: f64,
    wl_ref: f64,
    wr: f64,
    wl: f64,
    ur: f64,
    ul: f64,
    saturated: u8,
}

impl From<&RobotSample> for PairRobotRow {
    fn from(r: &RobotSample) -> Self {
        Self {
            x: r.x,
            y: r.y,
            phi: r.phi,
            v: r.v,
            w: r.w,
            wr_ref: r.refs[0],
            wl_ref: r.refs[1],
            wr: r.outputs[0],
            wl: r.outputs[1],
            ur: r.inputs[0],
            ul: r.inputs[1],
            saturated: u8::from(r.saturated),
        }
    }
}

/// A pair row of `timeseries.csv`, in [`timeseries_header`] order.
#[derive(Serialize, Deserialize)]
struct PairRow {
    formation: [f64; 13],
    robots: [PairRobotRow; 2],
}

/// One robot's part of an N-robot row.
#[derive(Serialize, Deserialize)]
struct FleetRobotRow {
    x: f64,
    y: f64,
    phi: f64,
    v: f64,
    w: f64,
    x_d: f64,
    y_d: f64,
    refs: [f64; 2],
    outputs: [f64; 2],
    inputs: [f64; 2],
    saturated: u8,
}

/// Writes each sample as a CSV row through `csv::Writer::serialize`, header first, in the
/// layout of the configuration's law.
#[derive(Debug)]
pub struct CsvSink<W: Write> {
    w: csv::Writer<W>,
    header: Option<Vec<String>>,
}

impl<W: Write> CsvSink<W> {
    /// A sink for `cfg`'s layout writing to `out` (wrap a file in a `BufWriter`).
    pub fn new(out: W, cfg: &FormationConfig) -> Self {
        let header = match cfg.law {
            Law::Pair { .. } => timeseries_header(cfg.robots.len()),
            _ => fleet_header(cfg),
        };
        Self {
            w: csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(out),
            header: Some(header),
        }
    }

    /// Flush and return the writer.
    pub fn finish(self) -> Result<W, RobotError> {
        self.w
            .into_inner()
            .map_err(|e| RobotError::Sink(e.error().to_string()))
    }
}

impl<W: Write> SampleSink for CsvSink<W> {
    fn record(&mut self, s: &Sample<'_>) -> Result<(), RobotError> {
        let sink = |e: csv::Error| RobotError::Sink(e.to_string());
        if let Some(h) = self.header.take() {
            self.w.write_record(h).map_err(sink)?;
        }
        match (&s.pair, s.robots) {
            (Some(p), [r1, r2]) => {
                let (a, d, e) = (&p.actual, &p.desired, &p.error);
                self.w
                    .serialize(PairRow {
                        formation: [
                            s.t, a.xc, a.yc, a.distance, a.bearing, d.xc, d.yc, d.distance,
                            d.bearing, e[0], e[1], e[2], e[3],
                        ],
                        robots: [r1.into(), r2.into()],
                    })
                    .map_err(sink)
            }
            _ => {
                let head = [
                    s.t,
                    s.centroid[0],
                    s.centroid[1],
                    s.centroid_d[0],
                    s.centroid_d[1],
                ];
                let robots: Vec<FleetRobotRow> = s
                    .robots
                    .iter()
                    .map(|r| FleetRobotRow {
                        x: r.x,
                        y: r.y,
                        phi: r.phi,
                        v: r.v,
                        w: r.w,
                        x_d: r.x_d,
                        y_d: r.y_d,
                        refs: r.refs,
                        outputs: r.outputs,
                        inputs: r.inputs,
                        saturated: u8::from(r.saturated),
                    })
                    .collect();
                self.w.serialize((head, robots)).map_err(sink)
            }
        }
    }
}

/// At most `capacity` evenly spaced items of a stream of any length, plus the last one:
/// when full it drops every other item and doubles its stride. Memory: `capacity + 1` items.
#[derive(Debug, Clone)]
pub struct Thinned<T> {
    capacity: usize,
    stride: usize,
    seen: usize,
    kept: Vec<T>,
    last: Option<T>,
}

impl<T> Thinned<T> {
    /// A buffer of at most `capacity` (at least 2) items.
    #[must_use]
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(2);
        Self {
            capacity,
            stride: 1,
            seen: 0,
            kept: Vec::with_capacity(capacity),
            last: None,
        }
    }

    /// Offer the next item; `make` is called only when it is kept.
    pub fn push(&mut self, make: impl Fn() -> T) {
        let mut pushed = false;
        if self.seen.is_multiple_of(self.stride) {
            if self.kept.len() == self.capacity {
                let mut i = 0;
                self.kept.retain(|_| {
                    i += 1;
                    (i - 1) % 2 == 0
                });
                self.stride *= 2;
            }
            if self.seen.is_multiple_of(self.stride) {
                self.kept.push(make());
                pushed = true;
            }
        }
        // The newest item is held apart when not kept, so the stream's end is always shown.
        self.last = if pushed { None } else { Some(make()) };
        self.seen += 1;
    }

    /// The kept items in order, ending with the stream's last.
    #[must_use]
    pub fn into_items(mut self) -> Vec<T> {
        self.kept.extend(self.last);
        self.kept
    }
}

/// Keeps at most `capacity` evenly spaced samples of a run of any length, plus the last one
/// (a [`Thinned`] of samples). Memory: `capacity + 1` samples (about 100 bytes a robot).
#[derive(Debug, Clone)]
pub struct Decimated(Thinned<OwnedSample>);

impl Decimated {
    /// A buffer of at most `capacity` (at least 2) samples.
    #[must_use]
    pub fn new(capacity: usize) -> Self {
        Self(Thinned::new(capacity))
    }

    /// The kept samples in time order, ending with the run's last sample.
    #[must_use]
    pub fn into_samples(self) -> Vec<OwnedSample> {
        self.0.into_items()
    }
}

impl SampleSink for Decimated {
    fn record(&mut self, s: &Sample<'_>) -> Result<(), RobotError> {
        self.0.push(|| s.to_owned());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_robot::controller::PairState;
    use tandem_robot::FormationState;

    fn sample(t: f64) -> OwnedSample {
        let z = FormationState {
            xc: t,
            yc: 0.0,
            distance: 0.5,
            bearing: 1e-20,
        };
        OwnedSample {
            t,
            centroid: [t, 0.0],
            centroid_d: [t, 0.0],
            robots: vec![
                RobotSample {
                    saturated: true,
                    ..RobotSample::default()
                };
                2
            ],
            pair: Some(PairState {
                desired: z,
                actual: z,
                error: [0.0; 4],
            }),
        }
    }

    fn pair_cfg() -> FormationConfig {
        tandem_scenario::Scenario::builtin()
            .unwrap()
            .validate()
            .unwrap()
            .config()
            .clone()
    }

    #[test]
    fn csv_rows_match_the_header_and_parse_back() {
        let mut sink = CsvSink::new(Vec::new(), &pair_cfg());
        for i in 0..3 {
            sink.record(&sample(f64::from(i) * 0.01).as_sample())
                .unwrap();
        }
        let text = String::from_utf8(sink.finish().unwrap()).unwrap();
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(header, timeseries_header(2));
        assert_eq!(header.len(), 13 + 24);
        let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 3);
        assert!(rows.iter().all(|row| row.len() == header.len()));
        let col = |name: &str| header.iter().position(|h| h == name).unwrap();
        assert_eq!(rows[2][col("t")].parse::<f64>().unwrap(), 0.02);
        assert_eq!(&rows[0][col("saturated_2")], "1");
        assert_eq!(rows[0][col("bearing")].parse::<f64>().unwrap(), 1e-20);
    }

    #[test]
    fn decimation_is_bounded_even_and_keeps_the_ends() {
        let mut d = Decimated::new(100);
        for i in 0..100_001 {
            d.record(&sample(f64::from(i)).as_sample()).unwrap();
        }
        let kept = d.into_samples();
        assert!(kept.len() <= 101, "{}", kept.len());
        assert!(kept.len() > 50, "{}", kept.len());
        assert_eq!(kept[0].t, 0.0);
        assert_eq!(kept.last().unwrap().t, 100_000.0);
        // Evenly spaced (one stride) apart from the appended last sample.
        let dt = kept[1].t - kept[0].t;
        for w in kept[..kept.len() - 1].windows(2) {
            assert_eq!(w[1].t - w[0].t, dt);
        }
        // A short run is kept whole.
        let mut d = Decimated::new(100);
        for i in 0..10 {
            d.record(&sample(f64::from(i)).as_sample()).unwrap();
        }
        assert_eq!(d.into_samples().len(), 10);
    }
}
