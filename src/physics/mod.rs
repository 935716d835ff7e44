//! Shared physical truth: materials and their mixing rules, contact laws, damping, the critical time step, wall
//! motion, clump mass properties and rigid-body steps.
//!
//! Every function here is small and stateless (LAMMPS GRANULAR style) so that the GPU engine's WGSL copies can be
//! checked one by one against these Rust originals.
pub mod bond;
pub mod cell_grid;
pub mod clump;
pub mod contact;
pub mod contact_lanes;
pub mod damping;
pub mod fluid;
pub mod material;
pub mod mesh;
pub mod motion;
pub mod periodic;
pub mod servo;
pub mod timestep;

pub use contact::{ContactOutcome, ContactState, contact_force};
pub use material::{ContactModel, Material, PairLaw, mix};
