//! An engine's complete state at a step boundary, as a checkpoint holds it (`io::checkpoint` writes and reads the
//! file): `CpuState` for the reference engine, `GpuState` (its buffers word for word) for the GPU engine.
use super::Energies;
use serde::{Deserialize, Serialize};

/// An engine's state; a checkpoint resumes on the same kind of engine. Adjacently tagged, the tag written first, so
/// that reading goes straight into the state's vectors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "state", rename_all = "lowercase")]
pub enum EngineState {
    // Boxed: the CPU state's fields make it far larger than the GPU's (a table of buffers).
    Cpu(Box<CpuState>),
    Gpu(GpuState),
}

impl EngineState {
    pub fn step(&self) -> u64 {
        match self {
            EngineState::Cpu(s) => s.step,
            EngineState::Gpu(s) => s.step,
        }
    }
}

/// The GPU engine's device state at the start of step `step`: its buffers word for word (float bits kept exactly).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GpuState {
    pub step: u64,
    /// Which half of the double-buffered contact lists the next step writes.
    pub parity: usize,
    /// Contact-list capacity (directed entries).
    pub capacity: u32,
    /// Plane-wall contact slots per sphere (the wall history's layout).
    #[serde(default)]
    pub wall_slots: u32,
    /// The kernels' float type, "f32" or "f64" (absent in older checkpoints: f32).
    #[serde(default)]
    pub precision: Option<String>,
    /// (buffer name, its 32-bit words).
    pub buffers: Vec<(String, Vec<u32>)>,
}

/// The state of the CPU engine at the start of step `step`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CpuState {
    pub step: u64,
    pub position: Vec<[f64; 3]>,
    /// Velocities and spins at t - dt/2.
    pub velocity: Vec<[f64; 3]>,
    pub spin: Vec<[f64; 3]>,
    /// Sphere–sphere contacts: i, j, shear force on j, energy in the shear spring.
    pub contacts: Vec<(u32, u32, [f64; 3], f64)>,
    /// Sphere–wall contacts: sphere, wall, shear force, energy in the shear spring.
    pub wall_contacts: Vec<(u32, u32, [f64; 3], f64)>,
    /// Sphere–mesh contacts: sphere, mesh, triangle, shear force, energy in the shear spring (after the wall
    /// contacts in the rolling moments' order).
    #[serde(default)]
    pub mesh_contacts: Vec<(u32, u32, u32, [f64; 3], f64)>,
    /// Rolling-resistance moments of the sphere–sphere then the sphere–wall contacts, in their order (empty
    /// without rolling resistance).
    #[serde(default)]
    pub rolling: Vec<[f64; 3]>,
    /// Periods crossed per sphere in a periodic cell (empty without one).
    #[serde(default)]
    pub image: Vec<[i32; 3]>,
    /// The positions the neighbour list was last built at, and that build's step (empty: a list is built at the
    /// resume). The list is built again from them, so a resumed run goes on bit for bit.
    #[serde(default)]
    pub neighbour_positions: Vec<[f64; 3]>,
    #[serde(default)]
    pub neighbour_step: u64,
    /// Per clump: centre, velocity, angular momentum, spin (3 each) and orientation (i, j, k, w).
    #[serde(default)]
    pub clumps: Vec<[f64; 16]>,
    /// Per bond: i, j; normal force, shear force (3), moment (3), 1 while intact; its law: kind (0 parallel,
    /// 1 contact), kn, ks, tensile and shear strength, radius multiplier, thickness.
    #[serde(default)]
    pub bonds: Vec<[f64; 17]>,
    /// Per wall: the servo's displacement along the normal and its velocity (empty without servo walls).
    #[serde(default)]
    pub servo: Vec<[f64; 2]>,
    /// The order the reference engine stored the spheres in, where it renumbers them (`cpu::renumber`):
    /// `numbering[k]` is the scene index of stored sphere k. Empty where it keeps the scene's order. Everything
    /// else here is in the scene's numbering.
    #[serde(default)]
    pub numbering: Vec<u32>,
    /// Cumulative dissipation and boundary work.
    pub cumulative: Energies,
    pub initial_total: Option<f64>,
    pub initial_potential: f64,
    pub max_scale: f64,
}

impl CpuState {
    /// Whether the state fits a scene of `n` spheres, `walls` plane walls and `meshes` meshes: one position,
    /// velocity and spin per sphere, every contact naming a sphere and wall (or mesh) the scene has.
    pub fn check_against(&self, n: usize, walls: usize, meshes: usize) -> Result<(), String> {
        if [self.position.len(), self.velocity.len(), self.spin.len()]
            .iter()
            .any(|&l| l != n)
        {
            return Err(format!(
                "the checkpoint holds {} spheres, the scene {n}",
                self.position.len()
            ));
        }
        if !self.neighbour_positions.is_empty()
            && (self.neighbour_positions.len() != n || self.neighbour_step > self.step)
        {
            return Err(format!(
                "the checkpoint's neighbour list was built at step {} from {} positions; the state is of step {} \
                 with {n} spheres",
                self.neighbour_step,
                self.neighbour_positions.len(),
                self.step
            ));
        }
        let bad = |i: u32, j: u32, limit: usize| i as usize >= n || j as usize >= limit;
        if self.contacts.iter().any(|c| bad(c.0, c.1, n))
            || self.wall_contacts.iter().any(|c| bad(c.0, c.1, walls))
            || self.mesh_contacts.iter().any(|c| bad(c.0, c.1, meshes))
        {
            return Err("a contact names a sphere or wall the scene does not have".into());
        }
        Ok(())
    }
}
