//! Outputs of a run: `series.csv`, particle snapshots, `summary.json`, checkpoints — every file written atomically.
pub mod checkpoint;
pub mod output;
pub mod plot;
pub mod vtk;
pub use output::{OutputError, atomic_write};
pub mod measure;
pub mod render;
