//! Outputs of a run: `series.csv`, particle snapshots, `summary.json` — every file written atomically.
pub mod output;
pub use output::{OutputError, atomic_write};
