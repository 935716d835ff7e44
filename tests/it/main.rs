//! The integration tests, one crate (one binary to build and link, not one per file); each module is one area.
//! `tests/interrupt.rs` stays a binary of its own: its stop request is process-wide.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly where a library returns an error"
)]
mod common;

mod bad_input;
mod bench;
mod bonds;
mod changes;
mod checkpoint;
mod clumps;
mod degenerate;
mod discs;
mod energy;
mod faults;
mod features;
mod fluid;
mod fuzz;
mod fuzz_files;
mod gpu;
mod gpu_shaders;
mod invariants;
mod layers;
mod measure;
mod mesh;
mod outputs;
mod periodic;
mod render;
mod renumber;
mod rolling;
mod scenes;
mod servo;
mod specialise;
mod stability;
mod tradeoff;
mod validation;
mod walls;
