//! Atomic file writing and the writers of `series.csv`, `particles_NNNNNN.csv` and `summary.json`.
use crate::engine::{ContactRow, Observation, Partner};
use crate::engine::{ContactStats, Energies};
use crate::scene::Scene;
use crate::scene::series::series_header;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error(
        "{dir}: the output directory exists and is not empty; pass --force to write into it, or choose another with --out"
    )]
    Exists { dir: PathBuf },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Write `bytes` to `path` through a temporary file in the same directory and a rename, so that readers never
/// see a half-written file.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    atomic_write_with(path, |w| w.write_all(bytes))
}

/// `atomic_write` of what `fill` writes into a buffered writer (large files are streamed, never held whole).
pub fn atomic_write_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    let err = |source| OutputError::Write {
        path: path.to_path_buf(),
        source,
    };
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("output");
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let written = std::fs::File::create(&tmp).and_then(|f| {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        fill(&mut w)?;
        w.into_inner().map(drop).map_err(|e| e.into_error())
    });
    written
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            err(e)
        })
}

/// Create the output directory; refuse a non-empty existing one unless `force`.
pub fn prepare_dir(dir: &Path, force: bool) -> Result<(), OutputError> {
    if let Ok(entries) = std::fs::read_dir(dir) {
        let paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        if !paths.is_empty() && !force {
            return Err(OutputError::Exists {
                dir: dir.to_path_buf(),
            });
        }
        // --force: remove what an earlier run wrote, so that no stale snapshot is taken for this run's.
        for p in paths {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            let snapshot = ["particles_", "contacts_", "walls_", "meshes_"]
                .iter()
                .any(|p| name.starts_with(p))
                && [".csv", ".vtu", ".lammpstrj", ".png"]
                    .iter()
                    .any(|e| name.ends_with(e));
            if snapshot
                || [
                    "series.csv",
                    "summary.json",
                    "particles.pvd",
                    "walls.pvd",
                    "meshes.pvd",
                    "contacts.pvd",
                    "checkpoint.json",
                ]
                .contains(&name)
            {
                std::fs::remove_file(&p).map_err(|source| OutputError::Write {
                    path: p.clone(),
                    source,
                })?;
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Write {
        path: dir.to_path_buf(),
        source,
    })
}

/// The scene-specific values of a `series.csv` row, in `series_header` order: the force on each wall (minus the
/// sum of its contact forces on the spheres) and each region's measurement.
/// `series` holds the rows before (the last one for the regions' outflow, the boxes' strain references).
pub fn series_extras(
    scene: &Scene,
    obs: &Observation,
    contacts: &[ContactRow],
    series: &mut Series,
) -> Vec<f64> {
    let previous = series.last.clone();
    let previous = previous.as_ref().map(|(t, v)| (*t, v.as_slice()));
    let mut wall_force = vec![crate::Vec3::zeros(); scene.walls.len()];
    for c in contacts {
        if let Partner::Wall(w) = c.partner {
            wall_force[w as usize] -= c.force;
        }
    }
    let mut v: Vec<f64> = wall_force.iter().flat_map(|f| [f.x, f.y, f.z]).collect();
    let mut mesh_force = vec![crate::Vec3::zeros(); scene.meshes.len()];
    for c in contacts {
        if let Partner::Mesh(m) = c.partner {
            mesh_force[m as usize] -= c.force;
        }
    }
    for (m, f) in mesh_force.iter().enumerate() {
        let d = obs.meshes.get(m).copied().unwrap_or_default();
        v.extend([f.x, f.y, f.z, d.x, d.y, d.z]);
    }
    v.extend(wall_stresses(
        scene,
        obs,
        &wall_force,
        &mut series.box_reference,
    ));
    if !scene.output.regions.is_empty() {
        let positions: Vec<crate::Vec3> = obs.spheres.iter().map(|r| r.position).collect();
        let radii: Vec<f64> = scene.spheres.iter().map(|s| s.radius).collect();
        for r in &scene.output.regions {
            v.extend(
                super::measure::measure(r, &positions, &radii, contacts, scene.thickness).values(),
            );
            // The mass of the spheres whose centres are inside, and the rate it falls at since the row before.
            let inside = |p: &crate::Vec3| match scene.thickness {
                Some(_) => r.shape.contains_planar(p),
                None => r.shape.contains(p),
            };
            let mass: f64 = positions
                .iter()
                .zip(&scene.spheres)
                .filter(|(p, _)| inside(p))
                .map(|(_, s)| s.mass)
                .sum();
            let outflow =
                previous.map_or(f64::NAN, |(t, row)| (row[v.len()] - mass) / (obs.time - t));
            v.extend([mass, outflow]);
        }
    }
    if let Some(foot) = scene.output.heap {
        let positions: Vec<crate::Vec3> = obs.spheres.iter().map(|r| r.position).collect();
        let radii: Vec<f64> = scene.spheres.iter().map(|s| s.radius).collect();
        v.push(super::measure::heap_angle(
            &positions,
            &radii,
            foot,
            -scene.gravity,
        ));
    }
    if !scene.bonds.is_empty() || !scene.bond_rules.is_empty() {
        let s = &obs.stats;
        v.extend([s.bonds as f64, s.broken_bonds as f64, s.bond_energy]);
    }
    v
}

/// The `wall<k>_stress` and `box<b>_*` values: each servo wall's or box face's normal stress (compression
/// positive, over its current area), and per box its strains (compression positive), volumetric strain
/// 1 - V/V0, porosity (every sphere counted as inside), mean stress and deviatoric stress (3D: sigma_z - (sigma_x + sigma_y)/2, the axial axis z;
/// 2D: sigma_y - sigma_x), an axis's stress being the mean of its faces'.
fn wall_stresses(
    scene: &Scene,
    obs: &Observation,
    wall_force: &[crate::Vec3],
    reference: &mut [Option<crate::Vec3>],
) -> Vec<f64> {
    let points: Vec<crate::Vec3> = obs.walls.iter().map(|p| p.point).collect();
    let mut stress = vec![f64::NAN; scene.walls.len()];
    let mut v = Vec::new();
    for (k, w) in scene.walls.iter().enumerate() {
        if let Some(area) = w.area(scene, &points) {
            // The force on the wall is minus the contacts' on the spheres: its push into the wall is compression.
            stress[k] = -wall_force[k].dot(&obs.walls[k].normal) / area;
            v.push(stress[k]);
        }
    }
    let dims = if scene.thickness.is_some() { 2 } else { 3 };
    for (b, reference) in scene.boxes.iter().zip(reference.iter_mut()) {
        let extents = b.extents(&points);
        if reference.is_none() && obs.time >= b.strain_from {
            *reference = Some(extents);
        }
        v.extend(extents.iter().take(dims));
        let closed = (0..dims).all(|a| b.faces[2 * a].is_some() && b.faces[2 * a + 1].is_some());
        match reference {
            Some(r) => {
                v.extend((0..dims).map(|a| {
                    if b.faces[2 * a].is_some() && b.faces[2 * a + 1].is_some() {
                        (r[a] - extents[a]) / r[a]
                    } else {
                        f64::NAN
                    }
                }));
                let ratio: f64 = (0..dims).map(|a| extents[a] / r[a]).product();
                v.push(if closed { 1.0 - ratio } else { f64::NAN });
            }
            None => v.extend(std::iter::repeat_n(f64::NAN, dims + 1)),
        }
        let now: f64 = extents.iter().take(dims).product();
        // Every sphere counted as inside (in 2D the disc area, the box's area in the plane).
        let solid: f64 = scene
            .spheres
            .iter()
            .map(|s| match scene.thickness {
                Some(_) => std::f64::consts::PI * s.radius * s.radius,
                None => 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3),
            })
            .sum();
        v.push(if closed { 1.0 - solid / now } else { f64::NAN });
        let axis = |a: usize| {
            let s: Vec<f64> = [b.faces[2 * a], b.faces[2 * a + 1]]
                .iter()
                .flatten()
                .map(|&k| stress[k])
                .collect();
            if s.is_empty() {
                f64::NAN
            } else {
                s.iter().sum::<f64>() / s.len() as f64
            }
        };
        let sigma: Vec<f64> = (0..dims).map(axis).collect();
        v.push(sigma.iter().sum::<f64>() / dims as f64);
        v.push(if dims == 3 {
            sigma[2] - 0.5 * (sigma[0] + sigma[1])
        } else {
            sigma[1] - sigma[0]
        });
    }
    v
}

/// `series.csv`, one row per output step, rewritten atomically whenever it is flushed.
#[derive(Debug)]
pub struct Series {
    path: PathBuf,
    text: String,
    /// The last row's time and scene-specific values.
    last: Option<(f64, Vec<f64>)>,
    /// Per box, its edge lengths its strains are measured from (`BoxWalls::strain_from`; None until then).
    pub box_reference: Vec<Option<crate::Vec3>>,
}

impl Series {
    /// The values of some columns, row by row (NaN where a value does not parse).
    pub fn columns(&self, names: &[&str]) -> Vec<Vec<f64>> {
        let mut lines = self.text.lines();
        let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
        let at: Vec<Option<usize>> = names
            .iter()
            .map(|n| header.iter().position(|h| h == n))
            .collect();
        let mut out = vec![Vec::new(); names.len()];
        for line in lines {
            let cells: Vec<&str> = line.split(',').collect();
            for (k, a) in at.iter().enumerate() {
                let v = a
                    .and_then(|a| cells.get(a))
                    .and_then(|c| c.parse::<f64>().ok())
                    .unwrap_or(f64::NAN);
                out[k].push(v);
            }
        }
        out
    }

    pub fn new(dir: &Path, scene: &Scene) -> Self {
        let header = series_header(scene);
        Series {
            path: dir.join("series.csv"),
            text: format!("{header}\n"),
            last: None,
            box_reference: vec![None; scene.boxes.len()],
        }
    }

    /// The rows an earlier run wrote before `step` (for a resumed run).
    pub fn resume(dir: &Path, scene: &Scene, step: u64) -> Result<Self, OutputError> {
        let path = dir.join("series.csv");
        let text = std::fs::read_to_string(&path).map_err(|source| OutputError::Write {
            path: path.clone(),
            source,
        })?;
        let mut kept = format!("{}\n", series_header(scene));
        for line in text.lines().skip(1) {
            let row_step = line.split(',').nth(1).and_then(|s| s.parse::<u64>().ok());
            if row_step.is_some_and(|s| s < step) {
                kept.push_str(line);
                kept.push('\n');
            }
        }
        let mut series = Series {
            path,
            text: kept,
            last: None,
            box_reference: vec![None; scene.boxes.len()],
        };
        // The boxes' strain references: their lengths at the first row kept at or after `strain_from`.
        let dims = if scene.thickness.is_some() { 2 } else { 3 };
        let axes = ["x", "y", "z"];
        let mut names = vec!["time".to_string()];
        for b in 0..scene.boxes.len() {
            names.extend(axes[..dims].iter().map(|a| format!("box{b}_length_{a}")));
        }
        let refs: Vec<&str> = names.iter().map(|n| n.as_str()).collect();
        let columns = series.columns(&refs);
        for (b, bx) in scene.boxes.iter().enumerate() {
            if let Some(row) = columns[0].iter().position(|&t| t >= bx.strain_from) {
                let mut r = bx.max - bx.min;
                for a in 0..dims {
                    r[a] = columns[1 + b * dims + a][row];
                }
                series.box_reference[b] = Some(r);
            }
        }
        Ok(series)
    }

    /// One row: the common columns, then `extras` (see `series_extras`).
    /// The last row's time and scene-specific values (none yet: None).
    pub fn last(&self) -> Option<(f64, &[f64])> {
        self.last.as_ref().map(|(t, v)| (*t, v.as_slice()))
    }

    pub fn push(&mut self, time: f64, step: u64, e: &Energies, s: &ContactStats, extras: &[f64]) {
        self.last = Some((time, extras.to_vec()));
        let _ = writeln!(
            self.text,
            "{:e},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{:e},{:e}",
            time,
            step,
            e.kinetic,
            e.rotational,
            e.potential,
            e.strain,
            e.dissipated(),
            e.viscous,
            e.local_damping,
            e.friction,
            e.boundary_work,
            e.total(),
            s.contacts,
            s.max_overlap,
            s.max_normal_force
        );
        self.text.pop();
        for x in extras {
            let _ = write!(self.text, ",{x:e}");
        }
        self.text.push('\n');
    }

    pub fn flush(&self) -> Result<(), OutputError> {
        atomic_write(&self.path, self.text.as_bytes())
    }
}

/// The columns of a particle snapshot.
pub const SNAPSHOT_HEADER: &str =
    "id,x,y,z,vx,vy,vz,wx,wy,wz,radius,material,fixed,fx,fy,fz,coordination";

/// `particles_NNNNNN.csv` at the observed step: positions at t, velocities and spins at t (the mean of the two
/// half steps), contact force sum, and the number of contacts.
pub fn write_snapshot(
    dir: &Path,
    scene: &Scene,
    obs: &Observation,
) -> Result<PathBuf, OutputError> {
    let mut text = String::with_capacity(200 * (obs.spheres.len() + 1));
    text.push_str(SNAPSHOT_HEADER);
    text.push('\n');
    for (i, row) in obs.spheres.iter().enumerate() {
        let (p, v, w, f) = (row.position, row.velocity, row.spin, row.force);
        let b = &scene.spheres[i];
        let _ = writeln!(
            text,
            "{i},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{},{:e},{:e},{:e},{}",
            p.x,
            p.y,
            p.z,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z,
            b.radius,
            scene.materials[b.material].name,
            b.fixed as u8,
            f.x,
            f.y,
            f.z,
            row.coordination
        );
    }
    let path = dir.join(format!("particles_{:06}.csv", obs.step));
    atomic_write(&path, text.as_bytes())?;
    Ok(path)
}

/// The columns of a contact-network snapshot.
pub const CONTACTS_HEADER: &str =
    "i,j,kind,px,py,pz,nx,ny,nz,overlap,normal_force,fsx,fsy,fsz,sliding";

/// `contacts_NNNNNN.csv`: one row per contact; `kind` is `sphere` (j is the partner sphere, i < j), `mesh` (j is the
/// mesh's index) or `wall` (j is
/// the wall's index); the normal points from i to j (from the wall to the sphere), the forces act on j.
pub fn write_contacts(
    dir: &Path,
    step: u64,
    contacts: &[ContactRow],
) -> Result<PathBuf, OutputError> {
    let mut text = String::with_capacity(160 * (contacts.len() + 1));
    text.push_str(CONTACTS_HEADER);
    text.push('\n');
    for c in contacts {
        let (kind, j) = match c.partner {
            Partner::Sphere(j) => ("sphere", j),
            Partner::Wall(w) => ("wall", w),
            Partner::Mesh(m) => ("mesh", m),
        };
        let (p, n, fs) = (c.point, c.normal, c.shear_force());
        let _ = writeln!(
            text,
            "{},{j},{kind},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}",
            c.i,
            p.x,
            p.y,
            p.z,
            n.x,
            n.y,
            n.z,
            c.overlap,
            c.normal_force(),
            fs.x,
            fs.y,
            fs.z,
            c.sliding as u8
        );
    }
    let path = dir.join(format!("contacts_{step:06}.csv"));
    atomic_write(&path, text.as_bytes())?;
    Ok(path)
}

/// `particles_NNNNNN.lammpstrj`: a LAMMPS text dump (`ITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz radius
/// fx fy fz coordination`, ids from 1, type = material index + 1), which OVITO reads as a sequence.
pub fn write_lammps_dump(
    dir: &Path,
    scene: &Scene,
    obs: &Observation,
) -> Result<PathBuf, OutputError> {
    let (mut lo, mut hi) = (
        crate::Vec3::repeat(f64::INFINITY),
        crate::Vec3::repeat(f64::NEG_INFINITY),
    );
    for (row, b) in obs.spheres.iter().zip(&scene.spheres) {
        lo = lo.inf(&(row.position - crate::Vec3::repeat(b.radius)));
        hi = hi.sup(&(row.position + crate::Vec3::repeat(b.radius)));
    }
    if obs.spheres.is_empty() {
        (lo, hi) = (crate::Vec3::zeros(), crate::Vec3::zeros());
    }
    let mut text = String::with_capacity(200 * (obs.spheres.len() + 9));
    let _ = write!(
        text,
        "ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS ff ff ff\n{:e} {:e}\n{:e} {:e}\n{:e} {:e}\n",
        obs.step,
        obs.spheres.len(),
        lo.x,
        hi.x,
        lo.y,
        hi.y,
        lo.z,
        hi.z
    );
    text.push_str(
        "ITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz radius fx fy fz coordination\n",
    );
    for (i, (row, b)) in obs.spheres.iter().zip(&scene.spheres).enumerate() {
        let (p, v, w, f) = (row.position, row.velocity, row.spin, row.force);
        let _ = writeln!(
            text,
            "{} {} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {}",
            i + 1,
            b.material + 1,
            p.x,
            p.y,
            p.z,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z,
            b.radius,
            f.x,
            f.y,
            f.z,
            row.coordination
        );
    }
    let path = dir.join(format!("particles_{:06}.lammpstrj", obs.step));
    atomic_write(&path, text.as_bytes())?;
    Ok(path)
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub scene: String,
    pub backend: String,
    pub spheres: usize,
    pub steps: u64,
    pub steps_done: u64,
    pub dt: f64,
    pub dt_crit: f64,
    pub simulated_time: f64,
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
    /// "completed", or "failed: <why>".
    pub status: String,
    pub final_energies: Energies,
    pub final_total_energy: f64,
    /// The walls by index, as the `wall<k>_*` columns of `series.csv` number them.
    pub walls: Vec<String>,
}

pub fn write_summary(dir: &Path, summary: &Summary) -> Result<(), OutputError> {
    let path = dir.join("summary.json");
    let text =
        serde_json::to_string_pretty(summary).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    atomic_write(&path, text.as_bytes())
}
