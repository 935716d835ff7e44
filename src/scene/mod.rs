//! What the user describes: the scene file (TOML), its validation, and the resolved `Scene` both engines run.
pub mod error;
pub mod generate;
mod locate;
mod particle_csv;
pub mod schema;
pub mod series;

pub use error::{Location, SceneError};

use crate::Vec3;
use crate::physics::damping::{self, NormalLaw};
use crate::physics::fluid::DragLaw;
use crate::physics::material::{ContactModel, Material, MaterialModel, mix};
use crate::physics::motion::WallMotion;
use crate::physics::periodic::Periodic;
use crate::physics::timestep;
use generate::SizeDistribution;
use schema::{DtSpec, SceneFile};
use std::path::{Path, PathBuf};

/// Default safety factor of `dt = "auto"`: dt = 0.1 dt_crit (see README, "Time step").
pub const DEFAULT_DT_SAFETY: f64 = 0.1;
/// Default Verlet skin as a fraction of the largest diameter (LAMMPS' usual 0.1 d).
pub const DEFAULT_SKIN_FRACTION: f64 = 0.1;
/// The most spheres a scene may hold (a guard against a mistyped count, far above what fits in memory).
pub const MAX_SPHERES: usize = 100_000_000;
/// Default largest initial overlap, as a fraction of the smaller radius.
pub const DEFAULT_MAX_INITIAL_OVERLAP: f64 = 0.01;

/// One sphere at the start of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct SphereInit {
    pub position: Vec3,
    /// Velocity at t = -dt/2 (the leapfrog's half step).
    pub velocity: Vec3,
    pub spin: Vec3,
    pub radius: f64,
    pub material: usize,
    /// A fixed sphere keeps its initial velocity and spin whatever the forces.
    pub fixed: bool,
    /// Gravitational mass [kg].
    pub mass: f64,
    /// Inertial mass and moment of inertia (differ from the real ones only under density scaling).
    pub inertial_mass: f64,
    pub inertia: f64,
}

/// An infinite plane wall; spheres live on the side its normal points to.
#[derive(Clone, Debug, PartialEq)]
pub struct Wall {
    /// `walls.plane[0]`, or `walls.box[0] -z`.
    pub name: String,
    pub point: Vec3,
    /// Unit normal into the domain.
    pub normal: Vec3,
    /// Prescribed motion (`physics::motion`): the plane through `point` with `normal` at t = 0.
    pub motion: WallMotion,
    pub material: usize,
    /// Hertz–Mindlin only: a deformable wall contributes its material's E and nu; otherwise it is rigid.
    pub deformable: bool,
    /// For a face of a `walls.box`: the box (min, max), which bounds the face when drawn.
    pub bounds: Option<(Vec3, Vec3)>,
    /// For a face of a `walls.box`: the box's index in `Scene::boxes` and the face (0..6: -x, +x, -y, +y, -z, +z).
    pub face: Option<(usize, usize)>,
    /// Servo control of the wall's normal stress (it then moves along its normal as `physics::servo` says).
    pub servo: Option<WallServo>,
}

/// A triangle-mesh wall (`walls.mesh`): vertices (shared between triangles, so that seams are known), triangles
/// (vertex indices), the grid that finds a sphere's nearby triangles, and a rigid motion (`physics::motion`: the
/// mesh moves as a wall through `motion.pivot` would).
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// `walls.mesh[0] (hopper.stl)`.
    pub name: String,
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub grid: crate::physics::mesh::MeshGrid,
    pub motion: WallMotion,
    pub material: usize,
    pub deformable: bool,
    /// Force control: the mesh moves along `axis` (unit) so that the spheres' force on it along `-axis` (its push
    /// along `axis`) follows the servo's target [N] (`law.stress` is then a force).
    pub servo: Option<MeshServo>,
}

/// A force-controlled mesh wall.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshServo {
    pub law: crate::physics::servo::Servo,
    pub axis: Vec3,
}

impl Mesh {
    /// Where the mesh is at time t: its pose as a wall through the pivot (centre, velocity, spin) and the angle
    /// turned so far, as the time its spin has acted (`physics::motion::rotate` of the body-frame vectors).
    pub fn pose(&self, t: f64) -> (crate::physics::motion::WallPose, f64) {
        let p = crate::physics::motion::wall_pose(&self.motion, self.motion.pivot, Vec3::z(), t);
        (p, (t - self.motion.start).max(0.0))
    }
}

/// From step `step` on, material `material` has friction `friction`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrictionChange {
    pub step: u64,
    pub material: usize,
    pub friction: f64,
}

/// A servo-controlled wall: the law and the area its stress is measured over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallServo {
    pub law: crate::physics::servo::Servo,
    /// A plane's given area [m^2]; None for a box face (its current face area, `BoxWalls::face_area`).
    pub area: Option<f64>,
}

/// The faces of one `walls.box` (walls by index; None where a face is open or, in 2D, the z faces).
#[derive(Clone, Debug, PartialEq)]
pub struct BoxWalls {
    pub min: Vec3,
    pub max: Vec3,
    pub faces: [Option<usize>; 6],
    /// The box's strains in `series.csv` are measured from its size at the first output at or after this time.
    pub strain_from: f64,
}

impl BoxWalls {
    /// The box's current edge lengths from its walls' current points (an axis with an open face keeps its
    /// initial length).
    pub fn extents(&self, points: &[Vec3]) -> Vec3 {
        let mut e = self.max - self.min;
        for a in 0..3 {
            if let (Some(lo), Some(hi)) = (self.faces[2 * a], self.faces[2 * a + 1]) {
                e[a] = points[hi][a] - points[lo][a];
            }
        }
        e
    }

    /// The current area of the faces normal to `axis` (in 2D, `thickness` stands for the z extent).
    pub fn face_area(&self, axis: usize, points: &[Vec3], thickness: Option<f64>) -> f64 {
        let mut e = self.extents(points);
        if let Some(t) = thickness {
            e.z = t;
        }
        e[(axis + 1) % 3] * e[(axis + 2) % 3]
    }
}

impl Wall {
    /// Where the wall is at time t (`physics::motion::wall_pose`).
    pub fn pose(&self, t: f64) -> crate::physics::motion::WallPose {
        crate::physics::motion::wall_pose(&self.motion, self.point, self.normal, t)
    }

    /// The area a wall's stress is measured over, given every wall's current point: a servo plane's given area,
    /// a box face's current face; None for other walls.
    pub fn area(&self, scene: &Scene, points: &[Vec3]) -> Option<f64> {
        if self.face.is_none() && self.servo.is_none() {
            return None;
        }
        Some(wall_area(
            self.servo.and_then(|s| s.area),
            self.face,
            &scene.boxes,
            scene.thickness,
            points,
        ))
    }
}

/// The area a wall's stress acts on: `given` (a servo plane's), else its box face's current area (`face`: box,
/// face index); NaN for neither.
pub fn wall_area(
    given: Option<f64>,
    face: Option<(usize, usize)>,
    boxes: &[BoxWalls],
    thickness: Option<f64>,
    points: &[Vec3],
) -> f64 {
    match (given, face) {
        (Some(a), _) => a,
        (None, Some((b, k))) => boxes[b].face_area(k / 2, points, thickness),
        (None, None) => f64::NAN,
    }
}

/// Which engine runs a scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// The f64 CPU reference.
    Cpu,
    /// The wgpu engine (fails without an adapter).
    Gpu,
    /// The GPU on a hardware adapter, else the CPU.
    Auto,
}

impl Backend {
    pub fn parse(word: &str) -> Option<Backend> {
        match word {
            "cpu" => Some(Backend::Cpu),
            "gpu" => Some(Backend::Gpu),
            "auto" => Some(Backend::Auto),
            _ => None,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct OutputSpec {
    pub dir: PathBuf,
    /// Steps between output rows and snapshots.
    pub every: u64,
    /// Write `particles_NNNNNN.csv` snapshots.
    pub snapshots: bool,
    /// Write `particles_NNNNNN.vtu` and `walls_NNNNNN.vtu` snapshots with their `.pvd` series.
    pub vtk: bool,
    /// Write `particles_NNNNNN.lammpstrj` (LAMMPS text dump, read by OVITO).
    pub lammps: bool,
    /// Write the contact network: `contacts_NNNNNN.csv` and, with `vtk`, `contacts_NNNNNN.vtu`.
    pub contacts: bool,
    /// Measurement regions, columns of `series.csv`.
    pub regions: Vec<Region>,
    /// The foot of a heap's axis (`output.heap`): the angle of repose is the `heap_angle` column.
    pub heap: Option<Vec3>,
    /// `[[output.plot]]`: PNG plots of `series.csv` columns, drawn at the end of the run.
    pub plots: Vec<Plot>,
}

impl OutputSpec {
    /// Whether the outputs need the forces of sphere–sphere contacts at output steps.
    pub fn needs_pair_contacts(&self) -> bool {
        self.contacts || !self.regions.is_empty()
    }
}

/// A plot of `series.csv` columns (`[[output.plot]]`): `y` against `x` over the rows from time `from` on.
#[derive(Clone, Debug, PartialEq)]
pub struct Plot {
    pub file: String,
    pub x: String,
    pub y: Vec<String>,
    pub from: f64,
}

/// The shape of a measurement region.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    Sphere { centre: Vec3, radius: f64 },
    Box { min: Vec3, max: Vec3 },
}

/// A measurement region (`[[output.measure]]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    pub name: String,
    pub shape: Shape,
}

/// A validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    pub file: PathBuf,
    /// The scene file's text (kept for checkpoints).
    pub text: String,
    pub dimension: u32,
    /// 2D (`dimension = 2`): the discs' thickness [m]; None in 3D.
    pub thickness: Option<f64>,
    pub gravity: Vec3,
    pub backend: Backend,
    pub materials: Vec<Material>,
    pub spheres: Vec<SphereInit>,
    pub walls: Vec<Wall>,
    /// The `walls.box` tables' faces (the walls they made), for face areas and the box strains.
    pub boxes: Vec<BoxWalls>,
    /// Triangle-mesh walls.
    pub meshes: Vec<Mesh>,
    /// Friction changes during the run, by step (`[[changes]]`).
    pub changes: Vec<FrictionChange>,
    /// The time step used [s].
    pub dt: f64,
    /// The critical time step estimate [s] (after density scaling, if on).
    pub dt_crit: f64,
    pub dt_auto: bool,
    pub dt_safety: f64,
    pub steps: u64,
    pub density_scaling: bool,
    pub max_initial_overlap: f64,
    /// Verlet skin of the neighbour list [m]; 0 rebuilds it every step.
    pub skin: f64,
    pub output: OutputSpec,
    /// `[render]` as written; `wgdem render` validates it with its flags.
    pub render: schema::RenderSection,
    /// Where spheres may be; leaving it stops the run (`simulation.domain`, or `Domain::around`).
    pub domain: Domain,
    /// The fluid spheres move through (`[fluid]`): drag toward its velocity; its buoyancy is already in the
    /// spheres' gravitational masses.
    pub fluid: Option<Fluid>,
    /// Force and moment applied to each sphere with a load (`[[loads]]`, summed per sphere), by sphere index.
    pub loads: Vec<(usize, Vec3, Vec3)>,
    /// The periodic cell (`[periodic]`), if any.
    pub periodic: Option<Periodic>,
    /// Bonds made at the start (`[[bonds]]` at step 0): i < j and the law, sorted by (i, j).
    pub bonds: Vec<(u32, u32, crate::physics::bond::BondLaw)>,
    /// `[[bonds]]` tables made later in the run, by step; the engines apply them (`Scene::bonds_by_rule`).
    pub bond_rules: Vec<BondRule>,
    /// Clumps (`[[clumps]]` templates placed by `particles.clump*`); their members are `spheres[first..first +
    /// count]`, after every free sphere.
    pub clumps: Vec<Clump>,
}

/// A `[[bonds]]` table: bond every pair (not of one clump) with both materials allowed whose surfaces are closer
/// than `gap` at `step`; a contact bond takes the pair's contact springs.
#[derive(Clone, Debug, PartialEq)]
pub struct BondRule {
    pub step: u64,
    /// `time` as the table gave it (resolved into `step`).
    pub time: Option<f64>,
    pub gap: f64,
    /// By material index.
    pub allowed: Vec<bool>,
    pub law: crate::physics::bond::BondLaw,
}

impl Scene {
    /// The state a bond between spheres i and j at `positions` starts from (`physics::bond::bond_start`).
    pub fn bond_start(
        &self,
        (i, j, law): &(u32, u32, crate::physics::bond::BondLaw),
        positions: &[Vec3],
    ) -> crate::physics::bond::BondState {
        let (i, j) = (*i as usize, *j as usize);
        let d = positions[j] - positions[i];
        let d = self.periodic.map_or(d, |c| c.min_image(d));
        let overlap = self.spheres[i].radius + self.spheres[j].radius - d.norm();
        crate::physics::bond::bond_start(law, overlap)
    }

    /// The scene with its spheres stored in another order: sphere k is the one `take[k]` was. Loads and bonds
    /// follow their spheres (a bond keeps i < j, the list its (i, j) order); clump members must stay in place
    /// (`cpu::renumber` moves only free spheres).
    pub fn renumbered(mut self, take: &[u32]) -> Scene {
        let mut rank = vec![0u32; take.len()];
        for (k, &t) in take.iter().enumerate() {
            rank[t as usize] = k as u32;
        }
        for (i, j, _) in &mut self.bonds {
            let (a, b) = (rank[*i as usize], rank[*j as usize]);
            (*i, *j) = (a.min(b), a.max(b));
        }
        self.bonds.sort_by_key(|b| (b.0, b.1));
        for (i, _, _) in &mut self.loads {
            *i = rank[*i] as usize;
        }
        self.spheres = take
            .iter()
            .map(|&t| self.spheres[t as usize].clone())
            .collect();
        self
    }

    /// The bonds `rule` makes between spheres at `positions` (radii and materials the scene's), i < j, sorted.
    pub fn bonds_by_rule(
        &self,
        rule: &BondRule,
        positions: &[Vec3],
    ) -> Vec<(u32, u32, crate::physics::bond::BondLaw)> {
        bonds_by_rule(
            rule,
            &self.spheres,
            positions,
            self.periodic.as_ref(),
            &self.clumps,
            &self.materials,
        )
    }
}

fn bonds_by_rule(
    rule: &BondRule,
    spheres: &[SphereInit],
    positions: &[Vec3],
    periodic: Option<&Periodic>,
    clumps: &[Clump],
    materials: &[Material],
) -> Vec<(u32, u32, crate::physics::bond::BondLaw)> {
    use crate::physics::bond::BondKind;
    let clump_of = Clump::membership(clumps, spheres.len());
    let same_clump = |i: u32, j: u32| {
        !clump_of.is_empty()
            && clump_of[i as usize] != u32::MAX
            && clump_of[i as usize] == clump_of[j as usize]
    };
    let r: Vec<f64> = spheres.iter().map(|s| s.radius + 0.5 * rule.gap).collect();
    let mut grid = crate::physics::cell_grid::CellGrid::periodic(periodic.copied());
    grid.rebuild(positions, &r, 0.0);
    let mut out = Vec::new();
    for (i, j) in grid.pairs(positions, &r) {
        let (a, b) = (spheres[i as usize].material, spheres[j as usize].material);
        if !(rule.allowed[a] && rule.allowed[b]) || same_clump(i, j) {
            continue;
        }
        let mut law = rule.law;
        if law.kind == BondKind::Contact
            && let ContactModel::Linear { kn, ks } = mix(&materials[a], &materials[b], false).model
        {
            (law.kn, law.ks) = (kn, ks);
        }
        out.push((i, j, law));
    }
    out
}

/// A clump at the start of a run: a rigid body whose members are spheres of the scene. Members carry their own
/// mass and inertia (their energies sum to the clump's) and the clump's mass as inertial mass (what their
/// contacts' dashpots see, as in PFC).
#[derive(Clone, Debug, PartialEq)]
pub struct Clump {
    pub template: String,
    pub first: usize,
    pub count: usize,
    pub mass: f64,
    /// Principal moments of inertia about the centre of mass.
    pub principal: Vec3,
    /// Member centres in the principal frame.
    pub offsets: Vec<Vec3>,
    /// Centre of mass, velocity at t = -dt/2, spin, and orientation (principal frame to world).
    pub position: Vec3,
    pub velocity: Vec3,
    pub spin: Vec3,
    pub orientation: nalgebra::UnitQuaternion<f64>,
    /// A fixed clump keeps its velocity and spin.
    pub fixed: bool,
    pub local_damping: f64,
}

impl Clump {
    /// Angular momentum R I R^T w.
    pub fn angular_momentum(&self) -> Vec3 {
        let q = &self.orientation;
        q.transform_vector(
            &q.inverse_transform_vector(&self.spin)
                .component_mul(&self.principal),
        )
    }

    /// Which clump each sphere belongs to (`u32::MAX`: none); empty without clumps.
    pub fn membership(clumps: &[Clump], n: usize) -> Vec<u32> {
        if clumps.is_empty() {
            return Vec::new();
        }
        let mut of = vec![u32::MAX; n];
        for (c, k) in clumps.iter().enumerate() {
            of[k.first..k.first + k.count].fill(c as u32);
        }
        of
    }
}

/// A uniform fluid (`[fluid]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fluid {
    pub density: f64,
    pub viscosity: f64,
    pub velocity: Vec3,
    pub drag: DragLaw,
    pub buoyancy: bool,
}

/// The box of some points (None for none).
fn point_bounds_of(points: &[Vec3]) -> Option<(Vec3, Vec3)> {
    let first = *points.first()?;
    Some(
        points
            .iter()
            .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))),
    )
}

/// The box of the sphere centres and wall points (None when there are neither).
pub fn point_bounds(spheres: &[SphereInit], walls: &[Wall]) -> Option<(Vec3, Vec3)> {
    let mut points = spheres
        .iter()
        .map(|s| s.position)
        .chain(walls.iter().map(|w| w.point));
    let first = points.next()?;
    Some(points.fold((first, first), |(lo, hi), p| (lo.inf(&p), hi.sup(&p))))
}

/// An axis-aligned box spheres must stay in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain {
    pub min: Vec3,
    pub max: Vec3,
}

impl Domain {
    /// The default: the box of the initial spheres and wall points, grown on every side by where free flight
    /// (initial speed and gravity) could take a sphere over the whole run, plus ten times the box's size (or ten
    /// diameters). A sphere outside it has been thrown out by an unstable step or passed through a wall.
    pub fn around(spheres: &[SphereInit], walls: &[Wall], gravity: Vec3, duration: f64) -> Domain {
        let Some((lo, hi)) = point_bounds(spheres, walls) else {
            return Domain {
                min: Vec3::repeat(f64::NEG_INFINITY),
                max: Vec3::repeat(f64::INFINITY),
            };
        };
        let d_max = 2.0 * spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        let v_max = spheres
            .iter()
            .map(|s| s.velocity.norm())
            .fold(0.0, f64::max);
        let flight = v_max * duration + 0.5 * gravity.norm() * duration * duration;
        let margin = flight + 10.0 * (hi - lo).max().max(d_max);
        Domain {
            min: lo - Vec3::repeat(margin),
            max: hi + Vec3::repeat(margin),
        }
    }

    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|c| p[c] >= self.min[c] && p[c] <= self.max[c])
    }
}

impl Scene {
    /// Every contact law of the scene: sphere pairs, then sphere–wall.
    pub fn laws(&self) -> Vec<crate::physics::PairLaw> {
        let nm = self.materials.len();
        let mut v = Vec::new();
        for a in 0..nm {
            for b in 0..nm {
                v.push(self.pair_law(a, b));
            }
            for w in &self.walls {
                v.push(self.wall_law(a, w));
            }
        }
        v
    }

    /// Whether any contact has friction (else no tangential force, moment or shear history exists).
    pub fn has_friction(&self) -> bool {
        self.laws().iter().any(|l| l.friction > 0.0)
            || self.changes.iter().any(|c| c.friction > 0.0)
    }

    /// The materials at a step: the scene's with every `[[changes]]` entry up to that step applied.
    pub fn materials_at(&self, step: u64) -> Vec<Material> {
        let mut m = self.materials.clone();
        for c in self.changes.iter().filter(|c| c.step <= step) {
            m[c.material].friction = c.friction;
        }
        m
    }

    /// The contact laws with these materials: sphere pairs (`a * n + b`), sphere-wall (`material * n_walls +
    /// wall`), sphere-mesh (`material * n_meshes + mesh`).
    pub fn law_tables(
        &self,
        materials: &[Material],
    ) -> (
        Vec<crate::physics::PairLaw>,
        Vec<crate::physics::PairLaw>,
        Vec<crate::physics::PairLaw>,
    ) {
        let n = materials.len();
        let pairs = (0..n * n)
            .map(|k| mix(&materials[k / n], &materials[k % n], false))
            .collect();
        let walls = (0..n)
            .flat_map(|a| self.walls.iter().map(move |w| (a, w)))
            .map(|(a, w)| mix(&materials[a], &materials[w.material], !w.deformable))
            .collect();
        let meshes = (0..n)
            .flat_map(|a| self.meshes.iter().map(move |m| (a, m)))
            .map(|(a, m)| mix(&materials[a], &materials[m.material], !m.deformable))
            .collect();
        (pairs, walls, meshes)
    }

    /// Whether any contact has rolling resistance (a rolling moment with its own history).
    pub fn has_rolling_resistance(&self) -> bool {
        self.laws().iter().any(|l| l.rolling_friction > 0.0)
    }

    /// Whether any contact has a dashpot.
    pub fn has_viscous_damping(&self) -> bool {
        self.laws().iter().any(|l| l.has_dashpot())
    }

    /// Whether any material has local damping.
    pub fn has_local_damping(&self) -> bool {
        self.materials.iter().any(|m| m.local_damping != 0.0)
    }

    /// The contact law between two sphere materials.
    pub fn pair_law(&self, a: usize, b: usize) -> crate::physics::PairLaw {
        mix(&self.materials[a], &self.materials[b], false)
    }

    /// The scene with other materials (same count and order), its critical step recomputed; dt is kept.
    pub fn with_materials(&self, materials: Vec<Material>) -> Scene {
        let mut s = self.clone();
        s.materials = materials;
        s.dt_crit = s
            .spheres
            .iter()
            .map(|b| {
                sphere_critical_step(
                    b,
                    &s.materials,
                    &s.walls,
                    b.inertial_mass,
                    b.inertia,
                    s.thickness,
                )
            })
            .fold(f64::INFINITY, f64::min);
        s
    }

    /// The contact law between a sphere material and a wall.
    pub fn wall_law(&self, sphere_material: usize, wall: &Wall) -> crate::physics::PairLaw {
        mix(
            &self.materials[sphere_material],
            &self.materials[wall.material],
            !wall.deformable,
        )
    }

    /// The contact law between a sphere material and a mesh wall.
    pub fn mesh_law(&self, sphere_material: usize, mesh: &Mesh) -> crate::physics::PairLaw {
        mix(
            &self.materials[sphere_material],
            &self.materials[mesh.material],
            !mesh.deformable,
        )
    }
}

/// Read, parse and validate a scene file.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
        file: path.to_path_buf(),
        source,
    })?;
    parse(&text, path)
}

/// Parse and validate scene text; `path` names the file in messages and anchors relative paths (CSV files).
pub fn parse(text: &str, path: &Path) -> Result<Scene, SceneError> {
    let file: SceneFile = toml::from_str(text).map_err(|e| SceneError::Parse {
        at: Location {
            file: path.to_path_buf(),
            line: e.span().map(|s| locate::line_at(text, s.start)),
        },
        message: e.message().to_string(),
    })?;
    Resolver { text, path }.resolve(file)
}

/// Where each sphere came from, for messages: one entry per table (or CSV file), and per sphere its table and
/// index in it.
#[derive(Default)]
struct Provenance {
    groups: Vec<Group>,
    of: Vec<(u32, u32)>,
}

struct Group {
    label: String,
    at: Location,
    /// Lines of CSV rows; None for tables.
    csv_lines: Option<Vec<usize>>,
}

impl Provenance {
    fn group(&mut self, label: String, at: Location, csv_lines: Option<Vec<usize>>) -> u32 {
        self.groups.push(Group {
            label,
            at,
            csv_lines,
        });
        (self.groups.len() - 1) as u32
    }

    /// A sphere's label and location.
    fn describe(&self, sphere: usize) -> (String, Location) {
        let (g, k) = self.of[sphere];
        let group = &self.groups[g as usize];
        match &group.csv_lines {
            Some(lines) => {
                let at = Location {
                    file: group.at.file.clone(),
                    line: lines.get(k as usize).copied(),
                };
                (format!("{} row {}", group.label, k), at)
            }
            None if group.label.starts_with("particles.sphere") => {
                (group.label.clone(), group.at.clone())
            }
            None => (format!("{} sphere {}", group.label, k), group.at.clone()),
        }
    }
}

struct Resolver<'a> {
    text: &'a str,
    path: &'a Path,
}

impl Resolver<'_> {
    fn at(&self, field: &str) -> Location {
        Location {
            file: self.path.to_path_buf(),
            line: locate::line_of(self.text, field),
        }
    }

    fn invalid(
        &self,
        field: &str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> SceneError {
        SceneError::Invalid {
            at: self.at(field),
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn positive(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(field, v, "must be a positive number"))
        }
    }

    fn non_negative(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(field, v, "must be zero or positive"))
        }
    }

    fn finite3(&self, field: &str, v: [f64; 3]) -> Result<Vec3, SceneError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(Vec3::from(v))
        } else {
            Err(self.invalid(field, format!("{v:?}"), "must be three finite numbers"))
        }
    }

    /// A lattice table's `counts`: three positive integers (one layer in 2D), and at most `MAX_SPHERES` spheres
    /// with `per_site` of them at each site.
    fn lattice_counts(
        &self,
        table: &str,
        counts: [i64; 3],
        per_site: usize,
        planar: Option<f64>,
    ) -> Result<[usize; 3], SceneError> {
        let field = format!("{table}.counts");
        if counts.iter().any(|&c| c <= 0) {
            return Err(self.invalid(
                &field,
                format!("{counts:?}"),
                "must be three positive integers",
            ));
        }
        if planar.is_some() && counts[2] != 1 {
            return Err(self.invalid(
                &field,
                format!("{counts:?}"),
                "a 2D lattice has one layer: counts = [nx, ny, 1]",
            ));
        }
        let total = counts
            .iter()
            .try_fold(per_site, |acc, &c| acc.checked_mul(c as usize));
        if total.is_none_or(|t| t > MAX_SPHERES) {
            return Err(self.invalid(
                &field,
                format!("{counts:?}"),
                format!("more than {MAX_SPHERES} spheres"),
            ));
        }
        Ok(counts.map(|c| c as usize))
    }

    fn material_index(
        &self,
        field: &str,
        name: &str,
        materials: &[Material],
    ) -> Result<usize, SceneError> {
        self.index_by_name(
            field,
            name,
            materials.iter().map(|m| m.name.as_str()),
            "material",
        )
    }

    /// The position of `name` among `names`, or an error naming the field and what is defined.
    fn index_by_name<'n>(
        &self,
        field: &str,
        name: &str,
        names: impl Iterator<Item = &'n str> + Clone,
        what: &str,
    ) -> Result<usize, SceneError> {
        names.clone().position(|n| n == name).ok_or_else(|| {
            let known: Vec<&str> = names.collect();
            self.invalid(
                field,
                format!("\"{name}\""),
                format!("no such {what} (defined: {})", known.join(", ")),
            )
        })
    }

    fn resolve(&self, f: SceneFile) -> Result<Scene, SceneError> {
        let sim = &f.simulation;
        let dimension = match sim.dimension {
            3 | 2 => sim.dimension as u32,
            d => {
                return Err(self.invalid(
                    "simulation.dimension",
                    d,
                    "must be 3 (spheres) or 2 (discs)",
                ));
            }
        };
        // 2D: discs of this thickness in the plane z = 0.
        let planar = match (dimension, sim.thickness) {
            (2, t) => Some(self.positive("simulation.thickness", t.unwrap_or(1.0))?),
            (_, Some(t)) => {
                return Err(self.invalid(
                    "simulation.thickness",
                    t,
                    "belongs to dimension = 2 (the discs' thickness)",
                ));
            }
            _ => None,
        };
        let backend = Backend::parse(&sim.backend).ok_or_else(|| {
            self.invalid(
                "simulation.backend",
                format!("\"{}\"", sim.backend),
                "must be \"auto\", \"cpu\" or \"gpu\"",
            )
        })?;
        let gravity = self.finite3("simulation.gravity", sim.gravity)?;
        let materials = self.materials(&f)?;
        let (mut spheres, mut provenance) = self.spheres(&f, &materials, planar)?;
        let clumps = self.clumps(&f, &materials, planar, &mut spheres, &mut provenance)?;
        let (walls, boxes) = self.walls(&f, &materials, planar.is_some())?;
        let r_max = spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        let meshes = self.meshes(&f, &materials, planar.is_some(), r_max)?;
        // (time, material, friction); the times become steps once dt is known.
        let mut change_times = Vec::new();
        for (i, c) in f.changes.iter().enumerate() {
            let t = format!("changes[{i}]");
            change_times.push((
                self.non_negative(&format!("{t}.time"), c.time)?,
                self.material_index(&format!("{t}.material"), &c.material, &materials)?,
                self.non_negative(&format!("{t}.friction"), c.friction)?,
            ));
        }
        let fluid = self.fluid(&f)?;
        let loads = self.loads(&f, spheres.len())?;
        if planar.is_some() {
            self.check_planar(&f, gravity, &spheres, &provenance, &walls, &loads)?;
        }
        let r_max = spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        let skin = match sim.neighbour_skin {
            Some(v) => self.non_negative("simulation.neighbour_skin", v)?,
            None => DEFAULT_SKIN_FRACTION * 2.0 * r_max,
        };
        let periodic = self.periodic(&f, &mut spheres, skin)?;
        let (bonds, bond_rules) =
            self.bonds(&f, &materials, &spheres, periodic.as_ref(), planar, &clumps)?;

        // Time step.
        let dt_safety = match sim.dt_safety {
            Some(s) if s.is_finite() && s > 0.0 && s <= 1.0 => s,
            Some(s) => return Err(self.invalid("simulation.dt_safety", s, "must be in (0, 1]")),
            None => DEFAULT_DT_SAFETY,
        };
        let explicit_dt = match &sim.dt {
            DtSpec::Seconds(s) => Some(self.positive("simulation.dt", *s)?),
            DtSpec::Word(w) if w == "auto" => None,
            DtSpec::Word(w) => {
                return Err(self.invalid(
                    "simulation.dt",
                    format!("\"{w}\""),
                    "must be \"auto\" or a time step in seconds",
                ));
            }
        };
        // Buoyancy: the weight of the displaced fluid, as a reduced gravitational mass (a sphere lighter than
        // the fluid gets a negative one and rises).
        if let Some(fl) = fluid.filter(|fl| fl.buoyancy) {
            for b in &mut spheres {
                b.mass -= fl.density * 4.0 / 3.0 * std::f64::consts::PI * b.radius.powi(3);
            }
        }
        if sim.density_scaling {
            let Some(dt) = explicit_dt else {
                return Err(self.invalid(
                    "simulation.density_scaling",
                    true,
                    "needs an explicit simulation.dt",
                ));
            };
            // Scale inertia until every sphere's critical step is dt / dt_safety.
            let target = dt / dt_safety;
            for s in spheres.iter_mut() {
                let crit =
                    sphere_critical_step(s, &materials, &walls, s.inertial_mass, s.inertia, planar);
                if crit < target {
                    let factor = (target / crit).powi(2);
                    s.inertial_mass *= factor;
                    s.inertia *= factor;
                }
            }
        }
        // A clump member's springs push the clump at its surface: the mass they see is at least
        // 1 / (1/M + (|d| + r)^2 / I_min), and the member's own inertia bounds the rotation it sees from below.
        let mut contact_mass: Vec<f64> = spheres.iter().map(|s| s.inertial_mass).collect();
        for c in &clumps {
            let i_min = if planar.is_some() {
                c.principal.z
            } else {
                c.principal.min()
            };
            for (k, o) in c.offsets.iter().enumerate() {
                let arm = o.norm() + spheres[c.first + k].radius;
                contact_mass[c.first + k] = 1.0 / (1.0 / c.mass + arm * arm / i_min);
            }
        }
        let dt_crit = spheres
            .iter()
            .zip(&contact_mass)
            .map(|(s, &m)| sphere_critical_step(s, &materials, &walls, m, s.inertia, planar))
            .fold(f64::INFINITY, f64::min)
            .min(bond_critical_step(&spheres, &bonds));
        let dt = match explicit_dt {
            Some(dt) => {
                if dt > dt_crit {
                    return Err(self.invalid(
                        "simulation.dt",
                        dt,
                        format!("above the critical time step dt_crit = {dt_crit:.6e} s; use dt = \"auto\" or at most dt_crit"),
                    ));
                }
                dt
            }
            None => {
                if !dt_crit.is_finite() {
                    return Err(self.invalid(
                        "simulation.dt",
                        "\"auto\"",
                        "needs at least one sphere; give dt in seconds",
                    ));
                }
                dt_safety * dt_crit
            }
        };
        // A shrinking cell must stay at least 3 x (largest diameter + skin) long to the end.
        if let Some(cell) = periodic.filter(|c| c.deforms()) {
            let duration = match (sim.steps, sim.duration) {
                (Some(n), _) => n.max(0) as f64 * dt,
                (None, Some(d)) => d,
                (None, None) => 0.0,
            };
            let end = cell.at(duration);
            let r_max = spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
            let need = 3.0 * (2.0 * r_max + skin);
            if let Some(a) = (0..3).find(|&a| cell.axes[a] && end.max[a] - end.min[a] < need) {
                return Err(self.invalid(
                    "periodic.strain_rate",
                    format!("{:?}", cell.strain_rate.as_slice()),
                    format!(
                        "the cell would shrink to {:.4e} m along {} by the end of the run, less than 3 x (largest diameter + skin) = {need:.4e} m",
                        end.max[a] - end.min[a],
                        ["x", "y", "z"][a]
                    ),
                ));
            }
        }
        let mut changes: Vec<FrictionChange> = change_times
            .iter()
            .map(|&(time, material, friction)| FrictionChange {
                step: (time / dt).round() as u64,
                material,
                friction,
            })
            .collect();
        changes.sort_by_key(|c| c.step);
        if let Some(cell) = periodic.filter(|c| c.deforms())
            && (!bonds.is_empty() || !bond_rules.is_empty())
        {
            return Err(self.invalid(
                "periodic.strain_rate",
                format!("{:?}", cell.strain_rate.as_slice()),
                "a deforming cell cannot hold bonds yet",
            ));
        }
        let mut bond_rules = bond_rules;
        for r in &mut bond_rules {
            if let Some(t) = r.time {
                r.step = ((t / dt).round() as u64).max(1);
            }
        }
        bond_rules.sort_by_key(|r| r.step);
        let steps = match (sim.steps, sim.duration) {
            (Some(_), Some(_)) => {
                return Err(self.invalid(
                    "simulation.duration",
                    sim.duration.unwrap_or(0.0),
                    "give steps or duration, not both",
                ));
            }
            (Some(n), None) if n > 0 => n as u64,
            (Some(n), None) => {
                return Err(self.invalid("simulation.steps", n, "must be a positive integer"));
            }
            (None, Some(d)) => (self.positive("simulation.duration", d)? / dt - 1e-9)
                .ceil()
                .max(1.0) as u64,
            (None, None) => {
                return Err(SceneError::Parse {
                    at: self.at("simulation"),
                    message: "missing field `steps` or `duration` in [simulation]".into(),
                });
            }
        };
        let max_initial_overlap = match sim.max_initial_overlap {
            Some(v) if (0.0..1.0).contains(&v) => v,
            Some(v) => {
                return Err(self.invalid("simulation.max_initial_overlap", v, "must be in [0, 1)"));
            }
            None => DEFAULT_MAX_INITIAL_OVERLAP,
        };
        self.check_initial_state(&spheres, &provenance, &walls, max_initial_overlap, &clumps)?;
        let output = self.output(&f, steps, dt)?;
        let mut domain =
            match sim.domain {
                Some([lo, hi]) => {
                    let min = self.finite3("simulation.domain", lo)?;
                    let max = self.finite3("simulation.domain", hi)?;
                    if (0..3).any(|c| max[c] <= min[c]) {
                        return Err(self.invalid(
                            "simulation.domain",
                            format!("{:?}", [lo, hi]),
                            "the second corner must exceed the first on every axis",
                        ));
                    }
                    if let Some((k, s)) = spheres.iter().enumerate().find(|(_, s)| {
                        (0..3).any(|c| s.position[c] < min[c] || s.position[c] > max[c])
                    }) {
                        return Err(self.invalid(
                            "simulation.domain",
                            format!("{:?}", [lo, hi]),
                            format!(
                                "sphere {k} starts outside it, at {:?}",
                                s.position.as_slice()
                            ),
                        ));
                    }
                    Domain { min, max }
                }
                None => Domain::around(&spheres, &walls, gravity, steps as f64 * dt),
            };
        // Positions are wrapped along periodic axes: the domain does not bound them there.
        if let Some(p) = &periodic {
            for a in 0..3 {
                if p.axes[a] {
                    domain.min[a] = f64::NEG_INFINITY;
                    domain.max[a] = f64::INFINITY;
                }
            }
        }
        let scene = Scene {
            file: self.path.to_path_buf(),
            text: self.text.to_string(),
            dimension,
            thickness: planar,
            gravity,
            backend,
            materials,
            spheres,
            walls,
            boxes,
            meshes,
            changes,
            dt,
            dt_crit,
            dt_auto: explicit_dt.is_none(),
            dt_safety,
            steps,
            density_scaling: sim.density_scaling,
            max_initial_overlap,
            skin,
            output,
            render: f.render.clone().unwrap_or_default(),
            domain,
            fluid,
            loads,
            periodic,
            bonds,
            bond_rules,
            clumps,
        };
        // A plot names columns the scene's series.csv has, and a plain file name.
        let header = series::series_header(&scene);
        let columns: Vec<&str> = header.split(',').collect();
        for (i, plot) in scene.output.plots.iter().enumerate() {
            let (file, x, ys) = (&plot.file, &plot.x, &plot.y);
            let t = format!("output.plot[{i}]");
            if !plot.from.is_finite() {
                return Err(self.invalid(&format!("{t}.from"), plot.from, "must be finite"));
            }
            if !file.ends_with(".png") || file.contains(['/', '\\']) {
                return Err(self.invalid(
                    &format!("{t}.file"),
                    format!("\"{file}\""),
                    "must be a file name ending in .png (it is written into the output directory)",
                ));
            }
            for (field, name) in std::iter::once(("x", x)).chain(ys.iter().map(|y| ("y", y))) {
                if !columns.contains(&name.as_str()) {
                    return Err(self.invalid(
                        &format!("{t}.{field}"),
                        format!("\"{name}\""),
                        format!(
                            "is not a column of this scene's series.csv ({})",
                            columns.join(", ")
                        ),
                    ));
                }
            }
            if ys.is_empty() {
                return Err(self.invalid(&format!("{t}.y"), "[]", "names no column"));
            }
        }
        Ok(scene)
    }

    /// `[[clumps]]` templates and their placements (`particles.clump`, `clump_lattice`, `clump_random`): each
    /// clump's members are appended to `spheres` (contiguous, after the free spheres) with their provenance.
    fn clumps(
        &self,
        f: &SceneFile,
        materials: &[Material],
        planar: Option<f64>,
        spheres: &mut Vec<SphereInit>,
        prov: &mut Provenance,
    ) -> Result<Vec<Clump>, SceneError> {
        use crate::physics::clump::{Member, mass_properties};
        use nalgebra::UnitQuaternion;
        let p = &f.particles;
        if p.clump.is_empty() && p.clump_lattice.is_empty() && p.clump_random.is_empty() {
            return Ok(Vec::new());
        }
        let sim = &f.simulation;
        for (on, field, why) in [
            (
                sim.density_scaling,
                "simulation.density_scaling",
                "is not available with clumps yet",
            ),
            (
                f.fluid.is_some(),
                "fluid",
                "drag on clumps is not modelled yet",
            ),
            (
                f.periodic.is_some(),
                "periodic",
                "clumps in a periodic cell are not supported yet",
            ),
        ] {
            if on {
                return Err(self.invalid(field, "set", why));
            }
        }
        // Templates: mass properties, and the bounding radius about the centre of mass.
        struct Template {
            name: String,
            material: usize,
            radii: Vec<f64>,
            props: crate::physics::clump::MassProperties,
            members: Vec<Member>,
            reach: f64,
        }
        let mut templates: Vec<Template> = Vec::new();
        for (k, c) in f.clumps.iter().enumerate() {
            let t = format!("clumps[{k}]");
            if templates.iter().any(|x| x.name == c.name) {
                return Err(self.invalid(
                    &format!("{t}.name"),
                    format!("\"{}\"", c.name),
                    "defined twice",
                ));
            }
            let material = self.material_index(&format!("{t}.material"), &c.material, materials)?;
            if c.spheres.is_empty() {
                return Err(self.invalid(
                    &format!("{t}.spheres"),
                    "[]",
                    "a clump needs at least one sphere",
                ));
            }
            let mut members = Vec::new();
            for s in &c.spheres {
                let field = format!("{t}.spheres");
                let centre = self.finite3(&field, [s[0], s[1], s[2]])?;
                let r = self.positive(&field, s[3])?;
                if planar.is_some() && centre.z != 0.0 {
                    return Err(self.invalid(
                        &field,
                        format!("{s:?}"),
                        "dimension = 2: members lie at z = 0",
                    ));
                }
                let (mass, inertia) = body_mass(materials[material].density, r, planar);
                members.push(Member {
                    centre,
                    radius: r,
                    mass,
                    inertia,
                });
            }
            let props = mass_properties(&members, planar.is_some());
            let reach = props
                .offsets
                .iter()
                .zip(&members)
                .map(|(o, m)| o.norm() + m.radius)
                .fold(0.0, f64::max);
            templates.push(Template {
                name: c.name.clone(),
                material,
                radii: members.iter().map(|m| m.radius).collect(),
                props,
                members,
                reach,
            });
        }
        let template = |field: &str, name: &str| {
            self.index_by_name(
                field,
                name,
                templates.iter().map(|t| t.name.as_str()),
                "clump template",
            )
        };
        let mut clumps = Vec::new();
        // Place template `k` with its centre of mass at `x`, turned by `turn`.
        let mut place = |spheres: &mut Vec<SphereInit>,
                         k: usize,
                         x: Vec3,
                         turn: UnitQuaternion<f64>,
                         velocity: Vec3,
                         spin: Vec3,
                         fixed: bool| {
            let t = &templates[k];
            let orientation = turn * t.props.axes;
            let first = spheres.len();
            for (o, m) in t.props.offsets.iter().zip(&t.members) {
                let arm = orientation.transform_vector(o);
                spheres.push(SphereInit {
                    position: x + arm,
                    velocity: velocity + spin.cross(&arm),
                    spin,
                    radius: m.radius,
                    material: t.material,
                    // A fixed clump's members are fixed bodies to their contacts (infinite mass).
                    fixed,
                    mass: m.mass,
                    inertial_mass: t.props.mass,
                    inertia: m.inertia,
                });
            }
            clumps.push(Clump {
                template: t.name.clone(),
                first,
                count: t.members.len(),
                mass: t.props.mass,
                principal: t.props.principal,
                offsets: t.props.offsets.clone(),
                position: x,
                velocity,
                spin,
                orientation,
                fixed,
                local_damping: materials[t.material].local_damping,
            });
            t.radii.len()
        };
        let planar_turn = |field: &str, v: Vec3| -> Result<(), SceneError> {
            if planar.is_some() && (v.x != 0.0 || v.y != 0.0) {
                return Err(self.invalid(
                    field,
                    format!("{:?}", v.as_slice()),
                    "dimension = 2: turns are about z only",
                ));
            }
            Ok(())
        };
        for (i, c) in p.clump.iter().enumerate() {
            let t = format!("particles.clump[{i}]");
            let k = template(&format!("{t}.template"), &c.template)?;
            let rotation = self.finite3(&format!("{t}.rotation"), c.rotation)?;
            planar_turn(&format!("{t}.rotation"), rotation)?;
            let g = prov.group(t.clone(), self.at(&t), None);
            let count = place(
                spheres,
                k,
                self.finite3(&format!("{t}.position"), c.position)?,
                UnitQuaternion::from_scaled_axis(rotation),
                self.finite3(&format!("{t}.velocity"), c.velocity)?,
                self.finite3(&format!("{t}.spin"), c.spin)?,
                c.fixed,
            );
            for m in 0..count {
                prov.of.push((g, m as u32));
            }
        }
        for (i, l) in p.clump_lattice.iter().enumerate() {
            let t = format!("particles.clump_lattice[{i}]");
            let k = template(&format!("{t}.template"), &l.template)?;
            let origin = self.finite3(&format!("{t}.origin"), l.origin)?;
            let spacing = self.positive(&format!("{t}.spacing"), l.spacing)?;
            let counts = self.lattice_counts(&t, l.counts, templates[k].radii.len(), planar)?;
            let reach = templates[k].reach;
            if 2.0 * reach > spacing {
                return Err(self.invalid(
                    &format!("{t}.spacing"),
                    spacing,
                    format!("neighbouring clumps may overlap: need spacing >= the clump's bounding diameter {:e}", 2.0 * reach),
                ));
            }
            let velocity = self.finite3(&format!("{t}.velocity"), l.velocity)?;
            let mut rng = generate::Stream::new(l.seed);
            let g = prov.group(t.clone(), self.at(&t), None);
            let mut member = 0u32;
            for (mut x, _) in generate::lattice(
                origin,
                counts,
                spacing,
                0.0,
                l.seed,
                &generate::SizeDistribution::Fixed(reach),
            ) {
                if planar.is_some() {
                    x.z = 0.0;
                }
                let turn = if l.random_orientation {
                    generate::random_orientation(&mut rng, planar.is_some())
                } else {
                    UnitQuaternion::identity()
                };
                for _ in 0..place(spheres, k, x, turn, velocity, Vec3::zeros(), false) {
                    prov.of.push((g, member));
                    member += 1;
                }
            }
        }
        for (i, r) in p.clump_random.iter().enumerate() {
            let t = format!("particles.clump_random[{i}]");
            let k = template(&format!("{t}.template"), &r.template)?;
            let lo = self.finite3(&format!("{t}.box_min"), r.box_min)?;
            let hi = self.finite3(&format!("{t}.box_max"), r.box_max)?;
            let reach = templates[k].reach;
            if (0..3 - planar.is_some() as usize).any(|c| hi[c] - lo[c] <= 2.0 * reach) {
                return Err(self.invalid(
                    &format!("{t}.box_max"),
                    format!("{:?}", r.box_max),
                    format!("the box must be wider than the clump's bounding diameter {:e} on every axis", 2.0 * reach),
                ));
            }
            let members = (r.count as usize).checked_mul(templates[k].radii.len());
            if r.count < 0 || members.is_none_or(|m| m > MAX_SPHERES) {
                return Err(self.invalid(
                    &format!("{t}.count"),
                    r.count,
                    format!("must be from 0 to {MAX_SPHERES} spheres"),
                ));
            }
            if r.max_attempts <= 0 {
                return Err(self.invalid(
                    &format!("{t}.max_attempts"),
                    r.max_attempts,
                    "must be positive",
                ));
            }
            let velocity = self.finite3(&format!("{t}.velocity"), r.velocity)?;
            let sites = generate::random_fill(
                lo,
                hi,
                r.count as usize,
                &generate::SizeDistribution::Fixed(reach),
                r.seed,
                r.max_attempts as usize,
                planar.is_some(),
            )
            .map_err(|s| {
                self.invalid(
                    &format!("{t}.count"),
                    r.count,
                    format!(
                        "only {} of {} clumps fit after {} attempts (bounding spheres fill {:.3} of the box); enlarge the box or lower count",
                        s.placed, s.requested, r.max_attempts, s.packing_fraction
                    ),
                )
            })?;
            let mut rng = generate::Stream::new(r.seed ^ 0x0C1D);
            let g = prov.group(t.clone(), self.at(&t), None);
            let mut member = 0u32;
            for (x, _) in sites {
                let turn = if r.random_orientation {
                    generate::random_orientation(&mut rng, planar.is_some())
                } else {
                    UnitQuaternion::identity()
                };
                for _ in 0..place(spheres, k, x, turn, velocity, Vec3::zeros(), false) {
                    prov.of.push((g, member));
                    member += 1;
                }
            }
        }
        Ok(clumps)
    }

    /// `[[bonds]]`: the rules, and the bonds of those at step 0 (every pair with surfaces within `gap`, nearest
    /// images in a periodic cell, both of whose materials are listed — any, when none are — and not of one clump);
    /// a later table's law replaces an earlier one's for a pair both would bond.
    #[allow(clippy::type_complexity)]
    fn bonds(
        &self,
        f: &SceneFile,
        materials: &[Material],
        spheres: &[SphereInit],
        periodic: Option<&Periodic>,
        planar: Option<f64>,
        clumps: &[Clump],
    ) -> Result<
        (
            Vec<(u32, u32, crate::physics::bond::BondLaw)>,
            Vec<BondRule>,
        ),
        SceneError,
    > {
        use crate::physics::bond::{BondKind, BondLaw};
        let mut out: std::collections::BTreeMap<(u32, u32), BondLaw> = Default::default();
        let mut later = Vec::new();
        for (k, b) in f.bonds.iter().enumerate() {
            let t = |x: &str| format!("bonds[{k}].{x}");
            let kind = match b.kind.as_str() {
                "parallel" => BondKind::Parallel,
                "contact" => BondKind::Contact,
                other => {
                    return Err(self.invalid(
                        &t("kind"),
                        format!("\"{other}\""),
                        "must be \"parallel\" or \"contact\"",
                    ));
                }
            };
            let (kn, ks) = match kind {
                BondKind::Parallel => {
                    let need = |field: &str, v: Option<f64>| {
                        let v = v.ok_or_else(|| {
                            self.invalid(&t(field), "(missing)", "a parallel bond needs it [Pa/m]")
                        })?;
                        self.positive(&t(field), v)
                    };
                    (
                        need("normal_stiffness", b.normal_stiffness)?,
                        need("shear_stiffness", b.shear_stiffness)?,
                    )
                }
                BondKind::Contact => {
                    for (field, v) in [
                        ("normal_stiffness", b.normal_stiffness),
                        ("shear_stiffness", b.shear_stiffness),
                    ] {
                        if let Some(v) = v {
                            return Err(self.invalid(
                                &t(field),
                                v,
                                "a contact bond has the contact's stiffness (the materials' kn, ks)",
                            ));
                        }
                    }
                    if let Some(m) = materials
                        .iter()
                        .find(|m| !matches!(m.model, MaterialModel::Linear { .. }))
                    {
                        return Err(self.invalid(
                            &t("kind"),
                            "\"contact\"",
                            format!(
                                "PFC's contact bond belongs to the linear model; material \"{}\" is not linear",
                                m.name
                            ),
                        ));
                    }
                    (0.0, 0.0)
                }
            };
            if b.step < 0 {
                return Err(self.invalid(&t("step"), b.step, "must be zero or a positive step"));
            }
            let law = BondLaw {
                kind,
                kn,
                ks,
                tensile_strength: self.positive(&t("tensile_strength"), b.tensile_strength)?,
                shear_strength: self.positive(&t("shear_strength"), b.shear_strength)?,
                radius_multiplier: self.positive(&t("radius_multiplier"), b.radius_multiplier)?,
                thickness: planar.unwrap_or(0.0),
            };
            let mut allowed = vec![b.materials.is_empty(); materials.len()];
            for name in &b.materials {
                allowed[self.material_index(&t("materials"), name, materials)?] = true;
            }
            let at_time = match b.time {
                Some(_) if b.step != 0 => {
                    return Err(self.invalid(
                        &t("time"),
                        b.time.unwrap_or(0.0),
                        "give step or time, not both",
                    ));
                }
                Some(time) => Some(self.non_negative(&t("time"), time)?).filter(|&t| t > 0.0),
                None => None,
            };
            let rule = BondRule {
                // A time becomes a step once dt is known (`resolve`).
                step: if at_time.is_some() {
                    u64::MAX
                } else {
                    b.step as u64
                },
                time: at_time,
                gap: self.non_negative(&t("gap"), b.gap)?,
                allowed,
                law,
            };
            if rule.step > 0 {
                later.push(rule);
                continue;
            }
            let p: Vec<Vec3> = spheres.iter().map(|s| s.position).collect();
            for (i, j, l) in bonds_by_rule(&rule, spheres, &p, periodic, clumps, materials) {
                out.insert((i, j), l);
            }
        }
        later.sort_by_key(|r| r.step);
        Ok((
            out.into_iter().map(|((i, j), l)| (i, j, l)).collect(),
            later,
        ))
    }

    /// `[periodic]`: the axes and the cell, and every sphere wrapped into it. The cell must hold three of the
    /// largest diameters (plus the skin) along each periodic axis, so that a sphere meets each neighbour once.
    fn periodic(
        &self,
        f: &SceneFile,
        spheres: &mut [SphereInit],
        skin: f64,
    ) -> Result<Option<Periodic>, SceneError> {
        let Some(p) = &f.periodic else {
            return Ok(None);
        };
        let mut axes = [false; 3];
        for a in &p.axes {
            let k = match a.as_str() {
                "x" => 0,
                "y" => 1,
                "z" => 2,
                other => {
                    return Err(self.invalid(
                        "periodic.axes",
                        format!("\"{other}\""),
                        "axes are \"x\", \"y\" and \"z\"",
                    ));
                }
            };
            axes[k] = true;
        }
        if !axes.iter().any(|&a| a) {
            return Err(self.invalid("periodic.axes", "[]", "name at least one axis"));
        }
        let min = self.finite3("periodic.min", p.min)?;
        let max = self.finite3("periodic.max", p.max)?;
        let r_max = spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        for a in 0..3 {
            if axes[a] && max[a] - min[a] < 3.0 * (2.0 * r_max + skin) {
                return Err(self.invalid(
                    "periodic.max",
                    format!("{:?}", p.max),
                    format!(
                        "the cell must be at least 3 x (largest diameter + skin) = {:e} m long along each periodic axis",
                        3.0 * (2.0 * r_max + skin)
                    ),
                ));
            }
        }
        let strain_rate = self.finite3("periodic.strain_rate", p.strain_rate)?;
        if let Some(a) = (0..3).find(|&a| !axes[a] && strain_rate[a] != 0.0) {
            return Err(self.invalid(
                "periodic.strain_rate",
                format!("{:?}", p.strain_rate),
                format!(
                    "axis {} is not periodic: its rate must be 0",
                    ["x", "y", "z"][a]
                ),
            ));
        }
        let cell = Periodic {
            axes,
            min,
            max,
            strain_rate,
        };
        for s in spheres.iter_mut() {
            s.position = cell.wrap(s.position).0;
        }
        Ok(Some(cell))
    }

    fn fluid(&self, f: &SceneFile) -> Result<Option<Fluid>, SceneError> {
        let Some(fl) = &f.fluid else {
            return Ok(None);
        };
        let drag = match fl.drag.as_str() {
            "none" => DragLaw::None,
            "stokes" => DragLaw::Stokes,
            "di-felice" => DragLaw::DiFelice,
            other => {
                return Err(self.invalid(
                    "fluid.drag",
                    format!("\"{other}\""),
                    "must be \"none\", \"stokes\" or \"di-felice\"",
                ));
            }
        };
        let viscosity = self.non_negative("fluid.viscosity", fl.viscosity)?;
        if drag != DragLaw::None && viscosity == 0.0 {
            return Err(self.invalid(
                "fluid.viscosity",
                viscosity,
                "drag needs a viscosity above zero",
            ));
        }
        Ok(Some(Fluid {
            density: self.non_negative("fluid.density", fl.density)?,
            viscosity,
            velocity: self.finite3("fluid.velocity", fl.velocity)?,
            drag,
            buoyancy: fl.buoyancy,
        }))
    }

    /// The loads summed per sphere, in sphere order.
    fn loads(&self, f: &SceneFile, n: usize) -> Result<Vec<(usize, Vec3, Vec3)>, SceneError> {
        let mut per: std::collections::BTreeMap<usize, (Vec3, Vec3)> = Default::default();
        for (k, l) in f.loads.iter().enumerate() {
            let t = format!("loads[{k}]");
            let force = self.finite3(&format!("{t}.force"), l.force)?;
            let torque = self.finite3(&format!("{t}.torque"), l.torque)?;
            if l.spheres.is_empty() {
                return Err(self.invalid(
                    &format!("{t}.spheres"),
                    "[]",
                    "name at least one sphere",
                ));
            }
            for &i in &l.spheres {
                if i < 0 || i as usize >= n {
                    return Err(self.invalid(
                        &format!("{t}.spheres"),
                        i,
                        format!(
                            "no such sphere: the scene has {n} (indices 0 to {})",
                            n.saturating_sub(1)
                        ),
                    ));
                }
                let e = per
                    .entry(i as usize)
                    .or_insert((Vec3::zeros(), Vec3::zeros()));
                e.0 += force;
                e.1 += torque;
            }
        }
        Ok(per.into_iter().map(|(i, (f, t))| (i, f, t)).collect())
    }

    fn materials(&self, f: &SceneFile) -> Result<Vec<Material>, SceneError> {
        if f.materials.is_empty() {
            return Err(SceneError::Parse {
                at: self.at("materials"),
                message: "at least one [[materials]] is needed".into(),
            });
        }
        let mut out: Vec<Material> = Vec::new();
        for (i, m) in f.materials.iter().enumerate() {
            let p = |k: &str| format!("materials[{i}].{k}");
            if out.iter().any(|o| o.name == m.name) {
                return Err(self.invalid(&p("name"), format!("\"{}\"", m.name), "defined twice"));
            }
            let density = self.positive(&p("density"), m.density)?;
            let model = match m.model.as_str() {
                "linear" => {
                    for (k, v) in [
                        ("youngs_modulus", m.youngs_modulus),
                        ("poisson_ratio", m.poisson_ratio),
                    ] {
                        if let Some(v) = v {
                            return Err(self.invalid(
                                &p(k),
                                v,
                                "belongs to model = \"hertz-mindlin\", not \"linear\"",
                            ));
                        }
                    }
                    let kn = m.kn.ok_or_else(|| {
                        self.invalid(&p("kn"), "(missing)", "model = \"linear\" needs kn [N/m]")
                    })?;
                    let kn = self.positive(&p("kn"), kn)?;
                    let ks = self.non_negative(&p("ks"), m.ks.unwrap_or(kn))?;
                    MaterialModel::Linear { kn, ks }
                }
                "hertz-mindlin" => {
                    for (k, v) in [("kn", m.kn), ("ks", m.ks)] {
                        if let Some(v) = v {
                            return Err(self.invalid(
                                &p(k),
                                v,
                                "belongs to model = \"linear\", not \"hertz-mindlin\"",
                            ));
                        }
                    }
                    let e = m.youngs_modulus.ok_or_else(|| {
                        self.invalid(
                            &p("youngs_modulus"),
                            "(missing)",
                            "model = \"hertz-mindlin\" needs youngs_modulus [Pa]",
                        )
                    })?;
                    let e = self.positive(&p("youngs_modulus"), e)?;
                    let nu = m.poisson_ratio.ok_or_else(|| {
                        self.invalid(
                            &p("poisson_ratio"),
                            "(missing)",
                            "model = \"hertz-mindlin\" needs poisson_ratio",
                        )
                    })?;
                    if !(nu > -1.0 && nu < 0.5) {
                        return Err(self.invalid(&p("poisson_ratio"), nu, "must be in (-1, 0.5)"));
                    }
                    MaterialModel::HertzMindlin {
                        youngs_modulus: e,
                        poisson_ratio: nu,
                    }
                }
                other => {
                    return Err(self.invalid(
                        &p("model"),
                        format!("\"{other}\""),
                        "must be \"linear\" or \"hertz-mindlin\"",
                    ));
                }
            };
            let friction = self.non_negative(&p("friction"), m.friction)?;
            let rolling_friction = self.non_negative(&p("rolling_friction"), m.rolling_friction)?;
            let law = match model {
                MaterialModel::Linear { .. } => NormalLaw::Linear,
                MaterialModel::HertzMindlin { .. } => NormalLaw::Hertz,
            };
            let damping_ratio_normal = match (m.restitution, m.damping_ratio_normal) {
                (Some(_), Some(z)) => {
                    return Err(self.invalid(
                        &p("damping_ratio_normal"),
                        z,
                        "give restitution or damping_ratio_normal, not both",
                    ));
                }
                (Some(e), None) => {
                    damping::damping_ratio_for_restitution(law, e, m.clip_attractive)
                        .map_err(|why| self.invalid(&p("restitution"), e, why))?
                }
                (None, Some(z)) => self.non_negative(&p("damping_ratio_normal"), z)?,
                (None, None) => 0.0,
            };
            let damping_ratio_shear =
                self.non_negative(&p("damping_ratio_shear"), m.damping_ratio_shear)?;
            if !(0.0..1.0).contains(&m.local_damping) {
                return Err(self.invalid(
                    &p("local_damping"),
                    m.local_damping,
                    "must be in [0, 1)",
                ));
            }
            if let Some(first) = out.first()
                && std::mem::discriminant(&first.model) != std::mem::discriminant(&model)
            {
                return Err(self.invalid(
                    &p("model"),
                    format!("\"{}\"", m.model),
                    format!(
                        "all materials of a scene share one contact model; \"{}\" differs",
                        first.name
                    ),
                ));
            }
            out.push(Material {
                name: m.name.clone(),
                density,
                model,
                friction,
                rolling_friction,
                damping_ratio_normal,
                damping_ratio_shear,
                clip_attractive: m.clip_attractive,
                local_damping: m.local_damping,
            });
        }
        Ok(out)
    }

    fn sizes(
        &self,
        table: &str,
        radius: Option<f64>,
        range: Option<[f64; 2]>,
        mix: &Option<Vec<[f64; 2]>>,
    ) -> Result<SizeDistribution, SceneError> {
        let given = radius.is_some() as u8 + range.is_some() as u8 + mix.is_some() as u8;
        if given != 1 {
            return Err(self.invalid(
                &format!("{table}.radius"),
                format!("{given} size fields"),
                "give exactly one of radius, radius_range, radius_mix",
            ));
        }
        if let Some(r) = radius {
            return Ok(SizeDistribution::Fixed(
                self.positive(&format!("{table}.radius"), r)?,
            ));
        }
        if let Some([a, b]) = range {
            let field = format!("{table}.radius_range");
            if !(a.is_finite() && b.is_finite() && a > 0.0 && b >= a) {
                return Err(self.invalid(
                    &field,
                    format!("[{a}, {b}]"),
                    "must be [min, max] with 0 < min <= max",
                ));
            }
            return Ok(SizeDistribution::Uniform(a, b));
        }
        let field = format!("{table}.radius_mix");
        let m = mix.as_deref().unwrap_or(&[]);
        if m.is_empty() {
            return Err(self.invalid(&field, "[]", "needs at least one [radius, number_fraction]"));
        }
        for &[r, w] in m {
            if !(r.is_finite() && r > 0.0 && w.is_finite() && w > 0.0) {
                return Err(self.invalid(
                    &field,
                    format!("[{r}, {w}]"),
                    "radius and number fraction must be positive",
                ));
            }
        }
        Ok(SizeDistribution::Mix(
            m.iter().map(|&[r, w]| (r, w)).collect(),
        ))
    }

    /// Every sphere of the particle tables, in table order. In 2D (`planar` = the thickness t) each is a disc of
    /// mass rho pi r^2 t and moment of inertia m r^2 / 2; lattices and random fills lie in the plane z = 0.
    fn spheres(
        &self,
        f: &SceneFile,
        materials: &[Material],
        planar: Option<f64>,
    ) -> Result<(Vec<SphereInit>, Provenance), SceneError> {
        let mut spheres = Vec::new();
        let mut prov = Provenance::default();
        let push = |spheres: &mut Vec<SphereInit>,
                    position: Vec3,
                    radius: f64,
                    material: usize,
                    velocity: Vec3,
                    spin: Vec3,
                    fixed: bool| {
            let (mass, inertia) = body_mass(materials[material].density, radius, planar);
            spheres.push(SphereInit {
                position,
                velocity,
                spin,
                radius,
                material,
                fixed,
                mass,
                inertial_mass: mass,
                inertia,
            });
        };
        for (i, s) in f.particles.sphere.iter().enumerate() {
            let t = format!("particles.sphere[{i}]");
            let position = self.finite3(&format!("{t}.position"), s.position)?;
            let radius = self.positive(&format!("{t}.radius"), s.radius)?;
            let material = self.material_index(&format!("{t}.material"), &s.material, materials)?;
            let velocity = self.finite3(&format!("{t}.velocity"), s.velocity)?;
            let spin = self.finite3(&format!("{t}.spin"), s.spin)?;
            push(
                &mut spheres,
                position,
                radius,
                material,
                velocity,
                spin,
                s.fixed,
            );
            let g = prov.group(t.clone(), self.at(&t), None);
            prov.of.push((g, 0));
        }
        for (i, c) in f.particles.csv.iter().enumerate() {
            let t = format!("particles.csv[{i}]");
            let default_material = match &c.material {
                Some(m) => Some(self.material_index(&format!("{t}.material"), m, materials)?),
                None => None,
            };
            let csv_path = self.path.parent().unwrap_or(Path::new(".")).join(&c.file);
            if !csv_path.is_file() {
                return Err(self.invalid(
                    &format!("{t}.file"),
                    format!("\"{}\"", c.file),
                    format!("no such file: {}", csv_path.display()),
                ));
            }
            let rows = particle_csv::read(&csv_path, materials, default_material)?;
            let lines = rows.iter().map(|r| r.line).collect();
            let g = prov.group(
                csv_path.display().to_string(),
                Location {
                    file: csv_path.clone(),
                    line: None,
                },
                Some(lines),
            );
            for (k, row) in rows.into_iter().enumerate() {
                push(
                    &mut spheres,
                    row.position,
                    row.radius,
                    row.material,
                    row.velocity,
                    row.spin,
                    row.fixed,
                );
                prov.of.push((g, k as u32));
            }
        }
        for (i, l) in f.particles.lattice.iter().enumerate() {
            let t = format!("particles.lattice[{i}]");
            let origin = self.finite3(&format!("{t}.origin"), l.origin)?;
            let counts = self.lattice_counts(&t, l.counts, 1, planar)?;
            let spacing = self.positive(&format!("{t}.spacing"), l.spacing)?;
            let jitter = self.non_negative(&format!("{t}.jitter"), l.jitter)?;
            let sizes = self.sizes(&t, l.radius, l.radius_range, &l.radius_mix)?;
            if 2.0 * (sizes.max_radius() + jitter) > spacing * (1.0 + self_max_overlap(f)) {
                return Err(self.invalid(
                    &format!("{t}.spacing"),
                    spacing,
                    format!(
                        "neighbours may overlap: need spacing >= 2 (max radius + jitter) = {}",
                        2.0 * (sizes.max_radius() + jitter)
                    ),
                ));
            }
            let material = self.material_index(&format!("{t}.material"), &l.material, materials)?;
            let velocity = self.finite3(&format!("{t}.velocity"), l.velocity)?;
            let spin = self.finite3(&format!("{t}.spin"), l.spin)?;
            let g = prov.group(t.clone(), self.at(&t), None);
            for (k, (mut p, r)) in
                generate::lattice(origin, counts, spacing, jitter, l.seed, &sizes)
                    .into_iter()
                    .enumerate()
            {
                if planar.is_some() {
                    p.z = 0.0;
                }
                push(&mut spheres, p, r, material, velocity, spin, l.fixed);
                prov.of.push((g, k as u32));
            }
        }
        for (i, r) in f.particles.random.iter().enumerate() {
            let t = format!("particles.random[{i}]");
            let lo = self.finite3(&format!("{t}.box_min"), r.box_min)?;
            let hi = self.finite3(&format!("{t}.box_max"), r.box_max)?;
            let sizes = self.sizes(&t, r.radius, r.radius_range, &r.radius_mix)?;
            if (0..3 - planar.is_some() as usize).any(|c| hi[c] - lo[c] <= 2.0 * sizes.max_radius())
            {
                return Err(self.invalid(
                    &format!("{t}.box_max"),
                    format!("{:?}", r.box_max),
                    format!(
                        "the box must be wider than the largest diameter {} on every axis",
                        2.0 * sizes.max_radius()
                    ),
                ));
            }
            if r.count > MAX_SPHERES as i64 {
                return Err(self.invalid(
                    &format!("{t}.count"),
                    r.count,
                    format!("more than {MAX_SPHERES} spheres"),
                ));
            }
            if r.count < 0 {
                return Err(self.invalid(
                    &format!("{t}.count"),
                    r.count,
                    "must be zero or positive",
                ));
            }
            if r.max_attempts <= 0 {
                return Err(self.invalid(
                    &format!("{t}.max_attempts"),
                    r.max_attempts,
                    "must be positive",
                ));
            }
            let material = self.material_index(&format!("{t}.material"), &r.material, materials)?;
            let velocity = self.finite3(&format!("{t}.velocity"), r.velocity)?;
            let spin = self.finite3(&format!("{t}.spin"), r.spin)?;
            let placed = generate::random_fill(lo, hi, r.count as usize, &sizes, r.seed, r.max_attempts as usize, planar.is_some())
                .map_err(|s| {
                    self.invalid(
                        &format!("{t}.count"),
                        r.count,
                        format!(
                            "only {} of {} spheres fit after {} attempts (packing fraction {:.3}); enlarge the box or lower count",
                            s.placed, s.requested, r.max_attempts, s.packing_fraction
                        ),
                    )
                })?;
            let g = prov.group(t.clone(), self.at(&t), None);
            for (k, (p, rad)) in placed.into_iter().enumerate() {
                push(&mut spheres, p, rad, material, velocity, spin, false);
                prov.of.push((g, k as u32));
            }
        }
        Ok((spheres, prov))
    }

    /// The translation part of a wall's motion, validated.
    fn motion(
        &self,
        t: &str,
        velocity: [f64; 3],
        ramp_time: f64,
        amplitude: [f64; 3],
        frequency: f64,
        phase: f64,
    ) -> Result<WallMotion, SceneError> {
        let phase_ok = phase.is_finite();
        if !phase_ok {
            return Err(self.invalid(&format!("{t}.phase"), phase, "must be finite"));
        }
        Ok(WallMotion {
            velocity: self.finite3(&format!("{t}.velocity"), velocity)?,
            ramp_time: self.non_negative(&format!("{t}.ramp_time"), ramp_time)?,
            amplitude: self.finite3(&format!("{t}.amplitude"), amplitude)?,
            frequency: self.non_negative(&format!("{t}.frequency"), frequency)?,
            phase,
            ..WallMotion::default()
        })
    }

    /// `[[walls.mesh]]`: each STL file read (ASCII or binary; identical corners shared), scaled, moved, its
    /// degenerate triangles dropped, and its grid built for spheres up to `r_max`.
    fn meshes(
        &self,
        f: &SceneFile,
        materials: &[Material],
        planar: bool,
        r_max: f64,
    ) -> Result<Vec<Mesh>, SceneError> {
        let mut out = Vec::new();
        for (i, m) in f.walls.mesh.iter().enumerate() {
            let t = format!("walls.mesh[{i}]");
            if planar {
                return Err(self.invalid(
                    &format!("{t}.file"),
                    format!("\"{}\"", m.file),
                    "dimension = 2: mesh walls are 3D (use plane walls for the lines of a 2D scene)",
                ));
            }
            let material = self.material_index(&format!("{t}.material"), &m.material, materials)?;
            let scale = self.positive(&format!("{t}.scale"), m.scale.unwrap_or(1.0))?;
            let offset = self.finite3(&format!("{t}.offset"), m.offset)?;
            let path = self.path.parent().unwrap_or(Path::new(".")).join(&m.file);
            let bad =
                |why: String| self.invalid(&format!("{t}.file"), format!("\"{}\"", m.file), why);
            let mut file = std::fs::File::open(&path)
                .map_err(|e| bad(format!("cannot open {}: {e}", path.display())))?;
            let stl = stl_io::read_stl(&mut file).map_err(|e| {
                bad(format!(
                    "{} is not a readable STL file: {e}",
                    path.display()
                ))
            })?;
            let vertices: Vec<Vec3> = stl
                .vertices
                .iter()
                .map(|v| Vec3::new(v[0] as f64, v[1] as f64, v[2] as f64) * scale + offset)
                .collect();
            if let Some(v) = vertices.iter().find(|v| !v.iter().all(|x| x.is_finite())) {
                return Err(bad(format!("a vertex is not finite: {v:?}")));
            }
            let size = point_bounds_of(&vertices).map_or(0.0, |(lo, hi)| (hi - lo).norm());
            let triangles: Vec<[u32; 3]> = stl
                .faces
                .iter()
                .map(|f| f.vertices.map(|k| k as u32))
                .filter(|c| {
                    let [a, b, d] = c.map(|k| vertices[k as usize]);
                    (b - a).cross(&(d - a)).norm() > 1e-12 * size * size
                })
                .collect();
            if triangles.is_empty() {
                return Err(bad("has no triangles of non-zero area".into()));
            }
            let mut motion = self.motion(
                &t,
                m.velocity,
                m.ramp_time,
                m.amplitude,
                m.frequency,
                m.phase,
            )?;
            motion.spin = self.finite3(&format!("{t}.spin"), m.spin)?;
            motion.start = self.non_negative(&format!("{t}.start"), m.start)?;
            motion.pivot = match m.pivot {
                Some(q) => self.finite3(&format!("{t}.pivot"), q)?,
                None => vertices.iter().sum::<Vec3>() / vertices.len() as f64,
            };
            let grid = crate::physics::mesh::MeshGrid::new(&vertices, &triangles, r_max);
            let servo = match &m.servo {
                None => None,
                Some(v) => {
                    let ts = format!("{t}.servo");
                    // Named as the table names it (servo_law would call it the stress).
                    self.non_negative(&format!("{ts}.force"), v.force)?;
                    let law = self.servo_law(
                        &ts,
                        v.force,
                        v.gain,
                        v.max_velocity,
                        (v.from, v.until),
                        (v.amplitude, v.frequency),
                    )?;
                    let axis = self.finite3(&format!("{ts}.axis"), v.axis)?;
                    if axis.norm() == 0.0 {
                        return Err(self.invalid(
                            &format!("{ts}.axis"),
                            format!("{:?}", v.axis),
                            "must not be zero",
                        ));
                    }
                    if motion.spin != Vec3::zeros() {
                        return Err(self.invalid(
                            &format!("{t}.spin"),
                            format!("{:?}", m.spin),
                            "a force-controlled mesh keeps its orientation (no spin)",
                        ));
                    }
                    Some(MeshServo {
                        law,
                        axis: axis.normalize(),
                    })
                }
            };
            out.push(Mesh {
                name: format!("{t} ({})", m.file),
                vertices,
                triangles,
                grid,
                motion,
                material,
                deformable: m.deformable,
                servo,
            });
        }
        Ok(out)
    }

    /// A servo table's law, validated (`t` names the table).
    #[allow(clippy::too_many_arguments)]
    fn servo_law(
        &self,
        t: &str,
        stress: f64,
        gain: Option<f64>,
        max_velocity: f64,
        (from, until): (f64, Option<f64>),
        (amplitude, frequency): (f64, f64),
    ) -> Result<crate::physics::servo::Servo, SceneError> {
        let gain = gain.unwrap_or(0.8);
        if !(gain > 0.0 && gain <= 1.0) {
            return Err(self.invalid(
                &format!("{t}.gain"),
                gain,
                "must be in (0, 1] (PFC's alpha; 0.8 by default)",
            ));
        }
        let from = self.non_negative(&format!("{t}.from"), from)?;
        let until = until.unwrap_or(f64::INFINITY);
        if until.is_nan() || until <= from {
            return Err(self.invalid(&format!("{t}.until"), until, "must be later than from"));
        }
        let stress = self.non_negative(&format!("{t}.stress"), stress)?;
        let amplitude = self.non_negative(&format!("{t}.amplitude"), amplitude)?;
        if amplitude > stress {
            return Err(self.invalid(
                &format!("{t}.amplitude"),
                amplitude,
                format!("must not exceed the mean target ({stress}): the target would pull"),
            ));
        }
        Ok(crate::physics::servo::Servo {
            stress,
            gain,
            max_velocity: self.positive(&format!("{t}.max_velocity"), max_velocity)?,
            from,
            until,
            amplitude,
            frequency: self.non_negative(&format!("{t}.frequency"), frequency)?,
        })
    }

    /// The faces a box table names, as indices 0..6 (-x, +x, -y, +y, -z, +z).
    fn face_indices(
        &self,
        field: &str,
        names: &[String],
        planar: bool,
    ) -> Result<Vec<usize>, SceneError> {
        const FACES: [&str; 6] = ["-x", "+x", "-y", "+y", "-z", "+z"];
        let mut out = Vec::new();
        for o in names {
            let Some(k) = FACES.iter().position(|f| f == o) else {
                return Err(self.invalid(
                    field,
                    format!("\"{o}\""),
                    "faces are \"-x\", \"+x\", \"-y\", \"+y\", \"-z\", \"+z\"",
                ));
            };
            if planar && k >= 4 {
                return Err(self.invalid(
                    field,
                    format!("\"{o}\""),
                    "dimension = 2: a box has no z faces",
                ));
            }
            out.push(k);
        }
        Ok(out)
    }

    /// Plane walls, then the faces of each box (in 2D a box is the rectangle of its x and y faces).
    fn walls(
        &self,
        f: &SceneFile,
        materials: &[Material],
        planar: bool,
    ) -> Result<(Vec<Wall>, Vec<BoxWalls>), SceneError> {
        let mut walls = Vec::new();
        for (i, p) in f.walls.plane.iter().enumerate() {
            let t = format!("walls.plane[{i}]");
            let normal = self.finite3(&format!("{t}.normal"), p.normal)?;
            if normal.norm() == 0.0 {
                return Err(self.invalid(
                    &format!("{t}.normal"),
                    format!("{:?}", p.normal),
                    "must not be zero",
                ));
            }
            let point = self.finite3(&format!("{t}.point"), p.point)?;
            let mut motion = self.motion(
                &t,
                p.velocity,
                p.ramp_time,
                p.amplitude,
                p.frequency,
                p.phase,
            )?;
            motion.spin = self.finite3(&format!("{t}.spin"), p.spin)?;
            motion.pivot = match p.pivot {
                Some(q) => self.finite3(&format!("{t}.pivot"), q)?,
                None => point,
            };
            motion.start = self.non_negative(&format!("{t}.start"), p.start)?;
            let servo = match &p.servo {
                None => None,
                Some(v) => {
                    let ts = format!("{t}.servo");
                    let law = self.servo_law(
                        &ts,
                        v.stress,
                        v.gain,
                        v.max_velocity,
                        (v.from, v.until),
                        (v.amplitude, v.frequency),
                    )?;
                    let Some(area) = v.area else {
                        return Err(self.invalid(
                            &format!("{ts}.area"),
                            "(missing)",
                            "a servo plane needs the area its stress acts on [m^2]",
                        ));
                    };
                    if motion.spin != Vec3::zeros() {
                        return Err(self.invalid(
                            &format!("{t}.spin"),
                            format!("{:?}", p.spin),
                            "a servo-controlled wall keeps its orientation (no spin)",
                        ));
                    }
                    Some(WallServo {
                        law,
                        area: Some(self.positive(&format!("{ts}.area"), area)?),
                    })
                }
            };
            walls.push(Wall {
                name: t.clone(),
                point,
                normal: normal.normalize(),
                motion,
                material: self.material_index(&format!("{t}.material"), &p.material, materials)?,
                deformable: p.deformable,
                bounds: None,
                face: None,
                servo,
            });
        }
        let mut boxes = Vec::new();
        for (i, b) in f.walls.boxes.iter().enumerate() {
            let t = format!("walls.box[{i}]");
            let lo = self.finite3(&format!("{t}.min"), b.min)?;
            let hi = self.finite3(&format!("{t}.max"), b.max)?;
            if (0..3).any(|c| hi[c] <= lo[c]) {
                return Err(self.invalid(
                    &format!("{t}.max"),
                    format!("{:?}", b.max),
                    "must exceed min on every axis",
                ));
            }
            const FACES: [&str; 6] = ["-x", "+x", "-y", "+y", "-z", "+z"];
            let open = self.face_indices(&format!("{t}.open"), &b.open, false)?;
            let material = self.material_index(&format!("{t}.material"), &b.material, materials)?;
            let mut motion = self.motion(
                &t,
                b.velocity,
                b.ramp_time,
                b.amplitude,
                b.frequency,
                b.phase,
            )?;
            motion.start = self.non_negative(&format!("{t}.start"), b.start)?;
            // Per-face servos and moves.
            let mut servo: [Option<WallServo>; 6] = [None; 6];
            for (j, v) in b.servo.iter().enumerate() {
                let ts = format!("{t}.servo[{j}]");
                let law = self.servo_law(
                    &ts,
                    v.stress,
                    v.gain,
                    v.max_velocity,
                    (v.from, v.until),
                    (v.amplitude, v.frequency),
                )?;
                for k in self.face_indices(&format!("{ts}.faces"), &v.faces, planar)? {
                    if servo[k].is_some() || open.contains(&k) {
                        return Err(self.invalid(
                            &format!("{ts}.faces"),
                            format!("\"{}\"", FACES[k]),
                            "names a face that is open or already has a servo",
                        ));
                    }
                    servo[k] = Some(WallServo { law, area: None });
                }
            }
            let mut moved: [Option<WallMotion>; 6] = [None; 6];
            for (j, m) in b.moves.iter().enumerate() {
                let tm = format!("{t}.move[{j}]");
                if !motion.is_rest() {
                    return Err(self.invalid(
                        &format!("{tm}.faces"),
                        format!("{:?}", m.faces),
                        "a box that moves as a whole (velocity, amplitude) cannot also move single faces",
                    ));
                }
                if !m.speed.is_finite() {
                    return Err(self.invalid(&format!("{tm}.speed"), m.speed, "must be finite"));
                }
                let start = self.non_negative(&format!("{tm}.start"), m.start)?;
                let ramp_time = self.non_negative(&format!("{tm}.ramp_time"), m.ramp_time)?;
                for k in self.face_indices(&format!("{tm}.faces"), &m.faces, planar)? {
                    if moved[k].is_some() || open.contains(&k) {
                        return Err(self.invalid(
                            &format!("{tm}.faces"),
                            format!("\"{}\"", FACES[k]),
                            "names a face that is open or already moves",
                        ));
                    }
                    let mut v = Vec3::zeros();
                    v[k / 2] = if k % 2 == 0 { m.speed } else { -m.speed };
                    moved[k] = Some(WallMotion {
                        velocity: v,
                        ramp_time,
                        start,
                        ..WallMotion::default()
                    });
                }
            }
            let mut faces = [None; 6];
            for (k, face) in FACES.iter().enumerate() {
                if open.contains(&k) || (planar && k >= 4) {
                    continue;
                }
                let axis = k / 2;
                let lower = k % 2 == 0;
                let mut normal = Vec3::zeros();
                normal[axis] = if lower { 1.0 } else { -1.0 };
                let point = if lower { lo } else { hi };
                let m = moved[k].unwrap_or(motion);
                faces[k] = Some(walls.len());
                walls.push(Wall {
                    name: format!("{t} {face}"),
                    point,
                    normal,
                    motion: m,
                    material,
                    deformable: b.deformable,
                    bounds: Some((lo, hi)),
                    face: Some((i, k)),
                    servo: servo[k],
                });
            }
            boxes.push(BoxWalls {
                min: lo,
                max: hi,
                faces,
                strain_from: self.non_negative(&format!("{t}.strain_from"), b.strain_from)?,
            });
        }
        Ok((walls, boxes))
    }

    /// 2D: everything lies in and acts within the plane z = 0 (discs move in x and y and turn about z).
    fn check_planar(
        &self,
        f: &SceneFile,
        gravity: Vec3,
        spheres: &[SphereInit],
        prov: &Provenance,
        walls: &[Wall],
        loads: &[(usize, Vec3, Vec3)],
    ) -> Result<(), SceneError> {
        const WHY: &str = "dimension = 2";
        if gravity.z != 0.0 {
            return Err(self.invalid(
                "simulation.gravity",
                format!("{:?}", gravity.as_slice()),
                format!("{WHY}: gravity lies in the x-y plane (z component 0)"),
            ));
        }
        for (i, b) in spheres.iter().enumerate() {
            let bad = if b.position.z != 0.0 {
                Some(("centre", b.position, "z = 0"))
            } else if b.velocity.z != 0.0 {
                Some(("velocity", b.velocity, "a z component of 0"))
            } else if b.spin.x != 0.0 || b.spin.y != 0.0 {
                Some(("spin", b.spin, "only a z component (rotation in the plane)"))
            } else {
                None
            };
            if let Some((what, v, need)) = bad {
                let (label, at) = prov.describe(i);
                return Err(SceneError::Invalid {
                    at,
                    field: label,
                    value: format!("{what} {:?}", v.as_slice()),
                    reason: format!("{WHY}: a disc needs {need}"),
                });
            }
        }
        for w in walls {
            let m = &w.motion;
            let bad = if w.normal.z != 0.0 {
                Some((
                    "normal",
                    w.normal,
                    "a z component of 0 (a line in the plane)",
                ))
            } else if m.velocity.z != 0.0 {
                Some(("velocity", m.velocity, "a z component of 0"))
            } else if m.amplitude.z != 0.0 {
                Some(("amplitude", m.amplitude, "a z component of 0"))
            } else if m.spin.x != 0.0 || m.spin.y != 0.0 {
                Some(("spin", m.spin, "only a z component"))
            } else {
                None
            };
            if let Some((what, v, need)) = bad {
                let table = w.name.split(' ').next().unwrap_or(&w.name);
                return Err(self.invalid(
                    &format!("{table}.{what}"),
                    format!("{:?}", v.as_slice()),
                    format!("{WHY}: the wall needs {need}"),
                ));
            }
        }
        for &(i, force, torque) in loads {
            if force.z != 0.0 || torque.x != 0.0 || torque.y != 0.0 {
                return Err(self.invalid(
                    "loads",
                    format!(
                        "force {:?}, torque {:?} on sphere {i}",
                        force.as_slice(),
                        torque.as_slice()
                    ),
                    format!("{WHY}: loads act in the plane (force z = 0, torque about z only)"),
                ));
            }
        }
        if f.fluid.is_some() {
            return Err(self.invalid(
                "fluid",
                "[fluid]",
                format!("{WHY}: drag and buoyancy are modelled for spheres only"),
            ));
        }
        if let Some(p) = &f.periodic
            && p.axes.iter().any(|a| a == "z")
        {
            return Err(self.invalid(
                "periodic.axes",
                "\"z\"",
                format!("{WHY}: only x and y can be periodic"),
            ));
        }
        for (k, m) in f.output.measure.iter().enumerate() {
            if let Some(c) = m.centre.filter(|c| c[2] != 0.0) {
                return Err(self.invalid(
                    &format!("output.measure[{k}].centre"),
                    format!("{c:?}"),
                    format!("{WHY}: a measurement circle is centred in the plane z = 0"),
                ));
            }
        }
        Ok(())
    }

    fn check_initial_state(
        &self,
        spheres: &[SphereInit],
        prov: &Provenance,
        walls: &[Wall],
        max_overlap: f64,
        clumps: &[Clump],
    ) -> Result<(), SceneError> {
        let clump_of = Clump::membership(clumps, spheres.len());
        for (i, s) in spheres.iter().enumerate() {
            for w in walls {
                let d = (s.position - w.point).dot(&w.normal);
                if d < s.radius * (1.0 - max_overlap) {
                    let (label, at) = prov.describe(i);
                    return Err(SceneError::Invalid {
                        at,
                        field: label,
                        value: format!("centre {:?}, radius {}", s.position.as_slice(), s.radius),
                        reason: format!(
                            "outside or too deep into wall {} (centre {:.4e} m in front of it; at most {:.0} % overlap allowed)",
                            w.name,
                            d,
                            100.0 * max_overlap
                        ),
                    });
                }
            }
        }
        let positions: Vec<Vec3> = spheres.iter().map(|s| s.position).collect();
        let radii: Vec<f64> = spheres.iter().map(|s| s.radius).collect();
        for (i, j) in
            crate::physics::cell_grid::CellGrid::build(&positions, &radii).pairs(&positions, &radii)
        {
            // Members of one clump overlap by design.
            if !clump_of.is_empty()
                && clump_of[i as usize] != u32::MAX
                && clump_of[i as usize] == clump_of[j as usize]
            {
                continue;
            }
            let (a, b) = (&spheres[i as usize], &spheres[j as usize]);
            let overlap = a.radius + b.radius - (a.position - b.position).norm();
            let allowed = max_overlap * a.radius.min(b.radius);
            if overlap > allowed {
                let ((p_label, p_at), (q_label, q_at)) =
                    (prov.describe(i as usize), prov.describe(j as usize));
                return Err(SceneError::Invalid {
                    at: q_at,
                    field: q_label,
                    value: format!("centre {:?}, radius {}", b.position.as_slice(), b.radius),
                    reason: format!(
                        "overlaps {p_label} ({p_at}) by {overlap:.3e} m, more than simulation.max_initial_overlap = {max_overlap} of the smaller radius"
                    ),
                });
            }
        }
        Ok(())
    }

    fn output(&self, f: &SceneFile, steps: u64, dt: f64) -> Result<OutputSpec, SceneError> {
        let o = &f.output;
        let every = match (o.every, o.interval) {
            (Some(_), Some(i)) => {
                return Err(self.invalid("output.interval", i, "give every or interval, not both"));
            }
            (Some(n), None) if n > 0 => n as u64,
            (Some(n), None) => {
                return Err(self.invalid("output.every", n, "must be a positive number of steps"));
            }
            (None, Some(i)) => (self.positive("output.interval", i)? / dt).round().max(1.0) as u64,
            (None, None) => (steps / 100).max(1),
        };
        let (mut snapshots, mut vtk, mut lammps, mut contacts) = (true, false, false, false);
        if let Some(formats) = &o.formats {
            snapshots = false;
            for fmt in formats {
                match fmt.as_str() {
                    "csv" => snapshots = true,
                    "vtk" => vtk = true,
                    "lammps" => lammps = true,
                    "contacts" => contacts = true,
                    other => {
                        return Err(self.invalid(
                            "output.formats",
                            format!("\"{other}\""),
                            "supported formats: \"csv\", \"vtk\", \"lammps\", \"contacts\"",
                        ));
                    }
                }
            }
        }
        let mut regions: Vec<Region> = Vec::new();
        for (k, m) in o.measure.iter().enumerate() {
            let t = format!("output.measure[{k}]");
            let name_ok = !m.name.is_empty()
                && m.name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            if !name_ok {
                return Err(self.invalid(
                    &format!("{t}.name"),
                    format!("\"{}\"", m.name),
                    "must be letters, digits, '_' or '-' (it names series.csv columns)",
                ));
            }
            if regions.iter().any(|r| r.name == m.name) {
                return Err(self.invalid(
                    &format!("{t}.name"),
                    format!("\"{}\"", m.name),
                    "another measurement region has this name",
                ));
            }
            let shape = match (m.centre, m.radius, m.min, m.max) {
                (Some(c), Some(r), None, None) => Shape::Sphere {
                    centre: self.finite3(&format!("{t}.centre"), c)?,
                    radius: self.positive(&format!("{t}.radius"), r)?,
                },
                (None, None, Some(lo), Some(hi)) => {
                    let (min, max) = (
                        self.finite3(&format!("{t}.min"), lo)?,
                        self.finite3(&format!("{t}.max"), hi)?,
                    );
                    if (0..3).any(|c| max[c] <= min[c]) {
                        return Err(self.invalid(
                            &format!("{t}.max"),
                            format!("{hi:?}"),
                            "must exceed min on every axis",
                        ));
                    }
                    Shape::Box { min, max }
                }
                _ => {
                    return Err(self.invalid(
                        &t,
                        format!("\"{}\"", m.name),
                        "give either centre and radius (a sphere) or min and max (a box)",
                    ));
                }
            };
            regions.push(Region {
                name: m.name.clone(),
                shape,
            });
        }
        let stem = self
            .path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scene");
        let dir = o
            .dir
            .as_ref()
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("out").join(stem));
        let heap = match o.heap {
            Some(p) => Some(self.finite3("output.heap", p)?),
            None => None,
        };
        Ok(OutputSpec {
            dir,
            every,
            snapshots,
            vtk,
            lammps,
            contacts,
            regions,
            heap,
            plots: o
                .plot
                .iter()
                .map(|p| Plot {
                    file: p.file.clone(),
                    x: p.x.clone(),
                    y: p.y.clone(),
                    from: p.from,
                })
                .collect(),
        })
    }
}

/// The scene's allowed initial overlap (used before the value is validated, for the lattice spacing check).
fn self_max_overlap(f: &SceneFile) -> f64 {
    f.simulation
        .max_initial_overlap
        .unwrap_or(DEFAULT_MAX_INITIAL_OVERLAP)
        .clamp(0.0, 1.0)
}

/// PFC's critical step of one sphere against its stiffest possible partner (any sphere material or wall):
/// sqrt(m/kn) and sqrt(I/(ks r^2)) for linear springs, the Rayleigh step for Hertz–Mindlin.
/// The critical step of the bonded spheres: per sphere, its bonds' normal and bending stiffnesses summed (PFC sums
/// a body's springs), k = sum kn A and k_rot = sum kn I, against its mass and moment of inertia.
fn bond_critical_step(
    spheres: &[SphereInit],
    bonds: &[(u32, u32, crate::physics::bond::BondLaw)],
) -> f64 {
    if bonds.is_empty() {
        return f64::INFINITY;
    }
    let mut k = vec![(0.0, 0.0); spheres.len()];
    // A contact bond has the contact's springs, already in the spheres' own steps.
    for &(i, j, law) in bonds
        .iter()
        .filter(|b| b.2.kind == crate::physics::bond::BondKind::Parallel)
    {
        let r = law.radius_multiplier * spheres[i as usize].radius.min(spheres[j as usize].radius);
        let (area, inertia, _) = crate::physics::bond::bond_section(r, law.thickness);
        for b in [i as usize, j as usize] {
            k[b].0 += law.kn.max(law.ks) * area;
            k[b].1 += law.kn.max(law.ks) * inertia;
        }
    }
    spheres
        .iter()
        .zip(&k)
        .filter(|(_, k)| k.0 > 0.0)
        .map(|(s, k)| (s.inertial_mass / k.0).sqrt().min((s.inertia / k.1).sqrt()))
        .fold(f64::INFINITY, f64::min)
}

/// Mass and moment of inertia of a sphere of radius r, or in 2D (`planar` = thickness t) of a disc: rho pi r^2 t
/// and m r^2 / 2 (PFC2D's discs of unit thickness have t = 1).
pub fn body_mass(density: f64, r: f64, planar: Option<f64>) -> (f64, f64) {
    match planar {
        Some(t) => {
            let m = density * std::f64::consts::PI * r * r * t;
            (m, 0.5 * m * r * r)
        }
        None => {
            let m = density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
            (m, 0.4 * m * r * r)
        }
    }
}

fn sphere_critical_step(
    s: &SphereInit,
    materials: &[Material],
    walls: &[Wall],
    mass: f64,
    inertia: f64,
    planar: Option<f64>,
) -> f64 {
    let own = &materials[s.material];
    match own.model {
        MaterialModel::HertzMindlin {
            youngs_modulus,
            poisson_ratio,
        } => {
            // Rayleigh step with the inertial density (density scaling raises it).
            let density = mass / body_mass(1.0, s.radius, planar).0;
            timestep::rayleigh_step(s.radius, density, youngs_modulus, poisson_ratio)
        }
        MaterialModel::Linear { .. } => {
            let partners = materials.iter().map(|m| mix(own, m, false)).chain(
                walls
                    .iter()
                    .map(|w| mix(own, &materials[w.material], false)),
            );
            partners
                .map(|law| match law.model {
                    ContactModel::Linear { kn, ks } => {
                        timestep::critical_step_linear(mass, inertia, s.radius, kn, ks)
                    }
                    ContactModel::HertzMindlin { .. } => f64::INFINITY,
                })
                .fold(f64::INFINITY, f64::min)
        }
    }
}
