//! Checkpoints: the complete state of a run (spheres, contact histories, walls' clock, step, energy books) and the
//! scene it came from, in `checkpoint.json`, written atomically; `wgdem resume DIR` continues from it.
use super::output::{OutputError, atomic_write_with};
use crate::cpu::Energies;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Checkpoints of another format version are refused. Version 2 (2026-12-17): spheres carry no orientation and the
/// GPU contact histories are three words an entry. Version 3 (2026-12-17): a GPU list entry's partner word flags
/// the entries whose history may be nonzero (`gpu::HELD`). Version 4 (2026-12-23): the engine's state sits under
/// `state.state` beside its `kind` (it was inside the object holding `kind`, which serde can read only through a
/// copy of the whole state as a generic tree: 300 to 630 B a sphere more while reading a 1e6 bed). Within version 4
/// the GPU lists in use became ranges (`"ranges"`: first entry, length) and the status nine words; a GPU state with
/// `"offsets"` (n + 1, as written before) and eight is still read (`GpuEngine::restore_state` converts it).
pub const FORMAT_VERSION: u32 = 4;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format_version: u32,
    /// The scene file as given, and its text (re-parsed on resume; CSV paths stay relative to the file).
    pub scene_file: PathBuf,
    pub scene_text: String,
    /// The engine's label when it was written.
    pub engine: String,
    pub state: EngineState,
}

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

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: cannot read the checkpoint: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a wgdem checkpoint: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: checkpoint format version {found}, this wgdem reads version {FORMAT_VERSION}")]
    Version { path: PathBuf, found: u32 },
    #[error("{path}: {message}")]
    Mismatch { path: PathBuf, message: String },
    #[error(transparent)]
    Write(#[from] OutputError),
}

pub fn path_in(dir: &Path) -> PathBuf {
    dir.join("checkpoint.json")
}

/// Written streamed: a checkpoint of 1e7 spheres is gigabytes of text, never held in memory whole.
pub fn write(dir: &Path, checkpoint: &Checkpoint) -> Result<(), CheckpointError> {
    atomic_write_with(&path_in(dir), |w| {
        serde_json::to_writer(w, checkpoint).map_err(std::io::Error::other)
    })?;
    Ok(())
}

/// Read streamed, twice: the format version first (the rest skipped), so that an incompatible layout is named as
/// such, then the whole.
pub fn read(dir: &Path) -> Result<Checkpoint, CheckpointError> {
    let path = path_in(dir);
    let open = || {
        std::fs::File::open(&path)
            .map(|f| std::io::BufReader::with_capacity(1 << 20, f))
            .map_err(|source| CheckpointError::Read {
                path: path.clone(),
                source,
            })
    };
    let parse = |e: serde_json::Error| {
        if e.is_io() {
            CheckpointError::Read {
                path: path.clone(),
                source: e.into(),
            }
        } else {
            CheckpointError::Parse {
                path: path.clone(),
                message: e.to_string(),
            }
        }
    };
    #[derive(Deserialize)]
    struct Version {
        format_version: u32,
    }
    let v: Version = serde_json::from_reader(open()?).map_err(parse)?;
    if v.format_version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            path,
            found: v.format_version,
        });
    }
    serde_json::from_reader(open()?).map_err(parse)
}
