//! The structs shared with WGSL, byte for byte: `#[repr(C)]`, `Pod`, 4-byte scalars and 16-byte vectors, named
//! padding, a size assertion beside each; glam's `Vec4`/`UVec4`/`Mat4` for the vectors and matrices. Each names its
//! WGSL twin; `tests/it/gpu_shaders.rs` checks them with naga.
use bytemuck::{Pod, Zeroable};

/// WGSL twin: `Params` in `shaders/shared/params.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuParams {
    pub n: u32,
    pub n_walls: u32,
    pub n_materials: u32,
    pub capacity: u32,
    /// Cells along x, y, z; w = total cells.
    pub grid_dims: glam::UVec4,
    /// xyz = lower corner; w = 1 / cell edge.
    pub grid_origin: glam::Vec4,
    /// xyz = gravity; w = dt.
    pub gravity: glam::Vec4,
    /// What f32 lost of gravity and dt (the f64 kernels add it back; zero for the f32 kernels).
    pub gravity_lo: glam::Vec4,
    pub row_threads: u32,
    /// Exactly 1.0 (keeps the compiler from simplifying error-free sums away).
    pub unit: f32,
    /// The fluid's density (drag).
    pub fluid_density: f32,
    /// Clumps (the `clumps` stage's threads; 0 without).
    pub n_clumps: u32,
    /// xyz = the fluid's velocity, w = its viscosity.
    pub fluid: glam::Vec4,
    /// Cells per metre along each axis; w = the largest radius plus the skin (the search keys' reach bound,
    /// `shaders/contacts.wgsl`).
    pub grid_inv: glam::Vec4,
    /// The periodic cell: periods (0 on open axes) and lower corner, each as hi + lo.
    pub period: glam::Vec4,
    pub period_lo: glam::Vec4,
    pub cell_min: glam::Vec4,
    pub cell_min_lo: glam::Vec4,
    /// Mesh walls, and where in the tables the walls' and the meshes' rows begin (`shared/wall.wgsl`,
    /// `shared/mesh.wgsl`).
    pub n_meshes: u32,
    pub wall_rows: u32,
    pub mesh_rows: u32,
    /// The Verlet skin [m]: lists hold the pairs within r_i + r_j + skin and are rebuilt when a sphere has moved
    /// more than about half of it (`shaders/contacts.wgsl`); 0 rebuilds them every step.
    pub skin: f32,
    /// A deforming periodic cell: xyz = true strain rate [1/s]; its centre as hi + lo; xyz = the factor minus 1 by
    /// which this step's `advance_positions` stretches positions about the centre.
    pub strain_rate: glam::Vec4,
    pub cell_centre: glam::Vec4,
    pub cell_centre_lo: glam::Vec4,
    pub remap: glam::Vec4,
    /// Plane-wall contact slots per sphere (`shaders/forces.wgsl`, at most `gpu::MAX_WALL_SLOTS`; grown by the
    /// host when step two's guard finds a sphere about to reach more walls).
    pub wall_slots: u32,
    /// Where `forces` does step one, the first row of the record (`lists[BUILDING].history`) that its recording
    /// variant writes the torques to, after the pair and wall rows (`GpuEngine::record_rows`).
    pub torque_row: u32,
    /// Where every sphere is of one material (`Features::one_material`), its local damping alpha as hi + lo (lo
    /// zero for the f32 kernels), which `forces` reads instead of each sphere's `props.y`.
    pub alpha: f32,
    pub alpha_lo: f32,
}
const _: () = assert!(std::mem::size_of::<GpuParams>() == 288);

/// WGSL twins: `Status` (atomic) in `shaders/shared/status.wgsl` and `StatusView` in the same file.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuStatus {
    /// Steps completed on the device.
    pub step: u32,
    /// Set when the contact lists did not fit their capacity (`contacts_commit`), or a sphere needs more wall slots.
    pub overflow: u32,
    /// Directed contact entries (each sphere–sphere contact twice) at the last detection.
    pub contacts: u32,
    /// The most entries any detection needed since the status was reset.
    pub max_contacts: u32,
    /// The lists are rebuilt at the step whose `step` equals this (set by `advance_positions` for the next step,
    /// by `bonds` when a contact bond breaks, and by the host); at other steps they are reused.
    pub rebuild_at: u32,
    /// List builds so far.
    pub rebuilds: u32,
    /// The most plane walls a sphere will reach at the next step, where that exceeds its slots (step two's guard);
    /// the next step then freezes until the host grows them.
    pub wall_slots_needed: u32,
    /// Nonzero when a touching wall found no slot in `forces` (the guard failed; the run cannot be trusted).
    pub wall_slots_lost: u32,
    /// The entries this step's list build has taken so far (each workgroup of `contacts_fill` takes one block);
    /// cleared by `step_end`. Where the build needed more than the capacity, the entries it needed.
    pub list_fill: u32,
}
const _: () = assert!(std::mem::size_of::<GpuStatus>() == 36);

/// WGSL twin: `Law` in `shaders/shared/contact.wgsl` (a resolved `physics::PairLaw`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuLaw {
    /// Linear: kn; Hertz–Mindlin: E*.
    pub k_normal: f32,
    /// Linear: ks; Hertz–Mindlin: G*.
    pub k_shear: f32,
    pub friction: f32,
    pub damping_ratio_normal: f32,
    pub damping_ratio_shear: f32,
    /// 1.0 when the normal force is clipped at zero.
    pub clip_attractive: f32,
    /// PFC's rolling-resistance coefficient mu_r.
    pub rolling_friction: f32,
    pub _pad1: f32,
}
const _: () = assert!(std::mem::size_of::<GpuLaw>() == 32);

/// A law as the two rows of `Law` (f64; each kernel precision reads them in its own `real`).
pub fn law_rows(l: &crate::physics::PairLaw) -> [[f64; 4]; 2] {
    use crate::physics::ContactModel;
    let (k_normal, k_shear) = match l.model {
        ContactModel::Linear { kn, ks } => (kn, ks),
        ContactModel::HertzMindlin { e_star, g_star } => (e_star, g_star),
    };
    [
        [k_normal, k_shear, l.friction, l.damping_ratio_normal],
        [
            l.damping_ratio_shear,
            if l.clip_attractive { 1.0 } else { 0.0 },
            l.rolling_friction,
            0.0,
        ],
    ]
}

impl From<&crate::physics::PairLaw> for GpuLaw {
    fn from(l: &crate::physics::PairLaw) -> Self {
        let [a, b] = law_rows(l).map(|r| r.map(|x| x as f32));
        GpuLaw {
            k_normal: a[0],
            k_shear: a[1],
            friction: a[2],
            damping_ratio_normal: a[3],
            damping_ratio_shear: b[0],
            clip_attractive: b[1],
            rolling_friction: b[2],
            _pad1: b[3],
        }
    }
}

/// A bond law as the two rows `shaders/bonds.wgsl` reads per bond entry.
pub fn bond_law_rows(l: &crate::physics::bond::BondLaw) -> [[f64; 4]; 2] {
    [
        [l.kn, l.ks, l.tensile_strength, l.shear_strength],
        [
            l.radius_multiplier,
            l.thickness,
            match l.kind {
                crate::physics::bond::BondKind::Parallel => 0.0,
                crate::physics::bond::BondKind::Contact => 1.0,
            },
            0.0,
        ],
    ]
}

/// Rows of a clump in the clump-state buffer (`CLUMP_ROWS` in `shaders/clumps.wgsl`).
pub const CLUMP_ROWS: usize = 7;

/// A clump's state rows as `shaders/clumps.wgsl` reads them: centre (hi, w = mass), centre low part (w = local
/// damping), velocity (w = 1 when fixed), angular momentum, spin, orientation (x, y, z, w), principal moments.
/// `hi` rounds a coordinate to the kernels' float (the rest goes to the low part).
pub fn clump_rows(c: &crate::scene::Clump, hi: &dyn Fn(f64) -> f64) -> [[f64; 4]; CLUMP_ROWS] {
    let r = |v: crate::Vec3, w: f64| [v.x, v.y, v.z, w];
    let x = c.position.map(hi);
    let q = c.orientation.quaternion();
    [
        r(x, c.mass),
        r(c.position - x, c.local_damping),
        r(c.velocity, if c.fixed { 1.0 } else { 0.0 }),
        r(c.angular_momentum(), 0.0),
        r(c.spin, 0.0),
        [q.i, q.j, q.k, q.w],
        r(c.principal, 0.0),
    ]
}

/// Rows of a wall in the tables buffer (`wall_at` in `shaders/forces.wgsl`).
pub const WALL_ROWS: usize = 6;

/// A wall as the rows `wall_at` reads (f64; each kernel precision reads them in its own `real`): the plane at
/// t = 0 and its motion (`physics::motion::WallMotion`).
pub fn wall_rows(w: &crate::scene::Wall) -> [[f64; 4]; WALL_ROWS] {
    let m = &w.motion;
    let r = |v: crate::Vec3, x: f64| [v.x, v.y, v.z, x];
    [
        r(w.point, m.ramp_time),
        r(w.normal, 2.0 * std::f64::consts::PI * m.frequency),
        r(m.velocity, m.phase),
        r(m.amplitude, 0.0),
        r(m.spin, 0.0),
        r(m.pivot, m.start),
    ]
}

/// Rows of a mesh's header in the tables (`mesh_at` in `shaders/shared/mesh.wgsl`).
pub const MESH_ROWS: usize = 9;

/// The meshes' rows of the tables, from row `base`: each mesh's header (`MESH_ROWS`: its motion as a wall
/// through its pivot, its triangles' range and grid), then every triangle (3 rows: corner xyz, w = the corner's
/// vertex index within its mesh), then each grid's cell offsets and triangle lists (4 values a row). Indices
/// are stored as floats: exact below 2^24, which `Scene` meshes stay under (checked by the caller).
pub fn mesh_rows(meshes: &[crate::scene::Mesh], base: usize) -> Vec<[f64; 4]> {
    let headers = MESH_ROWS * meshes.len();
    let triangles: usize = meshes.iter().map(|m| m.triangles.len()).sum();
    let mut packed_at = base + headers + 3 * triangles;
    let mut rows = Vec::new();
    let mut first = 0usize;
    let mut packed: Vec<[f64; 4]> = Vec::new();
    let pack = |values: &[u32], out: &mut Vec<[f64; 4]>| {
        for c in values.chunks(4) {
            let mut r = [0.0; 4];
            for (k, v) in c.iter().enumerate() {
                r[k] = *v as f64;
            }
            out.push(r);
        }
    };
    for m in meshes {
        let g = &m.grid;
        let motion = &m.motion;
        let r = |v: crate::Vec3, x: f64| [v.x, v.y, v.z, x];
        let offsets_at = packed_at;
        let ids_at = offsets_at + g.offsets.len().div_ceil(4);
        packed_at = ids_at + g.ids.len().div_ceil(4);
        pack(&g.offsets, &mut packed);
        pack(&g.ids, &mut packed);
        // Row 1's xyz: a force-controlled mesh's axis (its servo velocity, row 3's w, is along it; row 4's w is
        // its displacement along it).
        let axis = m.servo.map_or(crate::Vec3::z(), |s| s.axis);
        rows.extend([
            r(motion.pivot, motion.ramp_time),
            r(axis, 2.0 * std::f64::consts::PI * motion.frequency),
            r(motion.velocity, motion.phase),
            r(motion.amplitude, 0.0),
            r(motion.spin, 0.0),
            r(motion.pivot, motion.start),
            [
                first as f64,
                m.triangles.len() as f64,
                offsets_at as f64,
                ids_at as f64,
            ],
            r(g.origin, g.cell),
            [g.dims[0] as f64, g.dims[1] as f64, g.dims[2] as f64, 0.0],
        ]);
        first += m.triangles.len();
    }
    for m in meshes {
        for t in &m.triangles {
            for &k in t {
                let v = m.vertices[k as usize];
                rows.push([v.x, v.y, v.z, k as f64]);
            }
        }
    }
    rows.extend(packed);
    rows
}

/// Rows of a servo wall in the servo buffer (`shaders/servo.wgsl`).
pub const SERVO_ROWS: usize = 6;

/// A servo wall as `shaders/servo.wgsl` reads it: its law, the walls that bound its face's area, its point at
/// t = 0, and its state (displacement hi + lo, velocity, stress), zero at the start.
pub fn servo_rows(scene: &crate::scene::Scene, k: usize) -> Option<[[f64; 4]; SERVO_ROWS]> {
    let w = &scene.walls[k];
    let s = w.servo?;
    let mut faces = [-1.0; 4];
    let mut open = [0.0; 2];
    if let (None, Some((b, face))) = (s.area, w.face) {
        let bx = &scene.boxes[b];
        let axis = face / 2;
        for (j, other) in [(axis + 1) % 3, (axis + 2) % 3].into_iter().enumerate() {
            match scene.thickness {
                Some(t) if other == 2 => open[j] = t,
                _ => {
                    open[j] = bx.max[other] - bx.min[other];
                    if let (Some(lo), Some(hi)) = (bx.faces[2 * other], bx.faces[2 * other + 1]) {
                        faces[2 * j] = lo as f64;
                        faces[2 * j + 1] = hi as f64;
                    }
                }
            }
        }
    }
    Some(servo_law_rows(
        k,
        &s.law,
        s.area.unwrap_or(0.0),
        faces,
        open,
        w.point,
    ))
}

/// A force-controlled mesh as `shaders/servo.wgsl` reads it: index n_walls + m, area 1 (its target is a force),
/// row 4 its axis.
pub fn mesh_servo_rows(scene: &crate::scene::Scene, m: usize) -> Option<[[f64; 4]; SERVO_ROWS]> {
    let s = scene.meshes[m].servo?;
    Some(servo_law_rows(
        scene.walls.len() + m,
        &s.law,
        1.0,
        [-1.0; 4],
        [0.0; 2],
        s.axis,
    ))
}

fn servo_law_rows(
    index: usize,
    l: &crate::physics::servo::Servo,
    area: f64,
    faces: [f64; 4],
    open: [f64; 2],
    point: crate::Vec3,
) -> [[f64; 4]; SERVO_ROWS] {
    // f32 has no room for an infinite end; a time no run reaches stands in.
    let until = l.until.min(1e30);
    [
        [index as f64, l.stress, l.gain, l.max_velocity],
        [l.from, until, area, 0.0],
        faces,
        [open[0], open[1], l.amplitude, l.frequency],
        [point.x, point.y, point.z, 0.0],
        [0.0; 4],
    ]
}

/// WGSL twin: `ScanParams` in `shaders/scan.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuScanParams {
    pub count: u32,
    /// 1 for the cells' scan of the list build, which returns at once at the steps that do not build and on a frozen
    /// device (an overflow, `GpuEngine::check`).
    pub gated: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}
const _: () = assert!(std::mem::size_of::<GpuScanParams>() == 16);

/// WGSL twin: `Camera` in `shaders/render.wgsl`. Positions are relative to the camera target (f32 stays accurate).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuCamera {
    /// Column-major projection times view (depth in [0, 1]).
    pub view_proj: glam::Mat4,
    pub eye: glam::Vec4,
    pub right: glam::Vec4,
    pub up: glam::Vec4,
    /// xyz = unit direction the light comes from.
    pub light: glam::Vec4,
}
const _: () = assert!(std::mem::size_of::<GpuCamera>() == 128);

/// Field offsets of each struct, for the layout test against naga's reflection of the WGSL twins.
pub fn offsets() -> Vec<(&'static str, Vec<(&'static str, usize)>)> {
    use std::mem::offset_of;
    vec![
        (
            "Params",
            vec![
                ("n", offset_of!(GpuParams, n)),
                ("n_walls", offset_of!(GpuParams, n_walls)),
                ("n_materials", offset_of!(GpuParams, n_materials)),
                ("capacity", offset_of!(GpuParams, capacity)),
                ("grid_dims", offset_of!(GpuParams, grid_dims)),
                ("grid_origin", offset_of!(GpuParams, grid_origin)),
                ("gravity", offset_of!(GpuParams, gravity)),
                ("gravity_lo", offset_of!(GpuParams, gravity_lo)),
                ("row_threads", offset_of!(GpuParams, row_threads)),
                ("unit", offset_of!(GpuParams, unit)),
                ("fluid_density", offset_of!(GpuParams, fluid_density)),
                ("n_clumps", offset_of!(GpuParams, n_clumps)),
                ("fluid", offset_of!(GpuParams, fluid)),
                ("grid_inv", offset_of!(GpuParams, grid_inv)),
                ("period", offset_of!(GpuParams, period)),
                ("period_lo", offset_of!(GpuParams, period_lo)),
                ("cell_min", offset_of!(GpuParams, cell_min)),
                ("cell_min_lo", offset_of!(GpuParams, cell_min_lo)),
                ("n_meshes", offset_of!(GpuParams, n_meshes)),
                ("wall_rows", offset_of!(GpuParams, wall_rows)),
                ("mesh_rows", offset_of!(GpuParams, mesh_rows)),
                ("skin", offset_of!(GpuParams, skin)),
                ("strain_rate", offset_of!(GpuParams, strain_rate)),
                ("cell_centre", offset_of!(GpuParams, cell_centre)),
                ("cell_centre_lo", offset_of!(GpuParams, cell_centre_lo)),
                ("remap", offset_of!(GpuParams, remap)),
                ("wall_slots", offset_of!(GpuParams, wall_slots)),
                ("torque_row", offset_of!(GpuParams, torque_row)),
                ("alpha", offset_of!(GpuParams, alpha)),
                ("alpha_lo", offset_of!(GpuParams, alpha_lo)),
            ],
        ),
        (
            "StatusView",
            vec![
                ("step", offset_of!(GpuStatus, step)),
                ("overflow", offset_of!(GpuStatus, overflow)),
                ("contacts", offset_of!(GpuStatus, contacts)),
                ("max_contacts", offset_of!(GpuStatus, max_contacts)),
                ("rebuild_at", offset_of!(GpuStatus, rebuild_at)),
                ("rebuilds", offset_of!(GpuStatus, rebuilds)),
                (
                    "wall_slots_needed",
                    offset_of!(GpuStatus, wall_slots_needed),
                ),
                ("wall_slots_lost", offset_of!(GpuStatus, wall_slots_lost)),
                ("list_fill", offset_of!(GpuStatus, list_fill)),
            ],
        ),
        (
            "Law",
            vec![
                ("k_normal", offset_of!(GpuLaw, k_normal)),
                ("k_shear", offset_of!(GpuLaw, k_shear)),
                ("friction", offset_of!(GpuLaw, friction)),
                (
                    "damping_ratio_normal",
                    offset_of!(GpuLaw, damping_ratio_normal),
                ),
                (
                    "damping_ratio_shear",
                    offset_of!(GpuLaw, damping_ratio_shear),
                ),
                ("clip_attractive", offset_of!(GpuLaw, clip_attractive)),
                ("rolling_friction", offset_of!(GpuLaw, rolling_friction)),
                ("_pad1", offset_of!(GpuLaw, _pad1)),
            ],
        ),
        (
            "ProbeInput",
            vec![
                ("normal_overlap", offset_of!(GpuProbeInput, normal_overlap)),
                ("velocity_twist", offset_of!(GpuProbeInput, velocity_twist)),
                ("shear", offset_of!(GpuProbeInput, shear)),
                ("misc", offset_of!(GpuProbeInput, misc)),
            ],
        ),
        (
            "ProbeOutput",
            vec![
                ("force", offset_of!(GpuProbeOutput, force)),
                ("viscous", offset_of!(GpuProbeOutput, viscous)),
                ("shear", offset_of!(GpuProbeOutput, shear)),
                ("extra", offset_of!(GpuProbeOutput, extra)),
            ],
        ),
        (
            "Camera",
            vec![
                ("view_proj", offset_of!(GpuCamera, view_proj)),
                ("eye", offset_of!(GpuCamera, eye)),
                ("right", offset_of!(GpuCamera, right)),
                ("up", offset_of!(GpuCamera, up)),
                ("light", offset_of!(GpuCamera, light)),
            ],
        ),
        (
            "ScanParams",
            vec![
                ("count", offset_of!(GpuScanParams, count)),
                ("gated", offset_of!(GpuScanParams, gated)),
                ("_pad1", offset_of!(GpuScanParams, _pad1)),
                ("_pad2", offset_of!(GpuScanParams, _pad2)),
            ],
        ),
    ]
}

/// Sizes of the structs, by WGSL name.
pub fn sizes() -> Vec<(&'static str, usize)> {
    vec![
        ("Params", std::mem::size_of::<GpuParams>()),
        ("StatusView", std::mem::size_of::<GpuStatus>()),
        ("Law", std::mem::size_of::<GpuLaw>()),
        ("ScanParams", std::mem::size_of::<GpuScanParams>()),
        ("Camera", std::mem::size_of::<GpuCamera>()),
        ("ProbeInput", std::mem::size_of::<GpuProbeInput>()),
        ("ProbeOutput", std::mem::size_of::<GpuProbeOutput>()),
    ]
}

/// WGSL twin: `ProbeInput` in `shaders/contact_law_probe.wgsl` (test kernel of the contact law).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuProbeInput {
    pub normal_overlap: [f32; 4],
    pub velocity_twist: [f32; 4],
    pub shear: [f32; 4],
    /// R*, m*, dt, law index.
    pub misc: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<GpuProbeInput>() == 64);

/// WGSL twin: `ProbeOutput` in `shaders/contact_law_probe.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuProbeOutput {
    pub force: [f32; 4],
    pub viscous: [f32; 4],
    pub shear: [f32; 4],
    pub extra: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<GpuProbeOutput>() == 64);
