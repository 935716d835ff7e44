//! What the user describes: the scene file (TOML), its validation, and the resolved `Scene` both engines run.
pub mod error;
pub mod generate;
mod locate;
mod particle_csv;
mod resolve;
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
use resolve::sphere_critical_step;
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
    resolve::Resolver { text, path }.resolve(file)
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
