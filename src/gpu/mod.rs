//! The wgpu engine: the same scene on WGSL compute shaders, f32 structure-of-arrays buffers, every stage on the
//! device. The host reads back only to observe (output steps) and to check the contact-list capacity every
//! `CHECK_EVERY` steps. Stages: `hash`, `scan`, `contacts`, `forces`, `integrate` (one WGSL file each).
pub mod bonds;
pub mod clumps;
pub mod contacts;
pub mod context;
pub mod forces;
pub mod hash;
pub mod integrate;
pub mod kernel;
pub mod layout;
pub mod profile;
pub mod render;
pub mod scan;
pub mod servo;
pub mod shader;
pub mod traffic;

mod as_engine;
mod build;
mod capacity;
mod changes;
mod encode;
mod groups;
mod plan;
mod readback;
mod report;
mod state;

use crate::Vec3;
use crate::engine::{ContactRow, Engine, EngineError, Observation, Partner, SphereRow};
use crate::engine::{ContactStats, Energies};
use crate::scene::Scene;
pub use context::GpuContext;
use kernel::{ROW_THREADS, Stage};
use layout::{GpuParams, GpuStatus};
use plan::{BufferPlan, GridPlan, mesh_slots, wall_slots_for};
use scan::ScanPlan;
use wgpu::util::DeviceExt;

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error(
        "no GPU adapter found ({0}). Install a Vulkan driver (Debian/Ubuntu: apt-get install -y mesa-vulkan-drivers libvulkan1) or run with WGPU_BACKEND=gl, or use --backend cpu"
    )]
    NoAdapter(String),
    #[error("the GPU adapter refused a device: {0}")]
    Device(String),
    #[error(
        "{0} has no SHADER_F64, so no f64 kernels: use --precision f32, another adapter (lavapipe: WGPU_BACKEND=vulkan) or --backend cpu"
    )]
    NoF64(String),
    #[error("shader: {0}")]
    Shader(String),
    #[error(
        "{what}: the scene needs {needed} but the adapter fits at most {fits} ({limit}); use a smaller scene or --backend cpu"
    )]
    TooLarge {
        what: String,
        needed: u64,
        fits: u64,
        limit: String,
    },
    #[error("reading back from the GPU failed: {0}")]
    Readback(String),
    #[error("the GPU device reported an error (results after it are not trusted): {0}")]
    Validation(String),
}

/// Steps between checks of the contact-list capacity (a small read-back; on overflow the steps since the frozen one
/// are redone).
pub const CHECK_EVERY: u64 = 512;
/// Steps encoded per queue submission.
const SUBMIT_EVERY: u64 = 32;

const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_SRC)
    .union(wgpu::BufferUsages::COPY_DST);

/// What the hash and contacts stages produced (read back for the stage-twin tests).
#[derive(Clone, Debug, PartialEq)]
pub struct StageOutputs {
    /// Each sphere's cell, from `sorted` and `cell_start` (the stage's buffer of cells holds the keys after it).
    pub cell_of: Vec<u32>,
    pub cell_start: Vec<u32>,
    pub sorted: Vec<u32>,
    /// The search keys in `sorted` order (`hash::search_key`).
    pub keys: Vec<u32>,
    /// n + 1 list offsets (CSR: each sphere's list in turn, from the ranges the device keeps) and the partners.
    pub offsets: Vec<u32>,
    pub partners: Vec<u32>,
}

/// Each sphere's list of entries from the lists' ranges buffer (`Lists::ranges`, read back), checked to lie within
/// the `entries` the partners buffer holds.
fn list_ranges(
    raw: &[u8],
    n: usize,
    entries: usize,
) -> Result<Vec<std::ops::Range<usize>>, GpuError> {
    let words = bytemuck::cast_slice::<u8, u32>(raw);
    if words.len() < 2 * n {
        return Err(GpuError::Readback(format!(
            "the contact lists' ranges hold {} words for {n} spheres",
            words.len()
        )));
    }
    words
        .chunks_exact(2)
        .take(n)
        .enumerate()
        .map(|(i, r)| {
            let (first, len) = (r[0] as usize, r[1] as usize);
            if first + len > entries {
                return Err(GpuError::Readback(format!(
                    "sphere {i}'s contact list (entries {first} to {}) runs past the {entries} entries",
                    first + len
                )));
            }
            Ok(first..first + len)
        })
        .collect()
}

/// The ranges (first entry, length) of lists laid out one after the other by n + 1 offsets.
fn ranges_from_offsets(offsets: &[u32]) -> Vec<u32> {
    offsets
        .windows(2)
        .flat_map(|w| [w[0], w[1].saturating_sub(w[0])])
        .collect()
}

/// Contact lists: the ones in use (`lists[IN_USE]`, which `forces` reads and a checkpoint holds) or the ones a build
/// writes before `contacts_commit` copies them over (`lists[BUILDING]`). Once committed, the lists being built hold
/// nothing until the next build, so `forces` and step one, which run after the commit, keep what the host reads
/// after the step in their buffers: the history buffer of `lists[BUILDING]` is also the recording variant's record
/// (`shaders/forces.wgsl`), its partners buffer the velocities and spins before step one (`shaders/integrate.wgsl`)
/// or, where `forces` does step one (`Features::fused`), each sphere's diagnostics, force and torque.
struct Lists {
    /// Each sphere's list as its range (first entry, length; `vec2<u32>`) into `partners` and `history`.
    ranges: wgpu::Buffer,
    partners: wgpu::Buffer,
    history: wgpu::Buffer,
}

/// The per-sphere state buffers (structure of arrays, f32).
struct SphereBuffers {
    /// xyz = position (high part), w = radius.
    pos: wgpu::Buffer,
    /// xyz = low part of the position: x = hi + lo to about 48 bits.
    pos_lo: wgpu::Buffer,
    /// xyz = velocity, w = 1 / inertial mass.
    vel: wgpu::Buffer,
    /// xyz = spin, w = 1 / inertia.
    spin: wgpu::Buffer,
    /// Where `forces` does step one (`Features::fused`): the other velocity and spin buffers, `vel` and `spin`
    /// holding those at t - dt/2 at even steps, these at odd ones (`GpuEngine::parity`). Stand-ins otherwise, and
    /// `spin_next` without friction (the spins never change).
    vel_next: wgpu::Buffer,
    spin_next: wgpu::Buffer,
    /// The contact force and torque on each sphere (stand-ins where fused).
    force: wgpu::Buffer,
    torque: wgpu::Buffer,
    /// gravitational mass, alpha, inertial mass, inertia.
    props: wgpu::Buffer,
    /// material | fixed << 31.
    material: wgpu::Buffer,
    /// contacts, largest overlap, largest normal force, strain energy share (a stand-in where fused: the lists
    /// being built hold them, `GpuEngine::diag_buffer`).
    diag: wgpu::Buffer,
    /// 2n words: the sphere ids sorted by cell, then each sphere's cell or (after the hash) the search keys in
    /// sorted order (`shaders/hash.wgsl`).
    sorted: wgpu::Buffer,
    /// Applied force and moment per sphere (a one-row stand-in without loads).
    applied: wgpu::Buffer,
    /// Periods crossed per sphere (vec4<i32>; a stand-in without a periodic cell).
    image: wgpu::Buffer,
    /// Each sphere's clump (u32, `u32::MAX`: none; a stand-in without clumps).
    clump_of: wgpu::Buffer,
}

impl SphereBuffers {
    fn all(&self) -> [&wgpu::Buffer; 15] {
        [
            &self.pos,
            &self.pos_lo,
            &self.vel,
            &self.spin,
            &self.vel_next,
            &self.spin_next,
            &self.force,
            &self.torque,
            &self.props,
            &self.material,
            &self.diag,
            &self.sorted,
            &self.applied,
            &self.image,
            &self.clump_of,
        ]
    }
}

struct Stages {
    hash: Stage,
    scan: Stage,
    contacts: Stage,
    forces: Stage,
    integrate: Stage,
}

struct Groups {
    hash: wgpu::BindGroup,
    cell_scan: ScanPlan,
    contacts: wgpu::BindGroup,
    /// By parity (`GpuEngine::parity`; the same group twice unless fused).
    forces: [wgpu::BindGroup; 2],
    integrate: [wgpu::BindGroup; 2],
}

/// The contact lists in use and the ones being built (`GpuEngine::lists`).
const IN_USE: usize = 0;
const BUILDING: usize = 1;

/// The parallel bonds on the device (scenes with `[[bonds]]` only).
struct Bonds {
    stage: Stage,
    group: wgpu::BindGroup,
    /// Offsets, partners and laws.
    buffers: [wgpu::Buffer; 3],
    /// Bond state: two rows per entry (see `shaders/bonds.wgsl`).
    state: wgpu::Buffer,
    diag: wgpu::Buffer,
}

/// The `clumps` stage of a scene with clumps.
/// Mesh contacts a sphere may have at once on the GPU (`MESH_SLOTS` in `shaders/shared/mesh.wgsl`); the CPU
/// reference has no limit.
pub const MESH_SLOTS: usize = 6;
/// Plane-wall contacts a sphere may have at once on the GPU (`MAX_WALL_SLOTS` in `shaders/forces.wgsl`): each
/// sphere keeps `GpuParams::wall_slots` of them, three or as many as it starts within reach of, grown as needed.
pub const MAX_WALL_SLOTS: usize = 8;
/// Slots a sphere starts with where the scene has more plane walls: a box's corner.
const FIRST_WALL_SLOTS: usize = 3;

/// A sphere within reach of more plane walls at once than it can have slots for.
fn too_many_walls(needed: usize) -> GpuError {
    GpuError::TooLarge {
        what: "plane walls one sphere reaches at once".into(),
        needed: needed as u64,
        fits: MAX_WALL_SLOTS as u64,
        limit: "wall-contact slots per sphere".into(),
    }
}

/// Plane walls a sphere reaches, or comes within 5 % of its radius of (`walls_in_reach` in
/// `shaders/shared/wall.wgsl`), at time 0.
fn walls_in_reach(scene: &crate::scene::Scene) -> usize {
    let poses: Vec<_> = scene.walls.iter().map(|w| w.pose(0.0)).collect();
    scene
        .spheres
        .iter()
        .map(|b| {
            poses
                .iter()
                .filter(|p| b.radius - (b.position - p.point).dot(&p.normal) > -0.05 * b.radius)
                .count()
        })
        .max()
        .unwrap_or(0)
}

/// The servo stage of a scene with servo-controlled walls.
struct Servo {
    stage: Stage,
    group: wgpu::BindGroup,
    /// `layout::SERVO_ROWS` rows per servo wall (see `shaders/servo.wgsl`).
    state: wgpu::Buffer,
    count: u32,
    /// The servo walls' indices, in the buffer's order.
    walls: Vec<usize>,
}

struct Clumps {
    stage: Stage,
    group: wgpu::BindGroup,
    /// `layout::CLUMP_ROWS` rows per clump (see `shaders/clumps.wgsl`).
    state: wgpu::Buffer,
    /// Member ranges and member offsets.
    buffers: [wgpu::Buffer; 2],
    count: u32,
}

/// Flags in the high bits of a sphere's material word (WGSL `FIXED`, `MEMBER`).
/// A list entry's partner word: the partner's index, this bit set while the entry's spheres touch and so have a
/// history (WGSL `HELD`, `shaders/shared/params.wgsl`; `forces` sets and clears it, `contacts_fill` carries it).
pub const HELD: u32 = 1 << 31;
const FIXED: u32 = 1 << 31;
const MEMBER: u32 = 1 << 30;

pub struct GpuEngine {
    ctx: GpuContext,
    bonds: Option<Bonds>,
    /// `[[bonds]]` tables made later in the run (by step) and the scene they need; None without.
    later_bonds: Option<(std::sync::Arc<Scene>, Vec<crate::scene::BondRule>)>,
    /// A one-row stand-in for the bond lists `contacts` binds while there are no bonds.
    bond_standin: wgpu::Buffer,
    clumps: Option<Clumps>,
    servo: Option<Servo>,
    /// The mesh walls (their motion and servo, for observations).
    meshes: Vec<crate::scene::Mesh>,
    /// A deforming periodic cell at t = 0 (None otherwise).
    cell0: Option<crate::physics::periodic::Periodic>,
    /// `[[changes]]` still to apply (by step) and the scene whose laws they change; None without.
    changes: Option<(std::sync::Arc<Scene>, Vec<crate::scene::FrictionChange>)>,
    n: u32,
    cells: u32,
    params: GpuParams,
    params_buf: wgpu::Buffer,
    status: wgpu::Buffer,
    spheres: SphereBuffers,
    cell_count: wgpu::Buffer,
    cell_start: wgpu::Buffer,
    /// `[IN_USE, BUILDING]`.
    lists: [Lists; 2],
    /// Each sphere's position at the last list build (`shaders/contacts.wgsl`).
    built: wgpu::Buffer,
    /// List builds up to the last check (`status.rebuilds`).
    builds: u64,
    wall_history: wgpu::Buffer,
    /// Laws and walls as `shaders/forces.wgsl` reads them.
    tables: wgpu::Buffer,
    /// What the recording variant of `forces` keeps (in `lists[BUILDING].history`, `GpuEngine::record_buffer`).
    record: forces::Record,
    /// The physics the kernels were specialised to.
    pub features: shader::Features,
    /// The next step one runs the recording variant.
    recording: bool,
    /// The step whose contacts `pair_out` and `wall_out` hold.
    recorded_step: Option<u64>,
    /// The host announces every step it observes (`Engine::observe_only_announced`): the other steps run the
    /// variant of `forces` that writes no diagnostics.
    announced: bool,
    /// The next step one is observed (`Engine::observe_next_step`).
    observing: bool,
    /// The last step whose step one wrote the diagnostics.
    observed_step: Option<u64>,
    n_walls: usize,
    domain: crate::scene::Domain,
    /// `engine::overlap_limit` of the scene.
    overlap_limit: f64,
    /// The walls (f64, for the contact geometry).
    walls: Vec<crate::scene::Wall>,
    periodic: Option<crate::physics::periodic::Periodic>,
    stages: Stages,
    groups: Groups,
    encoder: Option<wgpu::CommandEncoder>,
    pending: u64,
    step: u64,
    dt: f64,
    dt_crit: f64,
    gravity: Vec3,
    /// Real masses and inertias (f64) for the energies.
    mass: Vec<f64>,
    inertial_mass: Vec<f64>,
    inertia: Vec<f64>,
    fixed: Vec<bool>,
    /// The step of the last capacity check.
    checked: u64,
    /// Times the contact lists overflowed and steps were replayed.
    pub replays: u64,
    /// Set while steps are profiled (`stage_times`).
    profiler: Option<profile::Profiler>,
}

/// A sphere's contacts from its `diag.x` (`shaders/forces.wgsl`): (with spheres, with walls and meshes), each wall
/// or mesh contact having added 1 + 1/256.
fn contact_counts(x: f64) -> (f64, f64) {
    let all = x.floor();
    let boundary = ((x - all) * 256.0).round();
    (all - boundary, boundary)
}

/// Bytes of the smallest buffer: one `vec4<f64>` row, so that an empty or stand-in buffer fills any binding.
const MIN_BUFFER: u64 = 32;

/// Bytes step one keeps in the partners buffer of the lists being built: the velocities and spins before it, or
/// where `forces` does step one the diagnostics and forces (two rows per sphere either way,
/// `shaders/integrate.wgsl`, `shaders/forces.wgsl`).
fn step_one_bytes(n: usize, features: shader::Features) -> u64 {
    2 * n as u64 * features.precision.row()
}

/// The velocity and spin buffers at a step of parity p (`GpuEngine::parity`): those step one reads (at t - dt/2)
/// and those it leaves (t + dt/2), the same unless fused; without friction one spin buffer, which never changes
/// (`forces` then writes none: its binding is the stand-in `spin_next`).
fn velocity_buffers(
    s: &SphereBuffers,
    features: shader::Features,
    p: usize,
) -> ([&wgpu::Buffer; 2], [&wgpu::Buffer; 2]) {
    if !features.fused {
        return ([&s.vel, &s.spin], [&s.vel, &s.spin]);
    }
    let (a, b) = if p == 0 {
        (&s.vel, &s.vel_next)
    } else {
        (&s.vel_next, &s.vel)
    };
    let (sa, sb) = match (features.friction, p) {
        (false, _) => (&s.spin, &s.spin),
        (true, 0) => (&s.spin, &s.spin_next),
        (true, _) => (&s.spin_next, &s.spin),
    };
    ([a, sa], [b, sb])
}

fn buffer(device: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(MIN_BUFFER),
        usage: STORAGE,
        mapped_at_creation: false,
    })
}

fn buffer_init(device: &wgpu::Device, label: &str, bytes: &[u8]) -> wgpu::Buffer {
    let mut data = bytes.to_vec();
    data.resize(bytes.len().max(MIN_BUFFER as usize), 0);
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: &data,
        usage: STORAGE,
    })
}

fn v4(v: Vec3, w: f64) -> glam::Vec4 {
    glam::Vec4::new(v.x as f32, v.y as f32, v.z as f32, w as f32)
}

/// A vector as hi + lo f32 parts (w zero): the f32 rounding of each component and what it lost.
fn split_f32(v: Vec3) -> (glam::Vec4, glam::Vec4) {
    (
        v4(v, 0.0),
        glam::Vec4::new(f32_rest(v.x), f32_rest(v.y), f32_rest(v.z), 0.0),
    )
}

fn r4(v: Vec3, w: f64) -> [f64; 4] {
    [v.x, v.y, v.z, w]
}

/// What f32 loses of `x`, as f32 (the low half of a hi + lo pair).
fn f32_rest(x: f64) -> f32 {
    (x - x as f32 as f64) as f32
}
