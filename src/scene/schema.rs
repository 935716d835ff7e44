//! The scene file as written (TOML, deserialised with serde; every table refuses unknown keys).
//! `scene::resolve` turns this into the validated `Scene` the engines run; the README documents every key.
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub simulation: SimulationSection,
    pub materials: Vec<MaterialSection>,
    #[serde(default)]
    pub particles: ParticlesSection,
    #[serde(default)]
    pub walls: WallsSection,
    #[serde(default)]
    pub output: OutputSection,
    pub render: Option<RenderSection>,
    /// A uniform fluid the spheres move through (drag, buoyancy).
    pub fluid: Option<FluidSection>,
    /// Forces and moments applied to chosen spheres.
    #[serde(default)]
    pub loads: Vec<LoadSection>,
    /// A periodic cell along some axes.
    pub periodic: Option<PeriodicSection>,
    /// Parallel bonds made at the start between near spheres.
    #[serde(default)]
    pub bonds: Vec<BondSection>,
    /// Clump templates (rigid groups of spheres), placed by `particles.clump*`.
    #[serde(default)]
    pub clumps: Vec<ClumpSection>,
    /// Material properties changed during the run (PFC's `ball attribute friction` between stages).
    #[serde(default)]
    pub changes: Vec<ChangeSection>,
}

/// `[[changes]]`: from `time` on, `material` has friction `friction`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChangeSection {
    pub time: f64,
    pub material: String,
    pub friction: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClumpSection {
    pub name: String,
    pub material: String,
    /// Members as [x, y, z, radius] in the template's frame [m].
    pub spheres: Vec<[f64; 4]>,
}

/// One clump: the template's centre of mass goes to `position`, turned by `rotation`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClumpPlacement {
    pub template: String,
    pub position: [f64; 3],
    /// Rotation vector (axis times angle [rad]) applied to the template.
    #[serde(default)]
    pub rotation: [f64; 3],
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub spin: [f64; 3],
    #[serde(default)]
    pub fixed: bool,
}

/// Clumps on a lattice (one per site, at its centre of mass).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClumpLatticeSection {
    pub template: String,
    pub origin: [f64; 3],
    pub counts: [i64; 3],
    pub spacing: f64,
    #[serde(default)]
    pub random_orientation: bool,
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default)]
    pub velocity: [f64; 3],
}

/// Clumps placed at random in a box (their bounding spheres never overlap), randomly turned by default.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClumpRandomSection {
    pub template: String,
    pub box_min: [f64; 3],
    pub box_max: [f64; 3],
    pub count: i64,
    #[serde(default = "default_true")]
    pub random_orientation: bool,
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default = "default_attempts")]
    pub max_attempts: i64,
    #[serde(default)]
    pub velocity: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondSection {
    /// "parallel" (PFC's linear parallel bond) or "contact" (PFC's contact bond).
    #[serde(default = "default_parallel")]
    pub kind: String,
    /// The step at which the bonds are made (from the positions then).
    #[serde(default)]
    pub step: i64,
    /// Or the time [s] at which they are made (the step nearest to it).
    pub time: Option<f64>,
    /// Bond every pair whose surfaces are closer than this [m] (overlapping pairs included).
    #[serde(default)]
    pub gap: f64,
    /// Only pairs whose two materials are both among these (default: every material).
    #[serde(default)]
    pub materials: Vec<String>,
    /// Bond radius over the smaller sphere's radius (PFC's lambda).
    #[serde(default = "default_one")]
    pub radius_multiplier: f64,
    /// Parallel bonds: normal and shear stiffness per unit area [Pa/m] (a contact bond has the contact's).
    pub normal_stiffness: Option<f64>,
    pub shear_stiffness: Option<f64>,
    /// Tensile and shear strength: parallel [Pa], contact [N].
    pub tensile_strength: f64,
    pub shear_strength: f64,
}

fn default_one() -> f64 {
    1.0
}

fn default_parallel() -> String {
    "parallel".into()
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeriodicSection {
    /// Any of "x", "y", "z".
    pub axes: Vec<String>,
    /// The cell's corners (only the periodic axes' components are used).
    pub min: [f64; 3],
    pub max: [f64; 3],
    /// A deforming cell: true strain rate per periodic axis [1/s] (negative compresses).
    #[serde(default)]
    pub strain_rate: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSection {
    /// kg/m^3.
    pub density: f64,
    /// Dynamic viscosity [Pa s].
    #[serde(default)]
    pub viscosity: f64,
    /// Uniform fluid velocity [m/s].
    #[serde(default)]
    pub velocity: [f64; 3],
    /// "none", "stokes" or "di-felice".
    #[serde(default = "default_drag")]
    pub drag: String,
    /// Buoyancy -rho_f V g on every sphere.
    #[serde(default = "default_true")]
    pub buoyancy: bool,
}

fn default_drag() -> String {
    "stokes".into()
}

fn default_true() -> bool {
    true
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSection {
    /// Indices of the spheres (in the order the scene lists them, from 0).
    pub spheres: Vec<i64>,
    /// Force [N] and moment [N m] applied to each of them.
    #[serde(default)]
    pub force: [f64; 3],
    #[serde(default)]
    pub torque: [f64; 3],
}

/// `dt = "auto"` or a number of seconds.
#[derive(Debug, Deserialize, Clone)]
#[serde(untagged)]
pub enum DtSpec {
    Seconds(f64),
    Word(String),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    #[serde(default = "default_dimension")]
    pub dimension: i64,
    /// 2D only: the discs' thickness [m] (default 1), for their mass, inertia and the stresses.
    pub thickness: Option<f64>,
    pub steps: Option<i64>,
    pub duration: Option<f64>,
    #[serde(default = "default_dt")]
    pub dt: DtSpec,
    pub dt_safety: Option<f64>,
    #[serde(default)]
    pub gravity: [f64; 3],
    #[serde(default = "default_backend")]
    pub backend: String,
    #[serde(default)]
    pub density_scaling: bool,
    pub max_initial_overlap: Option<f64>,
    pub neighbour_skin: Option<f64>,
    /// [[xmin, ymin, zmin], [xmax, ymax, zmax]]: a sphere leaving it stops the run.
    pub domain: Option<[[f64; 3]; 2]>,
}

fn default_dimension() -> i64 {
    3
}
fn default_dt() -> DtSpec {
    DtSpec::Word("auto".into())
}
fn default_backend() -> String {
    "auto".into()
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    pub name: String,
    pub density: f64,
    pub model: String,
    pub kn: Option<f64>,
    pub ks: Option<f64>,
    pub youngs_modulus: Option<f64>,
    pub poisson_ratio: Option<f64>,
    #[serde(default)]
    pub friction: f64,
    /// PFC's rolling-resistance coefficient mu_r (rolling moment limit mu_r R |F_n|); 0: none.
    #[serde(default)]
    pub rolling_friction: f64,
    pub restitution: Option<f64>,
    pub damping_ratio_normal: Option<f64>,
    #[serde(default)]
    pub damping_ratio_shear: f64,
    #[serde(default)]
    pub clip_attractive: bool,
    #[serde(default)]
    pub local_damping: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSection {
    #[serde(default)]
    pub sphere: Vec<SphereSection>,
    #[serde(default)]
    pub csv: Vec<CsvSection>,
    #[serde(default)]
    pub lattice: Vec<LatticeSection>,
    #[serde(default)]
    pub random: Vec<RandomSection>,
    #[serde(default)]
    pub clump: Vec<ClumpPlacement>,
    #[serde(default)]
    pub clump_lattice: Vec<ClumpLatticeSection>,
    #[serde(default)]
    pub clump_random: Vec<ClumpRandomSection>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSection {
    pub position: [f64; 3],
    pub radius: f64,
    pub material: String,
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub spin: [f64; 3],
    #[serde(default)]
    pub fixed: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CsvSection {
    pub file: String,
    /// Material of rows without a `material` column value.
    pub material: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatticeSection {
    // Size distribution: exactly one of radius, radius_range, radius_mix ([[radius, number_fraction], ...]).
    pub origin: [f64; 3],
    pub counts: [i64; 3],
    pub spacing: f64,
    pub radius: Option<f64>,
    pub radius_range: Option<[f64; 2]>,
    pub radius_mix: Option<Vec<[f64; 2]>>,
    #[serde(default)]
    pub jitter: f64,
    #[serde(default = "default_seed")]
    pub seed: u64,
    pub material: String,
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub spin: [f64; 3],
    #[serde(default)]
    pub fixed: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomSection {
    pub box_min: [f64; 3],
    pub box_max: [f64; 3],
    pub count: i64,
    pub radius: Option<f64>,
    pub radius_range: Option<[f64; 2]>,
    pub radius_mix: Option<Vec<[f64; 2]>>,
    #[serde(default = "default_seed")]
    pub seed: u64,
    pub material: String,
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub spin: [f64; 3],
    #[serde(default = "default_attempts")]
    pub max_attempts: i64,
}

fn default_seed() -> u64 {
    12345
}
fn default_attempts() -> i64 {
    2000
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallsSection {
    #[serde(default)]
    pub plane: Vec<PlaneSection>,
    #[serde(default, rename = "box")]
    pub boxes: Vec<BoxSection>,
    #[serde(default)]
    pub mesh: Vec<MeshSection>,
}

/// `[[walls.mesh]]`: a triangle mesh from an STL file (ASCII or binary), placed by `scale` then `offset`, moving
/// rigidly like a plane wall.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSection {
    /// Relative to the scene file.
    pub file: String,
    pub material: String,
    /// Multiplies the file's coordinates (e.g. 0.001 for a file in millimetres).
    pub scale: Option<f64>,
    #[serde(default)]
    pub offset: [f64; 3],
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub ramp_time: f64,
    #[serde(default)]
    pub amplitude: [f64; 3],
    #[serde(default)]
    pub frequency: f64,
    #[serde(default)]
    pub phase: f64,
    /// Angular velocity [rad/s] about `pivot` (default: the mesh's centroid of vertices).
    #[serde(default)]
    pub spin: [f64; 3],
    pub pivot: Option<[f64; 3]>,
    #[serde(default)]
    pub start: f64,
    #[serde(default)]
    pub deformable: bool,
    /// Force control (PFC's servo on a force): `servo = { force, axis, max_velocity, amplitude, frequency }`.
    pub servo: Option<MeshServoSection>,
}

/// A mesh's servo: it moves along `axis` so that its push along `axis` on the spheres follows
/// `force + amplitude sin(2 pi frequency (t - from))` [N].
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshServoSection {
    pub force: f64,
    pub axis: [f64; 3],
    pub max_velocity: f64,
    pub gain: Option<f64>,
    #[serde(default)]
    pub amplitude: f64,
    #[serde(default)]
    pub frequency: f64,
    #[serde(default)]
    pub from: f64,
    pub until: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneSection {
    pub point: [f64; 3],
    pub normal: [f64; 3],
    pub material: String,
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Seconds over which `velocity` rises linearly from zero (0: from the start).
    #[serde(default)]
    pub ramp_time: f64,
    /// Sinusoidal displacement amplitude [m] (with `frequency` [Hz] and `phase` [rad]), added to the velocity's.
    #[serde(default)]
    pub amplitude: [f64; 3],
    #[serde(default)]
    pub frequency: f64,
    #[serde(default)]
    pub phase: f64,
    /// Angular velocity [rad/s] about `pivot` (default: `point`).
    #[serde(default)]
    pub spin: [f64; 3],
    pub pivot: Option<[f64; 3]>,
    /// The prescribed motion begins at this time [s].
    #[serde(default)]
    pub start: f64,
    #[serde(default)]
    pub deformable: bool,
    /// Servo control of the normal stress (`physics::servo`); a plane needs its loaded `area`.
    pub servo: Option<ServoSection>,
}

/// A servo on a plane wall: `servo = { stress = 1e5, area = 0.01, max_velocity = 0.1 }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSection {
    /// Target normal stress [Pa], compression positive.
    pub stress: f64,
    /// The loaded area [m^2] (planes only; a box face's is its current face).
    pub area: Option<f64>,
    /// PFC's alpha (default 0.8).
    pub gain: Option<f64>,
    pub max_velocity: f64,
    #[serde(default)]
    pub from: f64,
    pub until: Option<f64>,
    /// A cyclic target: stress + amplitude sin(2 pi frequency (t - from)).
    #[serde(default)]
    pub amplitude: f64,
    #[serde(default)]
    pub frequency: f64,
}

/// `[[walls.box.servo]]`: servo control of some faces of a box (their stress over their current area).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxServoSection {
    pub faces: Vec<String>,
    pub stress: f64,
    pub gain: Option<f64>,
    pub max_velocity: f64,
    #[serde(default)]
    pub from: f64,
    pub until: Option<f64>,
    /// A cyclic target: stress + amplitude sin(2 pi frequency (t - from)).
    #[serde(default)]
    pub amplitude: f64,
    #[serde(default)]
    pub frequency: f64,
}

/// `[[walls.box.move]]`: some faces of a box move along their normals into the box at `speed` (negative: out),
/// from `start`, reaching the speed over `ramp_time`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxMoveSection {
    pub faces: Vec<String>,
    pub speed: f64,
    #[serde(default)]
    pub start: f64,
    #[serde(default)]
    pub ramp_time: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSection {
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub material: String,
    /// Faces left open: any of "-x", "+x", "-y", "+y", "-z", "+z".
    #[serde(default)]
    pub open: Vec<String>,
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Seconds over which `velocity` rises linearly from zero (0: from the start).
    #[serde(default)]
    pub ramp_time: f64,
    /// Sinusoidal displacement amplitude [m] (with `frequency` [Hz] and `phase` [rad]), added to the velocity's.
    #[serde(default)]
    pub amplitude: [f64; 3],
    #[serde(default)]
    pub frequency: f64,
    #[serde(default)]
    pub phase: f64,
    /// The box's prescribed motion begins at this time [s].
    #[serde(default)]
    pub start: f64,
    #[serde(default)]
    pub deformable: bool,
    #[serde(default)]
    pub servo: Vec<BoxServoSection>,
    #[serde(default, rename = "move")]
    pub moves: Vec<BoxMoveSection>,
    /// `series.csv` measures the box's strains from its size at the first output at or after this time [s].
    #[serde(default)]
    pub strain_from: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    pub dir: Option<String>,
    pub every: Option<i64>,
    pub interval: Option<f64>,
    pub formats: Option<Vec<String>>,
    #[serde(default)]
    pub measure: Vec<MeasureSection>,
    /// The point on the floor under a heap's axis (the axis runs against gravity): `heap_angle` in series.csv.
    pub heap: Option<[f64; 3]>,
    /// PNG plots of `series.csv` columns, drawn when the run ends.
    #[serde(default)]
    pub plot: Vec<PlotSection>,
}

/// `[[output.plot]]`: `file` (a PNG in the output directory), the `series.csv` column `x` and the columns `y`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSection {
    pub file: String,
    pub x: String,
    pub y: Vec<String>,
    /// Only the rows from this time on [s].
    #[serde(default)]
    pub from: f64,
}

/// A measurement region: a sphere (`centre`, `radius`) or a box (`min`, `max`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasureSection {
    pub name: String,
    pub centre: Option<[f64; 3]>,
    pub radius: Option<f64>,
    pub min: Option<[f64; 3]>,
    pub max: Option<[f64; 3]>,
}

/// The camera and colouring of `wgdem render` (flags override each key).
#[derive(Debug, Default, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct RenderSection {
    pub eye: Option<[f64; 3]>,
    pub target: Option<[f64; 3]>,
    pub up: Option<[f64; 3]>,
    pub fov: Option<f64>,
    pub width: Option<i64>,
    pub height: Option<i64>,
    pub colour_by: Option<String>,
}
