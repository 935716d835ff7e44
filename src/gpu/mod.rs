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

use crate::Vec3;
use crate::engine::{ContactRow, Engine, EngineError, Observation, Partner, SphereRow};
use crate::engine::{ContactStats, Energies};
use crate::scene::Scene;
pub use context::GpuContext;
use kernel::{ROW_THREADS, Stage};
use layout::{GpuParams, GpuStatus};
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

fn v4(v: Vec3, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

fn r4(v: Vec3, w: f64) -> [f64; 4] {
    [v.x, v.y, v.z, w]
}

/// What f32 loses of `x`, as f32 (the low half of a hi + lo pair).
fn f32_rest(x: f64) -> f32 {
    (x - x as f32 as f64) as f32
}

impl GpuEngine {
    pub fn new(scene: &Scene, ctx: GpuContext) -> Result<Self, GpuError> {
        Self::with_capacity(scene, ctx, None)
    }

    /// As `new`, with the initial contact-list capacity (directed entries) given; it grows when exceeded.
    pub fn with_capacity(
        scene: &Scene,
        ctx: GpuContext,
        capacity: Option<u32>,
    ) -> Result<Self, GpuError> {
        Self::with_options(scene, ctx, capacity, shader::Features::of(scene))
    }

    /// As `new`, with the kernels computing in `precision` (F64 needs the adapter's SHADER_F64).
    pub fn with_precision(
        scene: &Scene,
        ctx: GpuContext,
        precision: shader::Precision,
    ) -> Result<Self, GpuError> {
        let features = shader::Features {
            precision,
            ..shader::Features::of(scene)
        };
        Self::with_options(scene, ctx, None, features)
    }

    /// As `with_capacity`, with the kernels specialised to `features` instead of the scene's own (a superset of
    /// the scene's: `Features::ALL` measures what specialisation saves).
    pub fn with_options(
        scene: &Scene,
        ctx: GpuContext,
        capacity: Option<u32>,
        features: shader::Features,
    ) -> Result<Self, GpuError> {
        // The contact model, the drag law and the loads are the scene's whatever `features` says.
        let own = shader::Features::of(scene);
        let features = shader::Features {
            hertz: own.hertz,
            drag: own.drag,
            applied: own.applied,
            periodic: own.periodic,
            bonds: own.bonds,
            contact_bonds: own.contact_bonds,
            clumps: own.clumps,
            planar: own.planar,
            ..features
        };
        // Fused only where no stage reads the forces; one material only where the scene has it.
        let features = shader::Features {
            fused: features.fused && features.can_fuse(),
            one_material: features.one_material && own.one_material,
            ..features
        };
        let precision = features.precision;
        if precision == shader::Precision::F64 && !ctx.has_f64() {
            return Err(GpuError::NoF64(ctx.info.name.clone()));
        }
        let row = precision.row();
        let device = &ctx.device;
        let n = scene.spheres.len();
        let nw = scene.walls.len();
        let nm = scene.materials.len();
        let binding = ctx.limits.max_storage_buffer_binding_size;
        let fits = binding / row;
        let reach = walls_in_reach(scene);
        if reach > MAX_WALL_SLOTS && nw > MAX_WALL_SLOTS {
            return Err(too_many_walls(reach));
        }
        let wall_slots = nw.min(reach.max(FIRST_WALL_SLOTS));
        // A row per sphere and wall slot, two per mesh slot (the record's).
        let slot_rows = n * (wall_slots + 2 * if features.meshes { MESH_SLOTS } else { 0 });
        if n.max(slot_rows) as u64 > fits {
            return Err(GpuError::TooLarge {
                what: "spheres".into(),
                needed: n.max(slot_rows) as u64,
                fits,
                limit: format!(
                    "max_storage_buffer_binding_size {binding} B / {row} B per sphere and wall slot"
                ),
            });
        }
        let r_max = scene.spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        // The grid covers the initial spheres and the wall points, plus a diameter; spheres leaving it are
        // clamped into its boundary cells (still found, only slower).
        let (mut lo, mut hi) = match crate::scene::point_bounds(&scene.spheres, &scene.walls) {
            Some(b) if n > 0 => b,
            _ => (Vec3::zeros(), Vec3::zeros()),
        };
        lo -= Vec3::repeat(2.0 * r_max);
        hi += Vec3::repeat(2.0 * r_max);
        // 2D: one layer of cells (every disc has z = 0), so no empty layer is searched.
        if scene.thickness.is_some() {
            lo.z = 0.0;
            hi.z = 0.0;
        }
        // Along periodic axes the grid is the cell, tiled by whole cells.
        let periodic_axis = |a: usize| scene.periodic.is_some_and(|p| p.axes[a]);
        if let Some(p) = &scene.periodic {
            for a in 0..3 {
                if p.axes[a] {
                    lo[a] = p.min[a];
                    hi[a] = p.max[a];
                }
            }
        }
        let mut extent = hi - lo;
        // A deforming cell: whole cells of at least a diameter in the shortest the cell gets (the grid is
        // rescaled with the cell each step).
        if let Some(p) = scene.periodic.filter(|p| p.deforms()) {
            let end = p.at(scene.steps as f64 * scene.dt);
            for a in 0..3 {
                if p.axes[a] {
                    extent[a] = extent[a].min(end.max[a] - end.min[a]);
                }
            }
        }
        // The Verlet skin (none in a deforming cell, whose images shift every step: its lists are built every
        // step); a cell holds a diameter and the skin, so the 27 cells around a sphere hold its list.
        let skin = if scene.periodic.is_some_and(|p| p.deforms()) {
            0.0
        } else {
            scene.skin
        };
        let mut cell = (2.0 * r_max + skin).max(extent.max() * 1e-6).max(1e-30) * (1.0 + 1e-6);
        let max_cells = (8 * n + 64).min(fits as usize - 1);
        let dims = loop {
            let d = [0, 1, 2].map(|c| {
                if periodic_axis(c) {
                    ((extent[c] / cell).floor() as u32).max(1)
                } else {
                    (extent[c] / cell).floor() as u32 + 1
                }
            });
            if d.iter().map(|&x| x as usize).product::<usize>() <= max_cells {
                break d;
            }
            cell *= 1.26;
        };
        let grid_inv = [0, 1, 2].map(|c| {
            if periodic_axis(c) {
                (dims[c] as f64 / (hi[c] - lo[c])) as f32
            } else {
                (1.0 / cell) as f32
            }
        });
        let (period, cell_min) = match &scene.periodic {
            Some(p) => (p.lengths(), p.min),
            None => (Vec3::zeros(), Vec3::zeros()),
        };
        let split = |v: Vec3| {
            (
                [v.x as f32, v.y as f32, v.z as f32, 0.0],
                [f32_rest(v.x), f32_rest(v.y), f32_rest(v.z), 0.0],
            )
        };
        let ((period, period_lo), (cell_min, cell_min_lo)) = (split(period), split(cell_min));
        let cells = dims[0] * dims[1] * dims[2];
        let capacity = capacity
            .map(|c| c.max(1) as u64)
            .unwrap_or(8 * n as u64 + 1024)
            .min(fits) as u32;
        let record = forces::Record {
            pairs: scene.output.needs_pair_contacts(),
            walls: nw > 0 || features.meshes,
        };
        // Per sphere a row per wall slot and two per mesh slot (force, then normal and overlap).
        let mesh_slots = if features.meshes { MESH_SLOTS } else { 0 };
        let wall_rows = n * (wall_slots + 2 * mesh_slots);
        // One material's local damping (`GpuParams::alpha`; `props` hold each sphere's).
        let alpha = scene.materials.first().map_or(0.0, |m| m.local_damping);
        let params = GpuParams {
            n: n as u32,
            n_walls: nw as u32,
            n_materials: nm as u32,
            capacity,
            grid_dims: [dims[0], dims[1], dims[2], cells],
            grid_origin: [lo.x as f32, lo.y as f32, lo.z as f32, (1.0 / cell) as f32],
            gravity: v4(scene.gravity, scene.dt),
            // The f64 kernels add back what f32 lost of gravity and dt; the f32 kernels see zero.
            gravity_lo: match precision {
                shader::Precision::F32 => [0.0; 4],
                shader::Precision::F64 => [
                    f32_rest(scene.gravity.x),
                    f32_rest(scene.gravity.y),
                    f32_rest(scene.gravity.z),
                    f32_rest(scene.dt),
                ],
            },
            row_threads: ROW_THREADS,
            unit: 1.0,
            fluid_density: scene.fluid.map_or(0.0, |f| f.density) as f32,
            n_clumps: scene.clumps.len() as u32,
            fluid: scene
                .fluid
                .map_or([0.0; 4], |f| v4(f.velocity, f.viscosity)),
            grid_inv: [grid_inv[0], grid_inv[1], grid_inv[2], (r_max + skin) as f32],
            period,
            period_lo,
            cell_min,
            cell_min_lo,
            n_meshes: scene.meshes.len() as u32,
            // The tables: the laws (2 rows each: sphere pairs, sphere-wall, sphere-mesh), the walls, the meshes.
            wall_rows: (2 * nm * (nm + nw + scene.meshes.len())) as u32,
            mesh_rows: (2 * nm * (nm + nw + scene.meshes.len()) + layout::WALL_ROWS * nw) as u32,
            skin: skin as f32,
            // Set each step for a deforming cell (`deform_params`).
            strain_rate: [0.0; 4],
            cell_centre: [0.0; 4],
            cell_centre_lo: [0.0; 4],
            remap: [0.0; 4],
            wall_slots: wall_slots as u32,
            // The record's rows before the torques.
            torque_row: Self::record_rows(record, capacity, wall_rows) as u32,
            alpha: alpha as f32,
            alpha_lo: match precision {
                shader::Precision::F32 => 0.0,
                shader::Precision::F64 => f32_rest(alpha),
            },
        };
        let params_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let status = buffer_init(device, "status", bytemuck::bytes_of(&GpuStatus::default()));

        let s = &scene.spheres;
        let map = |f: &dyn Fn(&crate::scene::SphereInit) -> [f64; 4]| -> Vec<u8> {
            precision.pack(&s.iter().map(f).collect::<Vec<_>>())
        };
        // Positions as hi + lo (`Precision::high_part`).
        let hi = |x: f64| precision.high_part(x);
        let pos = map(&|b| r4(b.position.map(hi), b.radius));
        let pos_lo = map(&|b| r4(b.position - b.position.map(hi), 0.0));
        let vel = map(&|b| r4(b.velocity, 1.0 / b.inertial_mass));
        let spin = map(&|b| r4(b.spin, 1.0 / b.inertia));
        let props = map(&|b| {
            [
                b.mass,
                scene.materials[b.material].local_damping,
                b.inertial_mass,
                b.inertia,
            ]
        });
        let clump_of = crate::scene::Clump::membership(&scene.clumps, n);
        let member = |i: usize| clump_of.get(i).is_some_and(|&c| c != u32::MAX);
        let material: Vec<u32> = s
            .iter()
            .enumerate()
            .map(|(i, b)| {
                b.material as u32
                    | if b.fixed { FIXED } else { 0 }
                    | if member(i) { MEMBER } else { 0 }
            })
            .collect();
        // Applied force and moment rows per sphere, only for scenes with loads.
        let applied = if scene.loads.is_empty() {
            vec![0u8; MIN_BUFFER as usize]
        } else {
            let mut rows = vec![[0.0; 4]; 2 * n];
            for &(i, f, t) in &scene.loads {
                rows[2 * i] = r4(f, 0.0);
                rows[2 * i + 1] = r4(t, 0.0);
            }
            precision.pack(&rows)
        };
        let rows = row * n as u64;
        // Where fused, the second velocity (and, with friction, spin) buffers instead of force, torque and diag.
        let (fused, spins) = (features.fused, features.fused && features.friction);
        let unfused = if fused { MIN_BUFFER } else { rows };
        let spheres = SphereBuffers {
            pos: buffer_init(device, "pos", &pos),
            pos_lo: buffer_init(device, "pos_lo", &pos_lo),
            vel: buffer_init(device, "vel", &vel),
            spin: buffer_init(device, "spin", &spin),
            vel_next: buffer(device, "vel_next", if fused { rows } else { MIN_BUFFER }),
            spin_next: buffer(device, "spin_next", if spins { rows } else { MIN_BUFFER }),
            force: buffer(device, "force", unfused),
            torque: buffer(device, "torque", unfused),
            props: buffer_init(device, "props", &props),
            material: buffer_init(device, "material", bytemuck::cast_slice(&material)),
            diag: buffer(device, "diag", unfused),
            sorted: buffer(device, "sorted", 8 * n as u64),
            applied: buffer_init(device, "applied", &applied),
            clump_of: buffer_init(device, "clump_of", bytemuck::cast_slice(&clump_of)),
            image: buffer(
                device,
                "image",
                if scene.periodic.is_some() {
                    16 * n as u64
                } else {
                    MIN_BUFFER
                },
            ),
        };
        let cell_count = buffer(device, "cell_count", 4 * (cells as u64 + 1));
        let cell_start = buffer(device, "cell_start", 4 * (cells as u64 + 1));
        let record_bytes = Self::record_size(record, capacity, wall_rows, features, n);
        let lists = [
            Self::lists(device, n, capacity, features, [0, 0]),
            Self::lists(
                device,
                n,
                capacity,
                features,
                [record_bytes, step_one_bytes(n, features)],
            ),
        ];
        let built = buffer(device, "built", rows.max(MIN_BUFFER));
        // Each sphere's mesh contacts (`shaders/shared/mesh.wgsl`), after its wall contacts.
        // Shear history exists only with friction; otherwise a one-row stand-in fills the binding.
        let wall_history = buffer(
            device,
            "wall_history",
            if features.friction {
                features.history_rows() * row * (n * (wall_slots + mesh_slots)) as u64
            } else {
                MIN_BUFFER
            },
        );

        // Laws (2 rows each) then walls (`layout::WALL_ROWS` each), as `shaders/forces.wgsl` reads them.
        let mut table_rows: Vec<[f64; 4]> = Vec::with_capacity(2 * (nm * nm + nm * nw) + 3 * nw);
        for a in 0..nm {
            for b in 0..nm {
                table_rows.extend(layout::law_rows(&scene.pair_law(a, b)));
            }
        }
        for m in 0..nm {
            for w in &scene.walls {
                table_rows.extend(layout::law_rows(&scene.wall_law(m, w)));
            }
        }
        for m in 0..nm {
            for mesh in &scene.meshes {
                table_rows.extend(layout::law_rows(&scene.mesh_law(m, mesh)));
            }
        }
        debug_assert_eq!(table_rows.len(), params.wall_rows as usize);
        for w in &scene.walls {
            table_rows.extend(layout::wall_rows(w));
        }
        debug_assert_eq!(table_rows.len(), params.mesh_rows as usize);
        table_rows.extend(layout::mesh_rows(&scene.meshes, table_rows.len()));
        if table_rows.len() >= 1 << 24 {
            return Err(GpuError::TooLarge {
                what: "table rows (laws, walls, meshes)".into(),
                needed: table_rows.len() as u64,
                fits: 1 << 24,
                limit: "indices kept as f32".into(),
            });
        }
        let tables = precision.pack(&table_rows);
        let tables = buffer_init(device, "tables", &tables);

        let stages = Stages {
            hash: hash::stage(device, precision)?,
            scan: scan::stage(device)?,
            contacts: contacts::stage(device, features)?,
            forces: forces::stage(device, features, record, false)?,
            integrate: integrate::stage(device, features)?,
        };
        let bond_standin = buffer(device, "bond_standin", MIN_BUFFER);
        let mut engine = GpuEngine {
            groups: Self::make_groups(
                device,
                &stages,
                &params_buf,
                &spheres,
                &cell_count,
                &cell_start,
                &lists,
                &built,
                &status,
                &wall_history,
                &tables,
                [&bond_standin; 3],
                cells,
                features,
            ),
            ctx,
            n: n as u32,
            cells,
            params,
            params_buf,
            status,
            spheres,
            cell_count,
            cell_start,
            lists,
            built,
            builds: 0,
            wall_history,
            tables,
            record,
            features,
            recording: false,
            recorded_step: None,
            announced: false,
            observing: false,
            observed_step: None,
            n_walls: nw,
            domain: scene.domain,
            overlap_limit: crate::engine::overlap_limit(scene),
            walls: scene.walls.clone(),
            meshes: scene.meshes.clone(),
            cell0: scene.periodic.filter(|c| c.deforms()),
            periodic: scene.periodic,
            stages,
            encoder: None,
            pending: 0,
            step: 0,
            dt: scene.dt,
            dt_crit: scene.dt_crit,
            gravity: scene.gravity,
            mass: s.iter().map(|b| b.mass).collect(),
            // A member's kinetic energy with its own mass (its inertial mass is the clump's, for the dashpots):
            // the members' energies sum to the clump's.
            inertial_mass: s
                .iter()
                .enumerate()
                .map(|(i, b)| if member(i) { b.mass } else { b.inertial_mass })
                .collect(),
            inertia: s.iter().map(|b| b.inertia).collect(),
            fixed: s.iter().map(|b| b.fixed).collect(),
            checked: 0,
            replays: 0,
            profiler: None,
            bonds: None,
            later_bonds: None,
            bond_standin,
            clumps: None,
            servo: None,
            changes: (!scene.changes.is_empty())
                .then(|| (std::sync::Arc::new(scene.clone()), scene.changes.clone())),
        };
        if features.servo {
            // Servo walls, then force-controlled meshes (as n_walls + mesh).
            let walls: Vec<usize> = (0..scene.walls.len())
                .filter(|&k| scene.walls[k].servo.is_some())
                .chain(
                    (0..scene.meshes.len())
                        .filter(|&m| scene.meshes[m].servo.is_some())
                        .map(|m| scene.walls.len() + m),
                )
                .collect();
            let rows: Vec<[f64; 4]> = walls
                .iter()
                .filter_map(|&k| match k.checked_sub(scene.walls.len()) {
                    None => layout::servo_rows(scene, k),
                    Some(m) => layout::mesh_servo_rows(scene, m),
                })
                .flatten()
                .collect();
            let dev = &engine.ctx.device;
            let state = buffer_init(dev, "servo", &precision.pack(&rows));
            let stage = servo::stage(dev, features, record.pairs)?;
            let group = Self::servo_group(&engine, &stage, &state);
            engine.servo = Some(Servo {
                stage,
                group,
                state,
                count: walls.len() as u32,
                walls,
            });
        }
        if !scene.clumps.is_empty() {
            let dev = &engine.ctx.device;
            let (first, offsets) = clumps::members(&scene.clumps);
            let rows: Vec<[f64; 4]> = scene
                .clumps
                .iter()
                .flat_map(|c| layout::clump_rows(c, &hi))
                .collect();
            let state = buffer_init(dev, "clump_state", &precision.pack(&rows));
            let first = buffer_init(dev, "clump_first", bytemuck::cast_slice(&first));
            let offsets = buffer_init(dev, "clump_offsets", &precision.pack(&offsets));
            let stage = clumps::stage(dev, features)?;
            let s = &engine.spheres;
            let group = stage.bind(
                dev,
                &[
                    &engine.params_buf,
                    &s.pos,
                    &s.pos_lo,
                    &s.vel,
                    &s.spin,
                    &s.force,
                    &s.torque,
                    &s.applied,
                    &state,
                    &first,
                    &offsets,
                    &engine.status,
                ],
            );
            engine.clumps = Some(Clumps {
                stage,
                group,
                state,
                buffers: [first, offsets],
                count: scene.clumps.len() as u32,
            });
        }
        if !scene.bonds.is_empty() {
            let p: Vec<Vec3> = s.iter().map(|b| b.position).collect();
            let made: Vec<_> = scene
                .bonds
                .iter()
                .map(|b| (b.0, b.1, b.2, scene.bond_start(b, &p), true))
                .collect();
            engine.install_bonds(&made)?;
        }
        if !scene.bond_rules.is_empty() {
            engine.later_bonds =
                Some((std::sync::Arc::new(scene.clone()), scene.bond_rules.clone()));
        }
        // Pipelines and bind groups are validated as they are made: a refusal (a limit of this adapter, say) is
        // reported now instead of as silently wrong results later.
        if let Some(e) = engine.ctx.take_error() {
            return Err(GpuError::Validation(e));
        }
        Ok(engine)
    }

    /// Where the host announces its observations, the current step must have been announced (its diagnostics are
    /// written only then).
    fn require_observed(&self) -> Result<(), GpuError> {
        crate::engine::require_announced(self.announced, self.observed_step, self.step)
            .map_err(|e| GpuError::Readback(e.to_string()))
    }

    /// Which of the two velocity (and spin) buffers the current step's step one reads where fused: `vel` at even
    /// steps, `vel_next` at odd ones (the device runs the same steps as the host, a replay included); 0 unfused.
    fn parity(&self) -> usize {
        if self.features.fused {
            (self.step % 2) as usize
        } else {
            0
        }
    }

    /// The velocity and spin buffers of the current step: at t - dt/2 (what step one reads; at a step boundary the
    /// state) and at t + dt/2 (after step one).
    fn velocities(&self) -> ([&wgpu::Buffer; 2], [&wgpu::Buffer; 2]) {
        velocity_buffers(&self.spheres, self.features, self.parity())
    }

    /// Each sphere's diagnostics after step one (row i, `shaders/forces.wgsl`), where fused with the forces at rows
    /// n + i (the torques of a recorded step are in the record, `GpuParams::torque_row`).
    fn diag_buffer(&self) -> &wgpu::Buffer {
        if self.features.fused {
            &self.lists[BUILDING].partners
        } else {
            &self.spheres.diag
        }
    }

    /// The recording variant's record: the history buffer of the lists being built, which holds nothing between
    /// a commit and the next build (`Lists`).
    fn record_buffer(&self) -> &wgpu::Buffer {
        &self.lists[BUILDING].history
    }

    /// Rows of the record: one per list entry (pairs), then per sphere and wall slot (walls); where fused, the
    /// torques follow them (`GpuParams::torque_row`).
    fn record_rows(record: forces::Record, capacity: u32, sphere_walls: usize) -> u64 {
        let pairs = if record.pairs { capacity as u64 } else { 0 };
        pairs + if record.walls { sphere_walls as u64 } else { 0 }
    }

    /// Bytes of the record, the torques of a fused step one (a row per sphere; none without friction, where every
    /// torque is zero) included.
    fn record_size(
        record: forces::Record,
        capacity: u32,
        sphere_walls: usize,
        features: shader::Features,
        n: usize,
    ) -> u64 {
        let torques = if features.fused && features.friction {
            n as u64
        } else {
            0
        };
        features.precision.row()
            * (Self::record_rows(record, capacity, sphere_walls) + torques).max(1)
    }

    /// Lists of `capacity` entries; the history and partners buffers hold at least `[record, step one]` bytes (the
    /// record and what step one keeps, `step_one_bytes`, in the lists being built).
    fn lists(
        device: &wgpu::Device,
        n: usize,
        capacity: u32,
        features: shader::Features,
        [record_bytes, step_one_bytes]: [u64; 2],
    ) -> Lists {
        Lists {
            ranges: buffer(device, "ranges", (8 * n as u64).max(MIN_BUFFER)),
            partners: buffer(
                device,
                "partners",
                (4 * capacity as u64)
                    .max(step_one_bytes)
                    .max(MIN_BUFFER)
                    .next_multiple_of(features.precision.row()),
            ),
            // Shear history exists only with friction (three words per entry, six with rolling resistance);
            // otherwise a stand-in fills the binding.
            history: buffer(
                device,
                "history",
                // Whole rows, so that the buffer also binds as an array of vec4 (the record).
                (features.pair_history_bytes() * capacity as u64)
                    .max(record_bytes)
                    .max(MIN_BUFFER)
                    .next_multiple_of(features.precision.row()),
            ),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn make_groups(
        device: &wgpu::Device,
        st: &Stages,
        params: &wgpu::Buffer,
        s: &SphereBuffers,
        cell_count: &wgpu::Buffer,
        cell_start: &wgpu::Buffer,
        lists: &[Lists; 2],
        built: &wgpu::Buffer,
        status: &wgpu::Buffer,
        wall_history: &wgpu::Buffer,
        tables: &wgpu::Buffer,
        [bond_offsets, bond_partners, bond_state]: [&wgpu::Buffer; 3],
        cells: u32,
        features: shader::Features,
    ) -> Groups {
        let contacts = {
            let (new, old) = (&lists[BUILDING], &lists[IN_USE]);
            st.contacts.bind(
                device,
                &[
                    params,
                    &s.pos,
                    cell_start,
                    &s.sorted,
                    &new.ranges,
                    &new.partners,
                    &new.history,
                    &old.ranges,
                    &old.partners,
                    &old.history,
                    status,
                    &s.pos_lo,
                    &s.clump_of,
                    bond_offsets,
                    bond_partners,
                    bond_state,
                    built,
                ],
            )
        };
        // Parity p: the velocities and spins step one reads and the ones it leaves (`velocity_buffers`).
        let forces = |p: usize| {
            let l = &lists[IN_USE];
            let ([vel, spin], [vel_next, spin_next]) = velocity_buffers(s, features, p);
            // Fused, the diagnostics and forces go to the lists being built, force and torque are the next
            // velocities and spins (without friction a stand-in: the spins never change).
            let (out_a, out_b, diag) = if features.fused {
                let spin_next = if features.friction {
                    spin_next
                } else {
                    &s.spin_next
                };
                (vel_next, spin_next, &lists[BUILDING].partners)
            } else {
                (&s.force, &s.torque, &s.diag)
            };
            st.forces.bind(
                device,
                &[
                    params,
                    &s.pos,
                    vel,
                    spin,
                    &s.props,
                    &s.material,
                    tables,
                    &lists[BUILDING].history,
                    &l.ranges,
                    &l.partners,
                    &l.history,
                    wall_history,
                    out_a,
                    out_b,
                    diag,
                    status,
                    &s.pos_lo,
                ],
            )
        };
        // Step two reads the velocities step one left.
        let integrate = |p: usize| {
            let (_, [vel, spin]) = velocity_buffers(s, features, p);
            st.integrate.bind(
                device,
                &[
                    params,
                    &s.pos,
                    vel,
                    spin,
                    &lists[BUILDING].partners,
                    &s.force,
                    &s.torque,
                    &s.props,
                    &s.material,
                    status,
                    &s.pos_lo,
                    &s.applied,
                    &s.image,
                    tables,
                    built,
                ],
            )
        };
        Groups {
            hash: st.hash.bind(
                device,
                &[params, &s.pos, cell_count, cell_start, &s.sorted, status],
            ),
            cell_scan: ScanPlan::new(
                device,
                &st.scan,
                cell_count,
                cell_start,
                cells + 1,
                status,
                true,
            ),
            contacts,
            forces: [forces(0), forces(1)],
            integrate: [integrate(0), integrate(1)],
        }
    }

    fn servo_group(&self, stage: &Stage, state: &wgpu::Buffer) -> wgpu::BindGroup {
        let s = &self.spheres;
        stage.bind(
            &self.ctx.device,
            &[
                &self.params_buf,
                &s.pos,
                &s.pos_lo,
                &s.material,
                &self.tables,
                self.record_buffer(),
                state,
                &self.status,
                &s.props,
            ],
        )
    }

    fn rebuild_groups(&mut self) {
        let standin = &self.bond_standin;
        let bond_lists = match &self.bonds {
            Some(b) => [&b.buffers[0], &b.buffers[1], &b.state],
            None => [standin; 3],
        };
        self.groups = Self::make_groups(
            &self.ctx.device,
            &self.stages,
            &self.params_buf,
            &self.spheres,
            &self.cell_count,
            &self.cell_start,
            &self.lists,
            &self.built,
            &self.status,
            &self.wall_history,
            &self.tables,
            bond_lists,
            self.cells,
            self.features,
        );
        if let Some(v) = &self.servo {
            let group = self.servo_group(&v.stage, &v.state);
            if let Some(v) = &mut self.servo {
                v.group = group;
            }
        }
        if let Some(b) = &mut self.bonds {
            let [offsets, partners, laws] = &b.buffers;
            b.group = Self::bond_group(
                &self.ctx.device,
                &b.stage,
                &self.params_buf,
                &self.spheres,
                [offsets, partners, laws, &b.state, &b.diag, &self.status],
            );
        }
    }

    /// Make the bond lists, their stage and buffers from `made` (i < j, law, state, intact), and rebind what
    /// reads them.
    #[allow(clippy::type_complexity)]
    fn install_bonds(
        &mut self,
        made: &[(
            u32,
            u32,
            crate::physics::bond::BondLaw,
            crate::physics::bond::BondState,
            bool,
        )],
    ) -> Result<(), GpuError> {
        let precision = self.features.precision;
        let l = bonds::lists(self.n as usize, made);
        self.install_bond_bytes([
            bytemuck::cast_slice(&l.offsets),
            bytemuck::cast_slice(&l.partners),
            &precision.pack(&l.laws),
            &precision.pack(&l.states),
        ])
    }

    /// `install_bonds` from the buffers' bytes (offsets, partners, laws, state), as a checkpoint holds them.
    fn install_bond_bytes(
        &mut self,
        [offsets, partners, laws, state]: [&[u8]; 4],
    ) -> Result<(), GpuError> {
        let precision = self.features.precision;
        let dev = &self.ctx.device;
        let offsets = buffer_init(dev, "bond_offsets", offsets);
        let partners = buffer_init(dev, "bond_partners", partners);
        let law_buf = buffer_init(dev, "bond_laws", laws);
        let state = buffer_init(dev, "bond_state", state);
        let diag = buffer(dev, "bond_diag", precision.row() * self.n as u64);
        let stage = match self.bonds.take() {
            Some(b) => b.stage,
            None => bonds::stage(dev, self.features)?,
        };
        let group = Self::bond_group(
            dev,
            &stage,
            &self.params_buf,
            &self.spheres,
            [&offsets, &partners, &law_buf, &state, &diag, &self.status],
        );
        self.bonds = Some(Bonds {
            stage,
            group,
            buffers: [offsets, partners, law_buf],
            state,
            diag,
        });
        self.rebuild_groups();
        // Pairs glued by a contact bond are not listed: the lists are built again with the new bonds.
        self.build_lists_now();
        Ok(())
    }

    /// Continue from a checkpoint of the CPU reference (its state at the start of step `st.step`, in the scene's
    /// numbering): the positions (split into hi + lo), the velocities and spins at t - dt/2, the periods crossed,
    /// and with friction each contact's shear (and rolling moment) as a HELD entry of the lists in use and each
    /// wall contact's in a wall slot, which the build at this step carries as it carries its own. Scenes with
    /// clumps, bonds, servo walls or mesh contacts are refused (their device state has no CPU counterpart here).
    fn restore_cpu_state(&mut self, st: &crate::engine::CpuState) -> Result<(), String> {
        let n = self.n as usize;
        let unsupported = [
            (self.clumps.is_some() || !st.clumps.is_empty(), "clumps"),
            (
                self.bonds.is_some() || self.later_bonds.is_some() || !st.bonds.is_empty(),
                "bonds",
            ),
            (self.servo.is_some(), "servo walls"),
            (!st.mesh_contacts.is_empty(), "mesh contacts"),
        ];
        if let Some((_, what)) = unsupported.iter().find(|(has, _)| *has) {
            return Err(format!(
                "the checkpoint was written by the CPU engine, and the GPU engine resumes a CPU checkpoint only \
                 for scenes without clumps, bonds, servo walls or mesh contacts (this one has {what}); resume it \
                 with --backend cpu"
            ));
        }
        st.check_against(n, self.n_walls, 0)?;
        if !st.image.is_empty() && st.image.len() != n {
            return Err(format!(
                "the checkpoint holds the periods crossed of {} spheres, the scene has {n}",
                st.image.len()
            ));
        }
        if st.contacts.iter().any(|c| c.0 >= c.1) {
            return Err("a contact's pair is not in order (the lower id first)".into());
        }
        let rolling = self.features.rolling;
        let moments = st.contacts.len() + st.wall_contacts.len();
        if rolling && !st.rolling.is_empty() && st.rolling.len() != moments {
            return Err(format!(
                "the checkpoint holds {} rolling moments for {moments} contacts",
                st.rolling.len()
            ));
        }
        let moment = |k: usize| st.rolling.get(k).copied().unwrap_or([0.0; 3]);
        // Each sphere's wall contacts, which take its first slots (grown below where a sphere has more).
        let mut slots = vec![0usize; n];
        for c in &st.wall_contacts {
            slots[c.0 as usize] += 1;
        }
        let most = slots.iter().copied().max().unwrap_or(0);
        if self.features.friction && most > MAX_WALL_SLOTS.min(self.n_walls) {
            return Err(format!(
                "a sphere of the checkpoint touches {most} plane walls, more than the GPU's {} slots",
                MAX_WALL_SLOTS.min(self.n_walls)
            ));
        }
        self.submit();
        self.step = st.step;
        let precision = self.features.precision;
        let gpu = |e: GpuError| e.to_string();

        // The sphere state, keeping each row's w (radius, inverse mass, inverse inertia) as the scene gave it.
        let ([vel, spin], _) = self.velocities();
        let (vel, spin, pos) = (vel.clone(), spin.clone(), self.spheres.pos.clone());
        let raw = self.read(&[&pos, &vel, &spin]).map_err(gpu)?;
        let rows = |k: usize, values: &[[f64; 3]]| -> Vec<[f64; 4]> {
            precision
                .unpack(&raw[k])
                .iter()
                .zip(values)
                .map(|(r, v)| [v[0], v[1], v[2], r[3]])
                .collect()
        };
        let hi = |x: f64| precision.high_part(x);
        let pos_rows = rows(0, &st.position);
        let hi_rows: Vec<[f64; 4]> = pos_rows
            .iter()
            .map(|r| [hi(r[0]), hi(r[1]), hi(r[2]), r[3]])
            .collect();
        let lo_rows: Vec<[f64; 4]> = pos_rows
            .iter()
            .map(|r| [r[0] - hi(r[0]), r[1] - hi(r[1]), r[2] - hi(r[2]), 0.0])
            .collect();
        let queue = &self.ctx.queue;
        queue.write_buffer(&pos, 0, &precision.pack(&hi_rows));
        queue.write_buffer(&self.spheres.pos_lo, 0, &precision.pack(&lo_rows));
        queue.write_buffer(&vel, 0, &precision.pack(&rows(1, &st.velocity)));
        queue.write_buffer(&spin, 0, &precision.pack(&rows(2, &st.spin)));
        if self.periodic.is_some() {
            let image: Vec<[i32; 4]> = (0..n)
                .map(|i| st.image.get(i).map_or([0; 4], |m| [m[0], m[1], m[2], 0]))
                .collect();
            queue.write_buffer(&self.spheres.image, 0, bytemuck::cast_slice(&image));
        }

        // The contacts' history: the lists in use hold each contact twice (once in each sphere's list, sorted by
        // partner), HELD, with the pair's shear (body i the lower id, as `forces` keeps it).
        let mut ranges = vec![0u32; 2 * n];
        if self.features.friction {
            let mut lists: Vec<Vec<(u32, usize)>> = vec![Vec::new(); n];
            for (k, c) in st.contacts.iter().enumerate() {
                lists[c.0 as usize].push((c.1, k));
                lists[c.1 as usize].push((c.0, k));
            }
            let entries = 2 * st.contacts.len();
            if entries as u64 > self.params.capacity as u64 {
                let entries = u32::try_from(entries).map_err(|_| {
                    format!("the checkpoint's {entries} list entries exceed the GPU's lists")
                })?;
                self.grow(entries);
            }
            let words = 3 * self.features.history_rows() as usize;
            let mut partners = Vec::with_capacity(entries);
            let mut history = Vec::with_capacity(words * entries);
            for (i, list) in lists.iter_mut().enumerate() {
                list.sort_unstable();
                ranges[2 * i] = partners.len() as u32;
                ranges[2 * i + 1] = list.len() as u32;
                for &(j, k) in list.iter() {
                    partners.push(j | HELD);
                    history.extend(st.contacts[k].2);
                    if rolling {
                        history.extend(moment(k));
                    }
                }
            }
            let l = &self.lists[IN_USE];
            if !partners.is_empty() {
                self.ctx
                    .queue
                    .write_buffer(&l.partners, 0, bytemuck::cast_slice(&partners));
                self.ctx
                    .queue
                    .write_buffer(&l.history, 0, &precision.pack_scalars(&history));
            }
            // The wall contacts in each sphere's first slots, in the order the checkpoint lists them.
            if most > self.params.wall_slots as usize {
                self.set_wall_slots(most).map_err(gpu)?;
            }
            let per = self.params.wall_slots as usize;
            let history_rows = self.features.history_rows() as usize;
            let total = (self.wall_history.size() / precision.row()) as usize;
            let mut wall_rows = vec![[0.0; 4]; total];
            slots.fill(0);
            for (m, c) in st.wall_contacts.iter().enumerate() {
                let i = c.0 as usize;
                let row = history_rows * (i * per + slots[i]);
                slots[i] += 1;
                wall_rows[row] = [c.2[0], c.2[1], c.2[2], (c.1 + 1) as f64];
                if rolling {
                    let r = moment(st.contacts.len() + m);
                    wall_rows[row + 1] = [r[0], r[1], r[2], 0.0];
                }
            }
            self.ctx
                .queue
                .write_buffer(&self.wall_history, 0, &precision.pack(&wall_rows));
        }
        self.ctx
            .queue
            .write_buffer(&self.lists[IN_USE].ranges, 0, bytemuck::cast_slice(&ranges));
        let status = GpuStatus {
            step: st.step as u32,
            ..GpuStatus::default()
        };
        self.ctx
            .queue
            .write_buffer(&self.status, 0, bytemuck::bytes_of(&status));
        self.resume_here()
    }

    /// After a restored state: the lists built at this step (the positions of the last build are not in a
    /// checkpoint), the material changes of the scene applied as of this step, the status checked from here.
    fn resume_here(&mut self) -> Result<(), String> {
        self.build_lists_now();
        if let Some((scene, pending)) = &mut self.changes {
            *pending = scene.changes.clone();
            self.apply_changes().map_err(|e| e.to_string())?;
        }
        self.checked = self.step;
        Ok(())
    }

    /// Mark the current step for a list build, after the host changed what the lists depend on (the bonds, a
    /// restored state). Builds never change results (`shaders/contacts.wgsl`), only what a step costs.
    fn build_lists_now(&mut self) {
        self.submit();
        self.ctx.queue.write_buffer(
            &self.status,
            std::mem::offset_of!(GpuStatus, rebuild_at) as u64,
            bytemuck::bytes_of(&(self.step as u32)),
        );
    }

    /// At a `[[bonds]]` table's step: read the positions and the bonds so far back, add the table's bonds
    /// (pairs already bonded keep theirs) and install the lists. One round trip per table.
    /// Rewrite the law rows of the tables for the materials `[[changes]]` give at the current step (the work
    /// queued so far runs first: it used the old laws).
    fn apply_changes(&mut self) -> Result<(), GpuError> {
        // Steps since the last check may have overflowed their lists: redo them first, so that no redone step
        // would run with the new laws.
        self.check(false)?;
        let Some((scene, pending)) = &mut self.changes else {
            return Ok(());
        };
        let step = self.step;
        pending.retain(|c| c.step > step);
        let (pairs, walls, meshes) = scene.law_tables(&scene.materials_at(step));
        let rows: Vec<[f64; 4]> = pairs
            .iter()
            .chain(&walls)
            .chain(&meshes)
            .flat_map(layout::law_rows)
            .collect();
        self.submit();
        let bytes = self.features.precision.pack(&rows);
        self.ctx.queue.write_buffer(&self.tables, 0, &bytes);
        Ok(())
    }

    fn apply_bond_rules(&mut self) -> Result<(), GpuError> {
        let Some((scene, rules)) = self.later_bonds.take() else {
            return Ok(());
        };
        let (due, rest): (Vec<_>, Vec<_>) = rules.into_iter().partition(|r| r.step <= self.step);
        if due.is_empty() {
            self.later_bonds = Some((scene, rest));
            return Ok(());
        }
        self.check(false)?;
        let s = &self.spheres;
        let (pos, pos_lo) = (s.pos.clone(), s.pos_lo.clone());
        let mut bufs = vec![&pos, &pos_lo];
        let old = self.bonds.as_ref().map(|b| {
            (
                b.buffers[0].clone(),
                b.buffers[1].clone(),
                b.buffers[2].clone(),
                b.state.clone(),
            )
        });
        if let Some(o) = &old {
            bufs.extend([&o.0, &o.1, &o.2, &o.3]);
        }
        let raw = self.read(&bufs)?;
        let precision = self.features.precision;
        let (hi, lo) = (precision.unpack(&raw[0]), precision.unpack(&raw[1]));
        let v3 = |a: &[f64; 4]| Vec3::new(a[0], a[1], a[2]);
        let p: Vec<Vec3> = (0..self.n as usize)
            .map(|i| v3(&hi[i]) + v3(&lo[i]))
            .collect();
        // The bonds so far, from the entry of their lower sphere.
        let mut all: std::collections::BTreeMap<(u32, u32), _> = Default::default();
        if old.is_some() {
            let offsets: &[u32] = bytemuck::cast_slice(&raw[2]);
            let partners: &[u32] = bytemuck::cast_slice(&raw[3]);
            let (laws, states) = (precision.unpack(&raw[4]), precision.unpack(&raw[5]));
            for i in 0..self.n as usize {
                for k in offsets[i] as usize..offsets[i + 1] as usize {
                    let j = partners[k] & !bonds::CONTACT_BOND;
                    if j as usize <= i {
                        continue;
                    }
                    let (a, b) = (laws[2 * k], laws[2 * k + 1]);
                    let law = crate::physics::bond::BondLaw {
                        kind: if b[2] > 0.5 {
                            crate::physics::bond::BondKind::Contact
                        } else {
                            crate::physics::bond::BondKind::Parallel
                        },
                        kn: a[0],
                        ks: a[1],
                        tensile_strength: a[2],
                        shear_strength: a[3],
                        radius_multiplier: b[0],
                        thickness: b[1],
                    };
                    let (s0, s1) = (states[2 * k], states[2 * k + 1]);
                    let state = crate::physics::bond::BondState {
                        normal: s0[3],
                        shear: v3(&s0),
                        moment: v3(&s1),
                    };
                    all.insert((i as u32, j), (law, state, s1[3] > 0.5));
                }
            }
        }
        for rule in &due {
            for b in scene.bonds_by_rule(rule, &p) {
                all.entry((b.0, b.1))
                    .or_insert_with(|| (b.2, scene.bond_start(&b, &p), true));
            }
        }
        let made: Vec<_> = all
            .into_iter()
            .map(|((i, j), (law, st, intact))| (i, j, law, st, intact))
            .collect();
        self.install_bonds(&made)?;
        if !rest.is_empty() {
            self.later_bonds = Some((scene, rest));
        }
        Ok(())
    }

    /// The bind group of the `bonds` stage.
    fn bond_group(
        device: &wgpu::Device,
        stage: &Stage,
        params: &wgpu::Buffer,
        s: &SphereBuffers,
        [offsets, partners, laws, state, diag, status]: [&wgpu::Buffer; 6],
    ) -> wgpu::BindGroup {
        stage.bind(
            device,
            &[
                params, &s.pos, &s.pos_lo, &s.vel, &s.spin, offsets, partners, laws, state,
                &s.force, &s.torque, diag, status,
            ],
        )
    }

    /// The per-sphere and status buffers of the state at a step boundary, by name.
    fn core_state(&self) -> Vec<(&'static str, wgpu::Buffer)> {
        let s = &self.spheres;
        // At a step boundary the velocities step one reads next.
        let ([vel, spin], _) = self.velocities();
        let mut state = vec![
            ("pos", s.pos.clone()),
            ("pos_lo", s.pos_lo.clone()),
            ("vel", vel.clone()),
            ("spin", spin.clone()),
            ("image", s.image.clone()),
            ("wall_history", self.wall_history.clone()),
            ("status", self.status.clone()),
        ];
        if let Some(b) = &self.bonds {
            // The lists too: tables applied later in the run change them.
            state.extend([
                ("bond_offsets", b.buffers[0].clone()),
                ("bond_partners", b.buffers[1].clone()),
                ("bond_laws", b.buffers[2].clone()),
                ("bond_state", b.state.clone()),
            ]);
        }
        if let Some(c) = &self.clumps {
            state.push(("clump_state", c.state.clone()));
        }
        if let Some(v) = &self.servo {
            // The servo moves its walls in the tables.
            state.extend([("tables", self.tables.clone()), ("servo", v.state.clone())]);
        }
        state
    }

    fn encoder(&mut self) -> &mut wgpu::CommandEncoder {
        self.encoder.get_or_insert_with(|| {
            self.ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("steps"),
                })
        })
    }

    fn submit(&mut self) {
        if let Some(e) = self.encoder.take() {
            self.ctx.queue.submit([e.finish()]);
        }
        self.pending = 0;
    }

    /// Encode step one: hash, contacts, forces, velocities.
    /// A deforming cell: the cell at the current step in the parameters (period, lower corner, the grid over it,
    /// the flow and this step's remap), written after the work queued so far (which used the cell before).
    fn deform_params(&mut self) {
        let Some(start) = self.cell0 else {
            return;
        };
        let (t, dt) = (self.step as f64 * self.dt, self.dt);
        let cell = start.at(t);
        self.periodic = Some(cell);
        let split = |v: Vec3| {
            (
                [v.x as f32, v.y as f32, v.z as f32, 0.0],
                [f32_rest(v.x), f32_rest(v.y), f32_rest(v.z), 0.0],
            )
        };
        let p = &mut self.params;
        (p.period, p.period_lo) = split(cell.lengths());
        (p.cell_min, p.cell_min_lo) = split(cell.min);
        (p.cell_centre, p.cell_centre_lo) = split(0.5 * (cell.min + cell.max));
        for a in 0..3 {
            if cell.axes[a] {
                p.grid_origin[a] = cell.min[a] as f32;
                p.grid_inv[a] = (p.grid_dims[a] as f64 / (cell.max[a] - cell.min[a])) as f32;
                p.strain_rate[a] = start.strain_rate[a] as f32;
                p.remap[a] = (start.strain_rate[a] * dt).exp_m1() as f32;
            }
        }
        self.submit();
        self.ctx
            .queue
            .write_buffer(&self.params_buf, 0, bytemuck::bytes_of(&self.params));
    }

    fn encode_step_one(&mut self) {
        if self.cell0.is_some() {
            self.deform_params();
        }
        let (n, cells, p) = (self.n, self.cells, self.parity());
        if self.recording {
            self.recorded_step = Some(self.step);
        }
        let observed = !self.announced || self.observing || self.recording;
        if observed {
            self.observed_step = Some(self.step);
        }
        let enc = self.encoder.get_or_insert_with(|| {
            self.ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("steps"),
                })
        });
        let (st, g) = (&self.stages, &self.groups);
        // Every kernel of the list build (hash, cell scan, fill, commit) is dispatched every step and does its work
        // only at the steps the step before (`advance_positions`), the host or a breaking contact bond marks for
        // a rebuild.
        let hash_count = |pass: &mut wgpu::ComputePass<'_>| {
            st.hash.dispatch(pass, "hash_count", &g.hash, n, 64);
        };
        let variant = if self.recording && forces::recording_variant(self.features, self.record) {
            1
        } else if observed {
            0
        } else {
            forces::quiet_variant(self.features, self.record)
        };
        let cell_scan = |pass: &mut wgpu::ComputePass<'_>| g.cell_scan.encode(&st.scan, pass);
        let scatter = |pass: &mut wgpu::ComputePass<'_>| {
            st.hash.dispatch(pass, "hash_scatter", &g.hash, n, 64);
        };
        let sort = |pass: &mut wgpu::ComputePass<'_>| {
            st.hash
                .dispatch(pass, "hash_sort_cells", &g.hash, cells, 64);
        };
        let fill = |pass: &mut wgpu::ComputePass<'_>| {
            st.contacts
                .dispatch(pass, "contacts_fill", &g.contacts, n.max(1), 64);
        };
        let forces = |pass: &mut wgpu::ComputePass<'_>| {
            st.forces
                .dispatch_variant(pass, "forces", variant, &g.forces[p], n, 64);
        };
        let commit = |pass: &mut wgpu::ComputePass<'_>| {
            st.contacts
                .dispatch(pass, "contacts_commit", &g.contacts, n.max(1), 64);
        };
        let mut kernels: Vec<profile::Kernel<'_>> = vec![
            ("hash_count", &hash_count),
            ("scan (cells)", &cell_scan),
            ("hash_scatter", &scatter),
            ("hash_sort_cells", &sort),
            ("contacts_fill", &fill),
            ("contacts_commit", &commit),
            ("forces", &forces),
        ];
        // One workgroup per servo wall, then (all having read the walls where they were) the moves.
        let servo_walls = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(v) = &self.servo {
                v.stage
                    .dispatch(pass, "servo_walls", &v.group, 64 * v.count, 64);
            }
        };
        let servo_apply = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(v) = &self.servo {
                v.stage.dispatch(pass, "servo_apply", &v.group, v.count, 64);
            }
        };
        if self.servo.is_some() {
            kernels.push(("servo_walls", &servo_walls));
            kernels.push(("servo_apply", &servo_apply));
        }
        let bonds = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(b) = &self.bonds {
                b.stage.dispatch(pass, "bonds", &b.group, n, 64);
            }
        };
        if self.bonds.is_some() {
            kernels.push(("bonds", &bonds));
        }
        let velocities = |pass: &mut wgpu::ComputePass<'_>| {
            st.integrate
                .dispatch(pass, "integrate_velocities", &g.integrate[p], n, 64);
        };
        // Fused, `forces` has done it.
        if !self.features.fused {
            kernels.push(("integrate_velocities", &velocities));
        }
        let clump_velocities = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(c) = &self.clumps {
                c.stage
                    .dispatch(pass, "clump_velocities", &c.group, c.count, 64);
            }
        };
        if self.clumps.is_some() {
            kernels.push(("clump_velocities", &clump_velocities));
        }
        profile::encode(enc, "step one", &kernels, self.profiler.as_mut());
    }

    /// Encode step two: the clumps' members placed, every sphere's position (and, where it now is, the next step's
    /// list build and wall-slot guard), the device step counter.
    fn encode_step_two(&mut self) {
        let (n, p) = (self.n, self.parity());
        let enc = self.encoder.get_or_insert_with(|| {
            self.ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("steps"),
                })
        });
        let (st, g) = (&self.stages, &self.groups);
        let positions = |pass: &mut wgpu::ComputePass<'_>| {
            st.integrate
                .dispatch(pass, "advance_positions", &g.integrate[p], n.max(1), 64);
        };
        let clump_positions = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(c) = &self.clumps {
                c.stage
                    .dispatch(pass, "clump_positions", &c.group, c.count, 64);
            }
        };
        let step_end = |pass: &mut wgpu::ComputePass<'_>| {
            st.integrate
                .dispatch(pass, "step_end", &g.integrate[p], 1, 1);
        };
        let mut kernels: Vec<profile::Kernel<'_>> = Vec::new();
        if self.clumps.is_some() {
            kernels.push(("clump_positions", &clump_positions));
        }
        kernels.push(("advance_positions", &positions));
        kernels.push(("step_end", &step_end));
        profile::encode(enc, "integrate", &kernels, self.profiler.as_mut());
        self.step += 1;
        self.pending += 1;
    }

    /// Read buffers back (waits for the device).
    fn read(&mut self, buffers: &[&wgpu::Buffer]) -> Result<Vec<Vec<u8>>, GpuError> {
        let total: u64 = buffers.iter().map(|b| b.size()).sum();
        let staging = self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: total.max(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut offset = 0;
        let enc = self.encoder.get_or_insert_with(|| {
            self.ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("read"),
                })
        });
        for b in buffers {
            enc.copy_buffer_to_buffer(b, 0, &staging, offset, b.size());
            offset += b.size();
        }
        self.submit();
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        if let Some(e) = self.ctx.take_error() {
            return Err(GpuError::Validation(e));
        }
        let view = staging
            .get_mapped_range(..)
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let mut out = Vec::new();
        let mut offset = 0usize;
        for b in buffers {
            out.push(view[offset..offset + b.size() as usize].to_vec());
            offset += b.size() as usize;
        }
        drop(view);
        staging.unmap();
        Ok(out)
    }

    /// Check the contact lists. A list that overflowed froze the device at that step (`status.step`; every
    /// kernel since returned at once, `shaders/shared/status.wgsl`), so the state there is intact: grow the lists
    /// (keeping the half that step carries its history from), thaw the device and redo the steps up to where we
    /// were (`mid_step`: the current step's step one had been encoded too). No copy of the state is kept.
    fn check(&mut self, mid_step: bool) -> Result<(), GpuError> {
        loop {
            let status_buf = self.status.clone();
            let bytes = self.read(&[&status_buf])?;
            let status: GpuStatus =
                bytemuck::pod_read_unaligned(&bytes[0][..std::mem::size_of::<GpuStatus>()]);
            self.checked = self.step;
            self.builds = status.rebuilds as u64;
            if status.wall_slots_lost != 0 {
                return Err(GpuError::Validation(format!(
                    "by step {}: a sphere touched more plane walls than its {} wall-contact slots (step two's guard \
                     should have grown them first); its wall contacts were lost",
                    status.step, self.params.wall_slots
                )));
            }
            if status.overflow == 0 {
                return Ok(());
            }
            // The device counts steps in a u32: how far it stopped behind the host, modulo 2^32.
            let target = self.step;
            let behind = (target as u32).wrapping_sub(status.step) as u64;
            if behind > target {
                return Err(GpuError::Readback(format!(
                    "the device froze at step {}, after the host's step {target}",
                    status.step
                )));
            }
            let frozen = target - behind;
            // A list overflow (the step's fill needed more entries), a sphere about to reach more plane walls
            // than it has slots for (`step_end` froze the step), or both.
            if status.max_contacts > self.params.capacity {
                let needed = (status.max_contacts as u64 * 3 / 2 + 1024)
                    .max(2 * self.params.capacity as u64);
                let row = self.features.precision.row();
                let fits = self.ctx.limits.max_storage_buffer_binding_size / row;
                if status.max_contacts as u64 > fits {
                    return Err(GpuError::TooLarge {
                        what: "contact entries".into(),
                        needed: status.max_contacts as u64,
                        fits,
                        limit: format!("max_storage_buffer_binding_size / {row} B"),
                    });
                }
                self.grow(needed.min(fits) as u32);
            }
            if status.wall_slots_needed > self.params.wall_slots {
                self.grow_wall_slots(status.wall_slots_needed as usize)?;
            }
            // The step that overflowed is built again (a wall-slot freeze came before its build, if any).
            let thawed = GpuStatus {
                overflow: 0,
                rebuild_at: status.step,
                wall_slots_needed: 0,
                list_fill: 0,
                ..status
            };
            self.submit();
            self.ctx
                .queue
                .write_buffer(&self.status, 0, bytemuck::bytes_of(&thawed));
            self.step = frozen;
            let recording = std::mem::take(&mut self.recording);
            let observing = std::mem::take(&mut self.observing);
            while self.step < target {
                self.encode_step_one();
                self.encode_step_two();
                if self.pending >= SUBMIT_EVERY {
                    self.submit();
                }
            }
            (self.recording, self.observing) = (recording, observing);
            if mid_step {
                self.encode_step_one();
            }
            self.replays += 1;
        }
    }

    /// Record rows per sphere and wall slot in all (a row per plane-wall slot, two per mesh slot).
    fn sphere_wall_rows(&self) -> usize {
        let slots = if self.features.meshes { MESH_SLOTS } else { 0 };
        self.n as usize * (self.params.wall_slots as usize + 2 * slots)
    }

    /// Bytes of the record at `capacity` list entries and the current wall slots.
    fn record_bytes(&self, capacity: u32) -> u64 {
        Self::record_size(
            self.record,
            capacity,
            self.sphere_wall_rows(),
            self.features,
            self.n as usize,
        )
    }

    /// `GpuParams::torque_row` at the current capacity and wall slots.
    fn torque_row(&self) -> u32 {
        Self::record_rows(self.record, self.params.capacity, self.sphere_wall_rows()) as u32
    }

    /// At least `needed` plane-wall slots per sphere (at a frozen step boundary): the wall history laid out again
    /// with each sphere's slots where they were, the record (in the lists being built) sized to match.
    fn grow_wall_slots(&mut self, needed: usize) -> Result<(), GpuError> {
        let nw = self.n_walls;
        if needed > MAX_WALL_SLOTS && nw > MAX_WALL_SLOTS {
            return Err(too_many_walls(needed));
        }
        let new = needed
            .max(2 * self.params.wall_slots as usize)
            .min(nw)
            .min(MAX_WALL_SLOTS);
        self.set_wall_slots(new)
    }

    /// `new` plane-wall slots per sphere, each sphere's first ones kept where they were.
    fn set_wall_slots(&mut self, new: usize) -> Result<(), GpuError> {
        let old = self.params.wall_slots as usize;
        let kept = old.min(new);
        let n = self.n as usize;
        if self.features.friction {
            let history = self.wall_history.clone();
            let raw = self.read(&[&history])?;
            let row = (self.features.precision.row() * self.features.history_rows()) as usize;
            let mesh = if self.features.meshes { MESH_SLOTS } else { 0 };
            let mut bytes = vec![0u8; n * (new + mesh) * row];
            for i in 0..n {
                bytes[i * new * row..(i * new + kept) * row]
                    .copy_from_slice(&raw[0][i * old * row..(i * old + kept) * row]);
            }
            bytes[n * new * row..].copy_from_slice(&raw[0][n * old * row..n * (old + mesh) * row]);
            self.wall_history = buffer_init(&self.ctx.device, "wall_history", &bytes);
        }
        self.params.wall_slots = new as u32;
        self.params.torque_row = self.torque_row();
        self.submit();
        self.ctx
            .queue
            .write_buffer(&self.params_buf, 0, bytemuck::bytes_of(&self.params));
        let record = self.record_bytes(self.params.capacity);
        self.lists[BUILDING] = Self::lists(
            &self.ctx.device,
            n,
            self.params.capacity,
            self.features,
            [record, step_one_bytes(n, self.features)],
        );
        self.rebuild_groups();
        Ok(())
    }

    /// New lists of `capacity` entries, the ones in use holding what they held (the ones being built are all
    /// written by the next build).
    fn grow(&mut self, capacity: u32) {
        // The old lists as the work queued so far leaves them.
        self.submit();
        let device = &self.ctx.device;
        self.params.capacity = capacity;
        self.params.torque_row = self.torque_row();
        self.params_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&self.params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let record_bytes = self.record_bytes(capacity);
        let old = std::mem::replace(
            &mut self.lists,
            [
                Self::lists(device, self.n as usize, capacity, self.features, [0, 0]),
                Self::lists(
                    device,
                    self.n as usize,
                    capacity,
                    self.features,
                    [record_bytes, step_one_bytes(self.n as usize, self.features)],
                ),
            ],
        );
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("grow"),
        });
        let (from, to) = (&old[IN_USE], &self.lists[IN_USE]);
        for (a, b) in [
            (&from.ranges, &to.ranges),
            (&from.partners, &to.partners),
            (&from.history, &to.history),
        ] {
            enc.copy_buffer_to_buffer(a, 0, b, 0, a.size().min(b.size()));
        }
        self.ctx.queue.submit([enc.finish()]);
        self.rebuild_groups();
    }

    /// The buffers that make up the state at a step boundary, by name: the sphere state, wall history, status and
    /// the contact lists in use (their history).
    fn state_buffers(&self) -> (Vec<&'static str>, Vec<wgpu::Buffer>) {
        let old = &self.lists[IN_USE];
        let mut named = self.core_state();
        named.extend([
            ("ranges", old.ranges.clone()),
            ("partners", old.partners.clone()),
            ("history", old.history.clone()),
        ]);
        named.into_iter().unzip()
    }

    /// Compute dispatches per step: nine kernels (eight where `forces` does step one) plus the cells' prefix sum (the
    /// list build's dispatched every step).
    pub fn dispatches_per_step(&self) -> u32 {
        9 - u32::from(self.features.fused)
            + self.groups.cell_scan.dispatches()
            + u32::from(self.bonds.is_some())
            + 2 * u32::from(self.clumps.is_some())
            + 2 * u32::from(self.servo.is_some())
    }

    /// The stages built only for scenes that need them ("bonds", "clumps", "servo"), and the bytes of the per-sphere
    /// buffers they add to the core stages (the clump ids `contacts` reads; a one-row stand-in without clumps).
    pub fn optional_stages(&self) -> (Vec<&'static str>, u64) {
        let mut v = Vec::new();
        if self.bonds.is_some() {
            v.push("bonds");
        }
        if self.clumps.is_some() {
            v.push("clumps");
        }
        if self.servo.is_some() {
            v.push("servo");
        }
        (v, self.spheres.clump_of.size())
    }

    /// Device memory of the engine's buffers [bytes].
    pub fn memory_bytes(&self) -> u64 {
        let s = &self.spheres;
        let mut total = 0;
        for b in s.all() {
            total += b.size();
        }
        total += self.cell_count.size()
            + self.cell_start.size()
            + self.built.size()
            + self.wall_history.size()
            + self.tables.size();
        for l in &self.lists {
            total += l.ranges.size() + l.partners.size() + l.history.size();
        }
        if let Some(b) = &self.bonds {
            total +=
                b.state.size() + b.diag.size() + b.buffers.iter().map(|x| x.size()).sum::<u64>();
        }
        if let Some(c) = &self.clumps {
            total += c.state.size() + c.buffers.iter().map(|x| x.size()).sum::<u64>();
        }
        if let Some(v) = &self.servo {
            total += v.state.size();
        }
        total
    }

    /// Raw read-back of the stage outputs after the last step one, for the stage-twin tests.
    pub fn read_lists(&mut self) -> Result<StageOutputs, GpuError> {
        let l = &self.lists[IN_USE];
        let bufs = [
            self.cell_start.clone(),
            self.spheres.sorted.clone(),
            l.ranges.clone(),
            l.partners.clone(),
        ];
        let refs: Vec<&wgpu::Buffer> = bufs.iter().collect();
        let raw = self.read(&refs)?;
        let u = |b: &Vec<u8>, len: usize| -> Vec<u32> {
            bytemuck::cast_slice::<u8, u32>(b)
                .iter()
                .take(len)
                .copied()
                .collect()
        };
        let n = self.n as usize;
        let all = bytemuck::cast_slice::<u8, u32>(&raw[3]);
        let mut offsets = vec![0];
        let mut partners = Vec::new();
        for r in list_ranges(&raw[2], n, all.len())? {
            partners.extend(all[r].iter().map(|p| p & !HELD));
            offsets.push(partners.len() as u32);
        }
        let (cell_start, mut sorted) = (u(&raw[0], self.cells as usize + 1), u(&raw[1], 2 * n));
        let keys = sorted.split_off(n.min(sorted.len()));
        Ok(StageOutputs {
            cell_of: hash::cells_from_sorted(&cell_start, &sorted),
            cell_start,
            sorted,
            keys,
            partners,
            offsets,
        })
    }

    /// The contacts of the current step with the forces the recording variant kept (sphere pairs when the
    /// scene's outputs need them, wall contacts when it has walls); geometry from the f64 positions.
    /// Each wall's pose at the current step (after its step one): as prescribed, and for a servo wall with the
    /// displacement and velocity its servo gave this step, from the servo state's bytes (`servo_state`).
    fn wall_poses(&self, servo_state: &[u8]) -> Vec<crate::physics::motion::WallPose> {
        let time = self.step as f64 * self.dt;
        let mut poses: Vec<_> = self.walls.iter().map(|w| w.pose(time)).collect();
        if let Some(v) = &self.servo {
            let rows = self.features.precision.unpack(servo_state);
            for (j, &k) in v.walls.iter().enumerate() {
                if k >= self.walls.len() {
                    continue;
                }
                let st = rows[layout::SERVO_ROWS * j + 5];
                // The state holds the next step's displacement; this step's is one step of velocity back.
                let offset = st[0] + st[1] - st[2] * self.dt;
                let w = &self.walls[k];
                let mut p = crate::physics::motion::wall_pose(
                    &w.motion,
                    w.point + w.normal * offset,
                    w.normal,
                    time,
                );
                p.velocity += w.normal * st[3];
                poses[k] = p;
            }
        }
        poses
    }

    /// Each mesh's displacement at the current step: as prescribed, plus a force control's along its axis (from
    /// the servo state's bytes, as `wall_poses`).
    fn mesh_shifts(&self, servo_state: &[u8]) -> Vec<Vec3> {
        let time = self.step as f64 * self.dt;
        let mut out: Vec<Vec3> = self
            .meshes
            .iter()
            .map(|m| m.pose(time).0.centre - m.motion.pivot)
            .collect();
        if let Some(v) = &self.servo {
            let rows = self.features.precision.unpack(servo_state);
            for (j, &k) in v.walls.iter().enumerate() {
                let Some(m) = k.checked_sub(self.walls.len()) else {
                    continue;
                };
                let st = rows[layout::SERVO_ROWS * j + 5];
                if let Some(s) = self.meshes[m].servo {
                    out[m] += s.axis * (st[0] + st[1] - st[2] * self.dt);
                }
            }
        }
        out
    }

    pub fn contacts(&mut self) -> Result<Vec<ContactRow>, GpuError> {
        self.check(true)?;
        if self.recorded_step != Some(self.step) {
            return Err(GpuError::Readback(format!(
                "step {}: per-contact forces were not recorded (record_next_step before step one)",
                self.step
            )));
        }
        let l = &self.lists[IN_USE];
        let bufs = [
            self.spheres.pos.clone(),
            self.spheres.pos_lo.clone(),
            l.ranges.clone(),
            l.partners.clone(),
            self.record_buffer().clone(),
            self.servo
                .as_ref()
                .map_or(self.status.clone(), |v| v.state.clone()),
        ];
        let refs: Vec<&wgpu::Buffer> = bufs.iter().collect();
        let raw = self.read(&refs)?;
        let q = |k: usize| self.features.precision.unpack(&raw[k]);
        let u = |k: usize| -> &[u32] { bytemuck::cast_slice::<u8, u32>(&raw[k]) };
        let (pos, pos_lo, partners, record) = (q(0), q(1), u(3), q(4));
        let ranges = list_ranges(&raw[2], self.n as usize, partners.len())?;
        let wall_base = if self.record.pairs {
            self.params.capacity as usize
        } else {
            0
        };
        let v3 = |a: &[f64; 4]| Vec3::new(a[0], a[1], a[2]);
        let n = self.n as usize;
        let position = |i: usize| v3(&pos[i]) + v3(&pos_lo[i]);
        let radius = |i: usize| pos[i][3];
        let mut rows = Vec::new();
        if self.record.pairs {
            for (i, range) in ranges.iter().enumerate() {
                for k in range.clone() {
                    let j = (partners[k] & !HELD) as usize;
                    // Each pair once; entries within the skin but not touching are marked w = -1.
                    if j <= i || record[k][3] < 0.0 {
                        continue;
                    }
                    let d = position(j) - position(i);
                    let d = self.periodic.map_or(d, |c| c.min_image(d));
                    let dist = d.norm();
                    let normal = d / dist;
                    let overlap = radius(i) + radius(j) - dist;
                    rows.push(ContactRow {
                        i: i as u32,
                        partner: Partner::Sphere(j as u32),
                        point: position(i) + normal * (radius(i) - 0.5 * overlap),
                        normal,
                        overlap,
                        force: v3(&record[k]),
                        sliding: record[k][3] > 0.5,
                    });
                }
            }
        }
        if self.record.walls {
            let poses = self.wall_poses(&raw[5]);
            let slots = self.params.wall_slots as usize;
            for i in 0..n {
                // Each slot's code: 0 empty, else 1 + sliding + 2 wall; listed in wall order.
                let mut held: Vec<(usize, [f64; 4])> = record
                    [wall_base + i * slots..wall_base + (i + 1) * slots]
                    .iter()
                    .filter(|out| out[3] > 0.5)
                    .map(|out| ((out[3] as usize - 1) / 2, *out))
                    .collect();
                held.sort_by_key(|h| h.0);
                for (w, out) in held {
                    let pose = poses[w];
                    let normal = pose.normal;
                    let overlap = radius(i) - (position(i) - pose.point).dot(&normal);
                    rows.push(ContactRow {
                        i: i as u32,
                        partner: Partner::Wall(w as u32),
                        point: position(i) - normal * (radius(i) - 0.5 * overlap),
                        normal,
                        overlap,
                        force: v3(&out),
                        sliding: (out[3] as usize - 1) % 2 == 1,
                    });
                }
            }
        }
        if self.features.meshes {
            let base = wall_base + n * self.params.wall_slots as usize;
            for i in 0..n {
                for slot in 0..MESH_SLOTS {
                    let k = base + 2 * (i * MESH_SLOTS + slot);
                    let (out, geo) = (record[k], record[k + 1]);
                    if out[3] < 0.5 {
                        continue;
                    }
                    let code = out[3] as u32 - 1;
                    let normal = v3(&geo);
                    rows.push(ContactRow {
                        i: i as u32,
                        partner: Partner::Mesh(code / 2),
                        point: position(i) - normal * (radius(i) - 0.5 * geo[3]),
                        normal,
                        overlap: geo[3],
                        force: v3(&out),
                        sliding: code % 2 == 1,
                    });
                }
            }
        }
        Ok(rows)
    }

    /// The features the device was created with.
    pub fn device_features(&self) -> wgpu::Features {
        self.ctx.device.features()
    }

    /// GPU time per kernel [ns per step], stamped over the next `steps` steps (each kernel in a compute pass of its
    /// own); None where the adapter has no timestamp queries. Copies, clears and the gaps between passes are not in
    /// the stamps, so the kernels' sum is below a step's wall-clock time.
    pub fn stage_times(&mut self, steps: u32) -> Result<Option<Vec<(String, f64)>>, GpuError> {
        let timestamps = wgpu::Features::TIMESTAMP_QUERY;
        if steps == 0 || !self.ctx.device.features().contains(timestamps) {
            return Ok(None);
        }
        self.submit();
        self.profiler = Some(profile::Profiler::new(&self.ctx.device));
        for _ in 0..steps {
            Engine::step_one(self).map_err(|e| GpuError::Readback(e.to_string()))?;
            Engine::step_two(self);
        }
        let Some(profiler) = self.profiler.take() else {
            return Ok(None);
        };
        profiler.resolve(self.encoder());
        let stamps = self.read(&[&profiler.resolve])?;
        let period = self.ctx.queue.get_timestamp_period() as f64;
        Ok(Some(
            profiler
                .times(&stamps[0], period)
                .into_iter()
                .map(|(k, ns)| (k, ns / steps as f64))
                .collect(),
        ))
    }

    /// The traffic of the current step (after step one), counted per kernel, and its floor
    /// (`gpu::traffic`): the list sizes and the cell populations the contact search visits are read back.
    pub fn traffic(
        &mut self,
        builds_per_step: f64,
    ) -> Result<(Vec<crate::engine::KernelTraffic>, u64), GpuError> {
        self.require_observed()?;
        let out = self.read_lists()?;
        let diag = self.diag_buffer().clone();
        let diag = self.features.precision.unpack(&self.read(&[&diag])?[0]);
        // Directed sphere contacts, wall contacts, and the spheres without one (a pass over the diagnostics).
        let (touching, wall_contacts, wall_free) = diag
            .iter()
            .take(self.n as usize)
            .map(|d| contact_counts(d[0]))
            .fold((0.0, 0.0, 0u64), |(a, b, c), (x, y)| {
                (a + x, b + y, c + u64::from(y == 0.0))
            });
        // Each sphere's position and radius at the last build, which its search tested the keys from.
        let built = self.built.clone();
        let built = self.features.precision.unpack(&self.read(&[&built])?[0]);
        let [dx, dy, dz, _] = self.params.grid_dims.map(|d| d as i64);
        let wraps = [0, 1, 2].map(|k| self.features.periodic && self.params.period[k] > 0.0);
        let mut candidates = 0;
        let mut passed = 0;
        // The lists longer than `contacts_fill` keeps in registers: spheres, candidates, those the keys passed,
        // entries.
        let mut restaged = [0; 4];
        for (i, &c) in out.cell_of.iter().enumerate() {
            let c = c as i64;
            let (x, y, z) = (c % dx, c / dx % dy, c / (dx * dy));
            let own = built.get(i).map_or([0.0; 4], |b| b.map(|v| v as f32));
            let near = contacts::Near::of(own, &self.params, wraps);
            let (mut visited, mut near_ones) = (0, 0);
            for k in 0..27 {
                let o = [k % 3 - 1, k / 3 % 3 - 1, k / 9 - 1];
                let (cx, cy, cz) = (x + o[0] as i64, y + o[1] as i64, z + o[2] as i64);
                if cx < 0 || cy < 0 || cz < 0 || cx >= dx || cy >= dy || cz >= dz {
                    continue;
                }
                let cell = (cx + dx * (cy + dy * cz)) as usize;
                let range = out.cell_start[cell] as usize..out.cell_start[cell + 1] as usize;
                visited += range.len() as u64;
                near_ones += out
                    .keys
                    .get(range)
                    .unwrap_or_default()
                    .iter()
                    .filter(|&&key| contacts::key_near(&near, key, o))
                    .count() as u64;
            }
            candidates += visited;
            passed += near_ones;
            let len = (out.offsets[i + 1] - out.offsets[i]) as u64;
            if len > traffic::STAGED {
                restaged = [
                    restaged[0] + 1,
                    restaged[1] + visited,
                    restaged[2] + near_ones,
                    restaged[3] + len,
                ];
            }
        }
        let shape = traffic::StepShape {
            spheres: self.n as u64,
            entries: out.partners.len() as u64,
            touching: touching as u64,
            cells: self.cells as u64,
            walls: self.n_walls as u64,
            wall_slots: self.params.wall_slots as u64,
            wall_contacts: wall_contacts as u64,
            wall_free,
            table_rows: self.tables.size() / self.features.precision.row(),
            first_wall_row: self.params.wall_rows as u64,
            candidates,
            passed,
            restaged,
            builds_per_step,
            // Where observations are announced, the count is an unobserved step's.
            observed_per_step: if self.announced { 0.0 } else { 1.0 },
        };
        Ok((
            traffic::per_step(shape, self.features),
            traffic::floor(shape, self.features),
        ))
    }

    pub fn params(&self) -> &GpuParams {
        &self.params
    }

    /// Per-sphere force and torque after the last step one (f32 widened to f64 in the f32 kernels). Where `forces`
    /// does step one (`Features::fused`) the torques are kept only at a recorded step (`record_next_step`).
    pub fn read_forces(&mut self) -> Result<(Vec<Vec3>, Vec<Vec3>), GpuError> {
        let n = self.n as usize;
        let v = |rows: &[[f64; 4]]| -> Vec<Vec3> {
            rows.iter().map(|q| Vec3::new(q[0], q[1], q[2])).collect()
        };
        if self.features.fused {
            if self.recorded_step != Some(self.step) {
                return Err(GpuError::Readback(format!(
                    "step {}: the torques were not kept (record_next_step before step one)",
                    self.step
                )));
            }
            let bufs = [self.diag_buffer().clone(), self.record_buffer().clone()];
            let raw = self.read(&[&bufs[0], &bufs[1]])?;
            let (rows, record) = (
                self.features.precision.unpack(&raw[0]),
                self.features.precision.unpack(&raw[1]),
            );
            let t = self.params.torque_row as usize;
            let torques = if self.features.friction {
                v(&record[t..t + n])
            } else {
                vec![Vec3::zeros(); n]
            };
            return Ok((v(&rows[n..2 * n]), torques));
        }
        let bufs = [self.spheres.force.clone(), self.spheres.torque.clone()];
        let raw = self.read(&[&bufs[0], &bufs[1]])?;
        let rows = |b: &Vec<u8>| {
            let mut r = self.features.precision.unpack(b);
            r.truncate(n);
            r
        };
        Ok((v(&rows(&raw[0])), v(&rows(&raw[1]))))
    }
}

impl Engine for GpuEngine {
    fn step_one(&mut self) -> Result<(), EngineError> {
        let step = self.step;
        if self
            .changes
            .as_ref()
            .is_some_and(|(_, c)| c.first().is_some_and(|c| c.step <= step))
        {
            self.apply_changes()
                .map_err(|e| EngineError::Gpu(e.to_string()))?;
        }
        if self.later_bonds.is_some() {
            self.apply_bond_rules()
                .map_err(|e| EngineError::Gpu(e.to_string()))?;
        }
        self.encode_step_one();
        Ok(())
    }

    fn step_two(&mut self) {
        self.recording = false;
        self.observing = false;
        self.encode_step_two();
        if self.pending >= SUBMIT_EVERY {
            self.submit();
        }
        if self.step - self.checked >= CHECK_EVERY {
            // A failed check surfaces at the next observation, which checks again.
            let _ = self.check(false);
        }
    }

    fn observe(&mut self, spheres: bool) -> Result<Observation, EngineError> {
        self.require_observed()
            .map_err(|e| EngineError::Gpu(e.to_string()))?;
        self.check(true)
            .map_err(|e| EngineError::Gpu(e.to_string()))?;
        let s = &self.spheres;
        let ([vel0, spin0], [vel1, spin1]) = self.velocities();
        let fused = self.features.fused;
        // Unfused, the velocities before step one are in the lists being built; fused, they are where they were
        // and the lists being built hold the diagnostics and the forces.
        let bufs = [
            s.pos.clone(),
            s.pos_lo.clone(),
            vel1.clone(),
            spin1.clone(),
            self.lists[BUILDING].partners.clone(),
            if fused { vel0.clone() } else { s.force.clone() },
            if fused { spin0.clone() } else { s.diag.clone() },
            self.status.clone(),
            s.image.clone(),
            self.bonds
                .as_ref()
                .map_or(self.status.clone(), |b| b.diag.clone()),
            self.servo
                .as_ref()
                .map_or(self.status.clone(), |v| v.state.clone()),
        ];
        let refs: Vec<&wgpu::Buffer> = bufs.iter().collect();
        let raw = self
            .read(&refs)
            .map_err(|e| EngineError::Gpu(e.to_string()))?;
        // Unwrapped positions (for the potential energy) in a periodic cell.
        let image: &[[i32; 4]] = bytemuck::cast_slice(&raw[8]);
        let period = self.periodic.map(|p| p.lengths());
        let unwrapped = |i: usize, p: Vec3| match period {
            Some(l) => {
                p + l.component_mul(&Vec3::new(
                    image[i][0] as f64,
                    image[i][1] as f64,
                    image[i][2] as f64,
                ))
            }
            None => p,
        };
        let q = |k: usize| self.features.precision.unpack(&raw[k]);
        let n = self.n as usize;
        let (pos, pos_lo, vel, spin) = (q(0), q(1), q(2), q(3));
        let (before, force, diag) = if fused {
            // Rows: diagnostics, then forces; the velocities and spins before interleaved as unfused.
            let rows = q(4);
            let (v0, w0) = (q(5), q(6));
            let before: Vec<[f64; 4]> = (0..n).flat_map(|i| [v0[i], w0[i]]).collect();
            (before, rows[n..2 * n].to_vec(), rows[..n].to_vec())
        } else {
            (q(4), q(5), q(6))
        };
        let v3 = |a: &[f64; 4]| Vec3::new(a[0], a[1], a[2]);
        let time = self.step as f64 * self.dt;
        let mut e = Energies {
            viscous: f64::NAN,
            local_damping: f64::NAN,
            friction: f64::NAN,
            boundary_work: f64::NAN,
            ..Energies::default()
        };
        let mut stats = ContactStats::default();
        let (mut directed, mut boundary) = (0.0, 0.0);
        let mut rows = Vec::with_capacity(if spheres { self.n as usize } else { 0 });
        for i in 0..self.n as usize {
            let p = v3(&pos[i]) + v3(&pos_lo[i]);
            let (v1, w1) = (v3(&vel[i]), v3(&spin[i]));
            let (v0, w0) = (v3(&before[2 * i]), v3(&before[2 * i + 1]));
            if !(p
                .iter()
                .chain(v1.iter())
                .chain(w1.iter())
                .all(|x| x.is_finite()))
            {
                return Err(EngineError::NonFinite {
                    step: self.step,
                    time,
                    sphere: i,
                    what: "position or velocity",
                    dt: self.dt,
                    dt_crit: self.dt_crit,
                });
            }
            if !self.fixed[i] {
                e.kinetic += 0.25 * self.inertial_mass[i] * (v0.norm_squared() + v1.norm_squared());
                e.rotational += 0.25 * self.inertia[i] * (w0.norm_squared() + w1.norm_squared());
                e.potential -= self.mass[i] * self.gravity.dot(&unwrapped(i, p));
            }
            let d = diag[i];
            e.strain += d[3];
            let (with_spheres, with_walls) = contact_counts(d[0]);
            directed += with_spheres;
            boundary += with_walls;
            stats.max_overlap = stats.max_overlap.max(d[1]);
            stats.max_normal_force = stats.max_normal_force.max(d[2]);
            if spheres {
                rows.push(SphereRow {
                    position: p,
                    velocity: 0.5 * (v0 + v1),
                    spin: 0.5 * (w0 + w1),
                    force: v3(&force[i]),
                    coordination: d[0] as u32,
                });
            }
        }
        let clock = crate::engine::Clock {
            step: self.step,
            time,
            dt: self.dt,
            dt_crit: self.dt_crit,
        };
        crate::engine::check_domain(
            &self.domain,
            clock,
            (0..self.n as usize).map(|i| v3(&pos[i]) + v3(&pos_lo[i])),
        )?;
        crate::engine::check_motion(
            clock,
            (0..n).map(|i| {
                if self.fixed[i] {
                    0.0
                } else {
                    v3(&vel[i]).norm()
                }
            }),
            (0..n).map(|i| {
                if self.fixed[i] {
                    0.0
                } else {
                    diag[i][1] / pos[i][3]
                }
            }),
            (0..n).map(|i| pos[i][3]).fold(f64::INFINITY, f64::min),
            self.overlap_limit,
        )?;
        if self.bonds.is_some() {
            // Each bond is seen from both partners.
            let d = self.features.precision.unpack(&raw[9]);
            let (mut intact, mut broken) = (0.0, 0.0);
            for r in d.iter().take(n) {
                intact += r[0];
                broken += r[1];
                stats.bond_energy += r[2];
            }
            stats.bonds = (intact / 2.0).round() as usize;
            stats.broken_bonds = (broken / 2.0).round() as usize;
            e.strain += stats.bond_energy;
        }
        // Sphere–sphere contacts are seen from both partners, wall and mesh contacts once.
        stats.contacts = (0.5 * directed + boundary).round() as usize;
        stats.sphere_contacts = (0.5 * directed).round() as usize;
        Ok(Observation {
            step: self.step,
            time,
            energies: e,
            stats,
            spheres: rows,
            walls: self.wall_poses(&raw[10]),
            meshes: self.mesh_shifts(&raw[10]),
        })
    }

    fn record_next_step(&mut self) {
        self.recording = forces::recording_variant(self.features, self.record);
    }

    fn observe_only_announced(&mut self) -> Result<(), EngineError> {
        if !self.announced {
            self.stages.forces = forces::stage(&self.ctx.device, self.features, self.record, true)
                .map_err(|e| EngineError::Gpu(e.to_string()))?;
            // The groups bound to the stage as it was.
            self.rebuild_groups();
            self.announced = true;
        }
        Ok(())
    }

    fn observe_next_step(&mut self) {
        self.observing = true;
    }

    /// List builds up to the last check (every 512 steps, and before each observation).
    fn neighbour_builds(&self) -> u64 {
        self.builds
    }

    fn traffic(
        &mut self,
        builds_per_step: f64,
    ) -> Option<(Vec<crate::engine::KernelTraffic>, u64)> {
        GpuEngine::traffic(self, builds_per_step).ok()
    }

    fn stage_times(&mut self, steps: u32) -> Result<Option<Vec<(String, f64)>>, EngineError> {
        GpuEngine::stage_times(self, steps).map_err(|e| EngineError::Gpu(e.to_string()))
    }

    fn contacts(&mut self) -> Result<Vec<ContactRow>, EngineError> {
        GpuEngine::contacts(self).map_err(|e| EngineError::Gpu(e.to_string()))
    }

    fn label(&self) -> String {
        format!(
            "gpu {} ({}, {:?})",
            self.features.precision.name(),
            self.ctx.info.name,
            self.ctx.info.backend
        )
    }

    fn memory_bytes(&self) -> u64 {
        GpuEngine::memory_bytes(self)
    }

    fn save_state(&mut self) -> Result<crate::engine::EngineState, EngineError> {
        let gpu = |e: GpuError| EngineError::Gpu(e.to_string());
        self.check(false).map_err(gpu)?;
        let (names, buffers) = self.state_buffers();
        let refs: Vec<&wgpu::Buffer> = buffers.iter().collect();
        let raw = self.read(&refs).map_err(gpu)?;
        Ok(crate::engine::EngineState::Gpu(crate::engine::GpuState {
            step: self.step,
            // The lists are no longer double-buffered (kept for checkpoints written before).
            parity: 0,
            capacity: self.params.capacity,
            wall_slots: self.params.wall_slots,
            precision: Some(self.features.precision.name().into()),
            buffers: names
                .iter()
                .zip(raw)
                .map(|(n, b)| (n.to_string(), bytemuck::cast_slice::<u8, u32>(&b).to_vec()))
                .collect(),
        }))
    }

    fn restore_state(&mut self, state: &crate::engine::EngineState) -> Result<(), String> {
        let st = match state {
            crate::engine::EngineState::Gpu(st) => st,
            crate::engine::EngineState::Cpu(cpu) => return self.restore_cpu_state(cpu),
        };
        let saved = st.precision.as_deref().unwrap_or("f32");
        if saved != self.features.precision.name() {
            return Err(format!(
                "the checkpoint was written by the {saved} GPU kernels; resume it with --precision {saved}"
            ));
        }
        self.submit();
        if st.capacity > self.params.capacity {
            self.grow(st.capacity);
        }
        if st.wall_slots != self.params.wall_slots {
            if st.wall_slots as usize > MAX_WALL_SLOTS.min(self.n_walls) {
                return Err(format!(
                    "the checkpoint holds {} wall-contact slots per sphere, this scene at most {}",
                    st.wall_slots,
                    MAX_WALL_SLOTS.min(self.n_walls)
                ));
            }
            self.set_wall_slots(st.wall_slots as usize)
                .map_err(|e| e.to_string())?;
        }
        // The bonds as they were then (tables applied later may have added some), and the tables still to come.
        let saved = |name: &str| {
            st.buffers
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, w)| bytemuck::cast_slice::<u32, u8>(w))
        };
        if let (Some(o), Some(p), Some(l), Some(b)) = (
            saved("bond_offsets"),
            saved("bond_partners"),
            saved("bond_laws"),
            saved("bond_state"),
        ) {
            self.install_bond_bytes([o, p, l, b])
                .map_err(|e| e.to_string())?;
        }
        if let Some((_, rules)) = &mut self.later_bonds {
            rules.retain(|r| r.step >= st.step);
        }
        // Whatever its parity, a checkpoint holds the lists in use; the velocities go where the step's parity
        // reads them.
        self.step = st.step;
        let (names, buffers) = self.state_buffers();
        if names.len() != st.buffers.len() {
            return Err(format!(
                "the checkpoint holds {} device buffers, this engine {}",
                st.buffers.len(),
                names.len()
            ));
        }
        for ((name, buf), (saved_name, words)) in names.iter().zip(&buffers).zip(&st.buffers) {
            // Checkpoints written before the lists were kept as ranges hold n + 1 offsets (CSR) instead.
            let ranges;
            let (saved_name, words) = if *name == "ranges" && saved_name == "offsets" {
                ranges = ranges_from_offsets(words);
                ("ranges", &ranges)
            } else {
                (saved_name.as_str(), words)
            };
            let bytes: &[u8] = bytemuck::cast_slice(words);
            if *name != saved_name || bytes.len() as u64 > buf.size() {
                return Err(format!(
                    "device buffer {saved_name} ({} B) does not fit this scene's {name} ({} B)",
                    bytes.len(),
                    buf.size()
                ));
            }
            self.ctx.queue.write_buffer(buf, 0, bytes);
        }
        self.step = st.step;
        // A status saved before it had the build's fill counter is shorter; at a step boundary the counter is zero.
        self.ctx.queue.write_buffer(
            &self.status,
            std::mem::offset_of!(GpuStatus, list_fill) as u64,
            bytemuck::bytes_of(&0u32),
        );
        self.resume_here()
    }
}
