//! wgdem: ball-type discrete element method (Cundall & Strack / PFC) — library root.
//!
//! Layout: `scene` (what the user describes), `physics` (contact laws, damping, time step: the shared truth),
//! `cpu` (the f64 reference engine), `gpu` (the wgpu engine), `engine` (what the run loop asks of both), `io`
//! (outputs), `cli` (the `wgdem` command and the run loop).
pub mod cli;
pub mod cpu;
pub mod engine;
pub mod gpu;
pub mod io;
pub mod physics;
pub mod scene;

/// 3-vector of the reference engine (f64).
pub type Vec3 = nalgebra::Vector3<f64>;
