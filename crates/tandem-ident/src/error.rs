use thiserror::Error;

/// Why data could not be loaded or a model not identified.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum IdentError {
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
        /// Column name asked for.
        wanted: String,
        /// time, input or output.
        role: &'static str,
        /// Comma-separated header.
        found: String,
    },
    /// A value is not a finite number.
    #[error("{path}: line {line}, column '{column}': {value:?} is not a finite number")]
    BadValue {
        /// The path.
        path: String,
        /// 1-based line number.
        line: u64,
        /// Column name.
        column: String,
        /// The text found.
        value: String,
    },
    /// Time does not strictly increase.
    #[error("{path}: line {line}: time {time} does not increase (previous {previous}); samples must be in strictly increasing time")]
    TimeNotIncreasing {
        /// The path.
        path: String,
        /// 1-based line number.
        line: u64,
        /// The time on that line \[s\].
        time: f64,
        /// The time on the line before \[s\].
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
    /// The input never changes, so the plant is not identifiable.
    #[error("{what}: the input never changes (constant {value}); the plant is unidentifiable from this record, excite it with a step, steps or a PRBS")]
    ConstantInput {
        /// Source name.
        what: String,
        /// The constant input value \[V\].
        value: f64,
    },
    /// Bad search bounds or options.
    #[error("{name}: {reason}")]
    BadOption {
        /// Option name.
        name: &'static str,
        /// What is wrong and what is accepted.
        reason: String,
    },
    /// Synthetic-data parameter problem or plant error.
    #[error(transparent)]
    Plant(#[from] tandem_plant::PlantError),
}
