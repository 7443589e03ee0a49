use thiserror::Error;

/// Why data could not be loaded, options not accepted or a model not identified.
///
/// Variants carry data, not command-line flag names: a front end (the CLI, a server) maps
/// the fields it exposes onto its own names. Quoted user text is truncated
/// ([`crate::data::MAX_QUOTED_CHARS`]) so a hostile file cannot produce a huge message.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum IdentError {
    /// A series of an experiment's bag could not be read (the reader's one-line reason).
    #[error("{why}")]
    Series {
        /// Why.
        why: String,
    },
    /// An experiment record (`experiment.json`) that does not hold together.
    #[error("experiment record: {why}")]
    Experiment {
        /// What is wrong.
        why: String,
    },
    /// The file could not be read.
    #[error("cannot read {path}: {reason}")]
    Io {
        /// The path.
        path: String,
        /// The OS error.
        reason: String,
    },
    /// The CSV is malformed.
    #[error("{path}: invalid CSV at line {line}: {reason}")]
    Csv {
        /// The path.
        path: String,
        /// 1-based line number.
        line: u64,
        /// What is wrong.
        reason: String,
    },
    /// The file is larger than the accepted size.
    #[error("{path}: larger than {max_bytes} bytes, the accepted maximum for a record")]
    FileTooLarge {
        /// The path.
        path: String,
        /// Cap \[bytes\].
        max_bytes: u64,
    },
    /// A line is longer than the accepted length (e.g. a binary file or `/dev/zero`).
    #[error("{path}: line {line} is longer than {max_bytes} bytes, the accepted maximum (is this a CSV text file?)")]
    LineTooLong {
        /// The path.
        path: String,
        /// 1-based line number.
        line: u64,
        /// Cap \[bytes\].
        max_bytes: usize,
    },
    /// More data rows than accepted.
    #[error("{path}: more than {max} data rows, the accepted maximum (memory bound)")]
    TooManySamples {
        /// The path.
        path: String,
        /// Cap on rows.
        max: usize,
    },
    /// The file has no header or no data rows.
    #[error("{path}: {what}")]
    Empty {
        /// The path.
        path: String,
        /// "empty file" or "header only, no data rows".
        what: &'static str,
    },
    /// A named column is missing.
    #[error("{path}: no column '{wanted}' (for {role}); columns found: {found}")]
    MissingColumn {
        /// The path.
        path: String,
        /// Column name asked for (truncated).
        wanted: String,
        /// time, input or output.
        role: &'static str,
        /// Comma-separated header (truncated).
        found: String,
    },
    /// Two header cells have the same name, so a column chosen by name is ambiguous.
    #[error("{path}: the header names column '{name}' twice (columns {first} and {second}); column names must be unique")]
    DuplicateHeader {
        /// The path.
        path: String,
        /// The repeated name (truncated).
        name: String,
        /// 1-based position of the first occurrence.
        first: usize,
        /// 1-based position of the second occurrence.
        second: usize,
    },
    /// The same column was chosen for two roles.
    #[error("column '{name}' is chosen both as {role_a} and as {role_b}; the time, input and output columns must differ")]
    SameColumn {
        /// The column name (truncated).
        name: String,
        /// First role.
        role_a: &'static str,
        /// Second role.
        role_b: &'static str,
    },
    /// A value is not a finite number, or too large in magnitude.
    #[error("{path}: line {line}, column '{column}': '{value}' is not a finite number with |value| <= {max_abs:e}")]
    BadValue {
        /// The path.
        path: String,
        /// 1-based line number.
        line: u64,
        /// Column name (truncated).
        column: String,
        /// The text found (truncated).
        value: String,
        /// Largest accepted magnitude ([`crate::data::MAX_ABS_VALUE`]).
        max_abs: f64,
    },
    /// Time does not strictly increase.
    #[error(
        "{path}: line {line}: time {} does not increase (previous {}); samples must be in strictly increasing time",
        tandem_json::Num(*.time),
        tandem_json::Num(*.previous)
    )]
    TimeNotIncreasing {
        /// The path.
        path: String,
        /// 1-based line number.
        line: u64,
        /// The time on that line.
        time: f64,
        /// The time on the line before.
        previous: f64,
    },
    /// Too few samples.
    #[error(
        "{what}: {got} samples, at least {needed} are needed to identify k, h, T and the offset"
    )]
    TooFewSamples {
        /// Source name.
        what: String,
        /// Samples given.
        got: usize,
        /// Samples needed.
        needed: usize,
    },
    /// Columns of different lengths were given.
    #[error("{what}: time, input and output have different lengths ({t}, {u}, {y})")]
    LengthMismatch {
        /// Source name.
        what: String,
        /// Time samples.
        t: usize,
        /// Input samples.
        u: usize,
        /// Output samples.
        y: usize,
    },
    /// The input never changes, so the plant is not identifiable.
    #[error(
        "{what}: the input never changes (constant {}); the plant is unidentifiable from this record, excite it with a step, steps or a PRBS",
        tandem_json::Num(*.value)
    )]
    ConstantInput {
        /// Source name.
        what: String,
        /// The constant input value.
        value: f64,
    },
    /// The output never changes: there is no response to identify.
    #[error(
        "{what}: the output never changes (constant {}); there is no response to identify",
        tandem_json::Num(*.value)
    )]
    ConstantOutput {
        /// Source name.
        what: String,
        /// The constant output value.
        value: f64,
    },
    /// The best model's response is indistinguishable from zero.
    #[error("{what}: the output does not respond to the input (best gain k = {k:e}, model response {response:e} against output variation {variation:e}); nothing to identify")]
    NoResponse {
        /// Source name.
        what: String,
        /// Best gain found.
        k: f64,
        /// Range of the model's response `|k| (max x − min x)`.
        response: f64,
        /// Range of the output.
        variation: f64,
    },
    /// The best model explains almost nothing of the output.
    #[error("{what}: the best model explains almost none of the output (fit {fit_percent:.3} % < {min_percent} %); the output does not respond measurably to the input")]
    NoFit {
        /// Source name.
        what: String,
        /// Fit of the best model \[%\].
        fit_percent: f64,
        /// Smallest fit accepted as a result \[%\].
        min_percent: f64,
    },
    /// The fit produced a non-finite number (overflow in the data's scale).
    #[error("{what}: the fit is not finite ({quantity} = {value}); rescale the data")]
    NonFiniteFit {
        /// Source name.
        what: String,
        /// Which quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
    /// Swarm size outside the accepted range.
    #[error("swarm of {swarm} particles: at least 2 particles and at most {max} are accepted")]
    SwarmSize {
        /// Particles asked for.
        swarm: usize,
        /// Largest accepted.
        max: usize,
    },
    /// Iteration count outside the accepted range.
    #[error("{iterations} swarm iterations: at least 1 iteration and at most {max} are accepted")]
    Iterations {
        /// Iterations asked for.
        iterations: usize,
        /// Largest accepted.
        max: usize,
    },
    /// The swarm's total work exceeds the bound.
    #[error("swarm work {work:e} sample-evaluations (particles x (iterations + 1) x {samples} samples) exceeds the accepted {max:e}; use fewer particles or iterations")]
    SwarmWork {
        /// particles × (iterations + 1) × samples searched.
        work: f64,
        /// Samples of the (decimated) search record.
        samples: usize,
        /// Cap.
        max: f64,
    },
    /// A search-bound specification is wrong.
    #[error(transparent)]
    Bounds(#[from] BoundsError),
    /// A synthetic-record parameter is out of range.
    #[error("{field} = {}: {accepted}", tandem_json::Num(*.value))]
    SynthParam {
        /// Field of [`crate::synth::SynthSpec`] (`duration`, `sample_period`, `prbs_period`, ...).
        field: &'static str,
        /// The value given.
        value: f64,
        /// What is accepted.
        accepted: &'static str,
    },
    /// Unknown excitation signal name.
    #[error("unknown signal '{name}' (accepted step, steps, prbs)")]
    UnknownSignal {
        /// The name given (truncated).
        name: String,
    },
    /// An identification without what an uncertainty spec needs.
    #[error("the identification has no {what}: {why}")]
    NoUncertainty {
        /// `95 % intervals (ci95)` or `covariance (covariance)`.
        what: &'static str,
        /// Why, and what to use instead.
        why: &'static str,
    },
    /// The identification was stopped from outside (its caller's stop flag) during `stage`.
    #[error("the identification was cancelled during its {stage}")]
    Cancelled {
        /// The stage under way when it stopped.
        stage: &'static str,
    },
    /// Plant error.
    #[error(transparent)]
    Plant(#[from] tandem_plant::PlantError),
}

/// What is wrong with a `k=LO:HI,h=LO:HI,T=LO:HI` bounds specification.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum BoundsError {
    /// A part is not `NAME=LO:HI`.
    #[error("'{part}' is not NAME=LO:HI (NAME one of k, h, T)")]
    Syntax {
        /// The part (truncated).
        part: String,
    },
    /// A number could not be parsed or is not finite.
    #[error("'{part}': '{text}' is not a finite number")]
    NotANumber {
        /// The part (truncated).
        part: String,
        /// The text (truncated).
        text: String,
    },
    /// `LO >= HI`.
    #[error("'{part}': LO must be < HI")]
    Order {
        /// The part (truncated).
        part: String,
    },
    /// Negative dead time.
    #[error("'{part}': a dead time cannot be negative (h >= 0 s)")]
    NegativeDelay {
        /// The part (truncated).
        part: String,
    },
    /// Non-positive time constant.
    #[error("'{part}': identification needs a stable plant, T > 0 s")]
    NonPositiveT {
        /// The part (truncated).
        part: String,
    },
    /// Unknown parameter name.
    #[error("unknown parameter '{name}' (accepted k, h, T)")]
    Unknown {
        /// The name (truncated).
        name: String,
    },
    /// The same parameter bounded twice.
    #[error("parameter '{name}' is bounded twice; give each of k, h, T at most once")]
    Repeated {
        /// `k`, `h` or `T`.
        name: &'static str,
    },
}
