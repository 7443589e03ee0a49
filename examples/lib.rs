//! tandem's examples: run them with `cargo run -p tandem-examples --example NAME`
//! (`identify_and_tune`, `analyse_gains`, `formation_in_code`). This library is empty; the
//! programs beside it are what to copy.
