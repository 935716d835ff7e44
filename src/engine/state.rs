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
    /// Each state buffer by name, its 32-bit words.
    pub buffers: Vec<DeviceBuffer>,
}

/// The state of the CPU engine at the start of step `step`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CpuState {
    pub step: u64,
    pub position: Vec<[f64; 3]>,
    /// Velocities and spins at t - dt/2.
    pub velocity: Vec<[f64; 3]>,
    pub spin: Vec<[f64; 3]>,
    /// Sphere–sphere contacts (i < j, in (i, j) order).
    pub contacts: Vec<PairHistory>,
    /// Sphere–wall contacts.
    pub wall_contacts: Vec<WallHistory>,
    /// Sphere–mesh contacts (after the wall contacts in the rolling moments' order).
    #[serde(default)]
    pub mesh_contacts: Vec<MeshHistory>,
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
    #[serde(default)]
    pub clumps: Vec<ClumpRecord>,
    /// The bonds made so far, intact or broken.
    #[serde(default)]
    pub bonds: Vec<BondRecord>,
    /// Per wall, then per mesh: its servo's state (empty without servo walls).
    #[serde(default)]
    pub servo: Vec<ServoRecord>,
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
        if self.contacts.iter().any(|c| bad(c.i, c.j, n))
            || self
                .wall_contacts
                .iter()
                .any(|c| bad(c.sphere, c.wall, walls))
            || self
                .mesh_contacts
                .iter()
                .any(|c| bad(c.sphere, c.mesh, meshes))
        {
            return Err("a contact names a sphere or wall the scene does not have".into());
        }
        Ok(())
    }
}

/// A GPU state buffer: its name and its 32-bit words.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DeviceBuffer {
    pub name: String,
    pub words: Vec<u32>,
}

/// A sphere–sphere contact's history: the shear force on j and the energy in the shear spring.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairHistory {
    pub i: u32,
    pub j: u32,
    pub shear: [f64; 3],
    pub energy: f64,
}

/// A sphere–wall contact's history.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WallHistory {
    pub sphere: u32,
    pub wall: u32,
    pub shear: [f64; 3],
    pub energy: f64,
}

/// A sphere–mesh contact's history, on one triangle of the mesh.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshHistory {
    pub sphere: u32,
    pub mesh: u32,
    pub triangle: u32,
    pub shear: [f64; 3],
    pub energy: f64,
}

/// A clump's rigid-body state: centre, velocity, angular momentum, spin, and its orientation as a quaternion
/// (i, j, k, w).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ClumpRecord {
    pub centre: [f64; 3],
    pub velocity: [f64; 3],
    pub angular_momentum: [f64; 3],
    pub spin: [f64; 3],
    pub orientation: [f64; 4],
}

/// A bond (i < j): its forces and moment, whether intact, and its law.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BondRecord {
    pub i: u32,
    pub j: u32,
    pub normal: f64,
    pub shear: [f64; 3],
    pub moment: [f64; 3],
    pub intact: bool,
    /// "parallel" or "contact".
    pub kind: BondKindRecord,
    pub kn: f64,
    pub ks: f64,
    pub tensile_strength: f64,
    pub shear_strength: f64,
    pub radius_multiplier: f64,
    pub thickness: f64,
}

/// A bond's kind, as a checkpoint names it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BondKindRecord {
    #[default]
    Parallel,
    Contact,
}

/// A servo wall's (or force-controlled mesh's) displacement along its axis and its velocity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ServoRecord {
    pub offset: f64,
    pub velocity: f64,
}
