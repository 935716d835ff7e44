//! VTK output for ParaView: `particles_NNNNNN.vtu` snapshots (spheres as vertices with radius, velocity, spin,
//! force, material and coordination), `walls_NNNNNN.vtu` (walls as quads with their force and velocity),
//! `meshes_NNNNNN.vtu` (mesh walls' triangles where they are), `contacts_NNNNNN.vtu` (the contact network as
//! lines), each with a `.pvd` series that opens the whole run.
use super::output::{OutputError, atomic_write};
use crate::Vec3;
use crate::engine::{ContactRow, Observation, Partner};
use crate::scene::Scene;
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

/// xyz of each vector, one after the other.
fn flat3(v: impl Iterator<Item = Vec3>) -> Vec<f64> {
    v.flat_map(|p| [p.x, p.y, p.z]).collect()
}

/// `count` cells of one type, each of `per_cell` consecutive points.
fn cells(count: usize, per_cell: u64, kind: CellType) -> Cells {
    Cells {
        cell_verts: VertexNumbers::XML {
            connectivity: (0..per_cell * count as u64).collect(),
            offsets: (1..=count as u64).map(|k| per_cell * k).collect(),
        },
        types: vec![kind; count],
    }
}

/// Write the spheres of an observation as `particles_NNNNNN.vtu` (atomically) and add it to `particles.pvd`.
pub fn write_snapshot(
    dir: &Path,
    scene: &Scene,
    obs: &Observation,
) -> Result<PathBuf, OutputError> {
    let n = obs.spheres.len();
    let flat = |f: &dyn Fn(&crate::engine::SphereRow) -> Vec3| flat3(obs.spheres.iter().map(f));
    let radius: Vec<f64> = scene.spheres.iter().map(|s| s.radius).collect();
    let material: Vec<i32> = scene.spheres.iter().map(|s| s.material as i32).collect();
    let coordination: Vec<i32> = obs.spheres.iter().map(|r| r.coordination as i32).collect();
    let piece = UnstructuredGridPiece {
        points: flat(&|r| r.position).into(),
        cells: cells(n, 1, CellType::Vertex),
        data: Attributes {
            point: vec![
                Attribute::scalars("radius", 1).with_data(radius),
                Attribute::vectors("velocity").with_data(flat(&|r| r.velocity)),
                Attribute::vectors("spin").with_data(flat(&|r| r.spin)),
                Attribute::vectors("force").with_data(flat(&|r| r.force)),
                Attribute::scalars("material", 1).with_data(material),
                Attribute::scalars("coordination", 1).with_data(coordination),
            ],
            cell: Vec::new(),
        },
    };
    export(dir, "particles", obs.step, piece)
}

/// Write `<prefix>_NNNNNN.vtu` atomically and add it to `<prefix>.pvd`.
fn export(
    dir: &Path,
    prefix: &str,
    step: u64,
    piece: UnstructuredGridPiece,
) -> Result<PathBuf, OutputError> {
    let vtk = Vtk {
        version: Version::new((1, 0)),
        title: format!("wgdem {prefix} step {step}"),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(piece),
    };
    let name = format!("{prefix}_{step:06}.vtu");
    let path = dir.join(&name);
    // vtkio picks the format from the extension: export to a temporary .vtu, then rename.
    let tmp = dir.join(format!(".{prefix}.{step}.tmp.vtu"));
    let err = |e: String| OutputError::Write {
        path: path.clone(),
        source: std::io::Error::other(e),
    };
    vtk.export(&tmp).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(e.to_string())
    })?;
    std::fs::rename(&tmp, &path).map_err(|e| err(e.to_string()))?;
    update_series(dir, prefix)?;
    Ok(path)
}

/// The four corners of a wall as drawn where it is (`pose`): a box face is its rectangle; an infinite plane is a
/// square about the point nearest to `centre`, of half-width `half`.
pub fn wall_corners(
    wall: &crate::scene::Wall,
    pose: &crate::physics::motion::WallPose,
    centre: Vec3,
    half: f64,
) -> [Vec3; 4] {
    // Box faces only translate; planes may also turn.
    let shift = pose.point - wall.point;
    let n = pose.normal;
    if let Some((lo, hi)) = wall.bounds {
        let axis = n.iamax();
        let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
        let fixed = wall.point[axis] + shift[axis];
        let corner = |u: f64, v: f64| {
            let mut p = Vec3::zeros();
            p[axis] = fixed;
            p[a] = u + shift[a];
            p[b] = v + shift[b];
            p
        };
        return [
            corner(lo[a], lo[b]),
            corner(hi[a], lo[b]),
            corner(hi[a], hi[b]),
            corner(lo[a], hi[b]),
        ];
    }
    let point = pose.point;
    let foot = centre - n * (centre - point).dot(&n);
    let e = Vec3::ith(n.iamin(), 1.0);
    let u = n.cross(&e).normalize() * half;
    let v = n.cross(&u);
    [foot - u - v, foot + u - v, foot + u + v, foot - u + v]
}

/// The centre and half-size used to draw infinite planes: the box of the initial spheres and wall points.
pub fn scene_extent(scene: &Scene) -> (Vec3, f64) {
    let Some((lo, hi)) = crate::scene::point_bounds(&scene.spheres, &scene.walls) else {
        return (Vec3::zeros(), 1.0);
    };
    let r = scene.spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
    (
        0.5 * (lo + hi),
        (0.5 * (hi - lo).norm() + 2.0 * r).max(1e-6),
    )
}

/// `walls_NNNNNN.vtu`: each wall a quad, with cell data `force` (on the wall), `velocity` and `wall` (its index).
pub fn write_walls(
    dir: &Path,
    scene: &Scene,
    step: u64,
    poses: &[crate::physics::motion::WallPose],
    wall_force: &[Vec3],
) -> Result<PathBuf, OutputError> {
    let (centre, half) = scene_extent(scene);
    let nw = scene.walls.len();
    let mut points = Vec::with_capacity(12 * nw);
    for (w, pose) in scene.walls.iter().zip(poses) {
        for c in wall_corners(w, pose, centre, half) {
            points.extend([c.x, c.y, c.z]);
        }
    }
    let piece = UnstructuredGridPiece {
        points: points.into(),
        cells: cells(nw, 4, CellType::Quad),
        data: Attributes {
            point: Vec::new(),
            cell: vec![
                Attribute::vectors("force").with_data(flat3(wall_force.iter().copied())),
                Attribute::vectors("velocity").with_data(flat3(poses.iter().map(|p| p.velocity))),
                Attribute::scalars("wall", 1).with_data((0..nw as i32).collect::<Vec<i32>>()),
            ],
        },
    };
    export(dir, "walls", step, piece)
}

/// `meshes_NNNNNN.vtu`: every mesh wall's triangles where the mesh is (its prescribed motion, turned by its spin,
/// and `moved` — `Observation::meshes` — for its translation), with cell data `mesh` (its index) and `force` (the
/// mesh's total, as in `series.csv`).
pub fn write_meshes(
    dir: &Path,
    scene: &Scene,
    obs: &Observation,
    mesh_force: &[Vec3],
) -> Result<PathBuf, OutputError> {
    let mut points = Vec::new();
    let (mut index, mut force) = (Vec::new(), Vec::new());
    for (m, mesh) in scene.meshes.iter().enumerate() {
        let (pose, turned) = mesh.pose(obs.time);
        let centre = mesh.motion.pivot + obs.meshes.get(m).copied().unwrap_or_default();
        for t in &mesh.triangles {
            for &k in t {
                let v = mesh.vertices[k as usize] - mesh.motion.pivot;
                let p = centre + crate::physics::motion::rotate(v, pose.spin, turned);
                points.extend([p.x, p.y, p.z]);
            }
            index.push(m as i32);
            force.push(mesh_force.get(m).copied().unwrap_or_default());
        }
    }
    let count = index.len();
    let piece = UnstructuredGridPiece {
        points: points.into(),
        cells: cells(count, 3, CellType::Triangle),
        data: Attributes {
            point: Vec::new(),
            cell: vec![
                Attribute::scalars("mesh", 1).with_data(index),
                Attribute::vectors("force").with_data(flat3(force.into_iter())),
            ],
        },
    };
    export(dir, "meshes", obs.step, piece)
}

/// `contacts_NNNNNN.vtu`: each contact a line from centre to centre (to the contact point for a wall), with cell
/// data `normal_force`, `shear_force`, `overlap`, `sliding` and `wall` (1 for a wall contact).
pub fn write_contacts(
    dir: &Path,
    obs: &Observation,
    contacts: &[ContactRow],
) -> Result<PathBuf, OutputError> {
    let m = contacts.len();
    let mut points = Vec::with_capacity(6 * m);
    for c in contacts {
        let a = obs.spheres[c.i as usize].position;
        let b = match c.partner {
            Partner::Sphere(j) => obs.spheres[j as usize].position,
            Partner::Wall(_) | Partner::Mesh(_) => c.point,
        };
        points.extend([a.x, a.y, a.z, b.x, b.y, b.z]);
    }
    let piece = UnstructuredGridPiece {
        points: points.into(),
        cells: cells(m, 2, CellType::Line),
        data: Attributes {
            point: Vec::new(),
            cell: vec![
                Attribute::scalars("normal_force", 1).with_data(
                    contacts
                        .iter()
                        .map(|c| c.normal_force())
                        .collect::<Vec<f64>>(),
                ),
                Attribute::vectors("shear_force")
                    .with_data(flat3(contacts.iter().map(|c| c.shear_force()))),
                Attribute::scalars("overlap", 1)
                    .with_data(contacts.iter().map(|c| c.overlap).collect::<Vec<f64>>()),
                Attribute::scalars("sliding", 1).with_data(
                    contacts
                        .iter()
                        .map(|c| c.sliding as i32)
                        .collect::<Vec<i32>>(),
                ),
                Attribute::scalars("wall", 1).with_data(
                    contacts
                        .iter()
                        .map(|c| matches!(c.partner, Partner::Wall(_)) as i32)
                        .collect::<Vec<i32>>(),
                ),
            ],
        },
    };
    export(dir, "contacts", obs.step, piece)
}

/// Rewrite `<prefix>.pvd` with every `<prefix>_*.vtu` in the directory, by step.
fn update_series(dir: &Path, prefix: &str) -> Result<(), OutputError> {
    let mut entries: Vec<(u64, String)> = std::fs::read_dir(dir)
        .map_err(|source| OutputError::Write {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            let step = name
                .strip_prefix(prefix)?
                .strip_prefix('_')?
                .strip_suffix(".vtu")?
                .parse()
                .ok()?;
            Some((step, name))
        })
        .collect();
    entries.sort();
    let mut text = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (step, name) in entries {
        text +=
            &format!("    <DataSet timestep=\"{step}\" group=\"\" part=\"0\" file=\"{name}\"/>\n");
    }
    text += "  </Collection>\n</VTKFile>\n";
    atomic_write(&dir.join(format!("{prefix}.pvd")), text.as_bytes())
}
