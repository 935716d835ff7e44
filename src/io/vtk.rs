//! VTK output for ParaView: `particles_NNNNNN.vtu` snapshots (spheres as vertices with radius, velocity, spin,
//! force, material and coordination) and a `particles.pvd` series that opens the whole run at once.
use super::output::{OutputError, atomic_write};
use crate::engine::Observation;
use crate::scene::Scene;
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

/// Write the spheres of an observation as `particles_NNNNNN.vtu` (atomically) and add it to `particles.pvd`.
pub fn write_snapshot(
    dir: &Path,
    scene: &Scene,
    obs: &Observation,
) -> Result<PathBuf, OutputError> {
    let n = obs.spheres.len();
    let flat = |f: &dyn Fn(&crate::engine::SphereRow) -> crate::Vec3| -> Vec<f64> {
        obs.spheres
            .iter()
            .flat_map(|r| {
                let v = f(r);
                [v.x, v.y, v.z]
            })
            .collect()
    };
    let radius: Vec<f64> = scene.spheres.iter().map(|s| s.radius).collect();
    let material: Vec<i32> = scene.spheres.iter().map(|s| s.material as i32).collect();
    let coordination: Vec<i32> = obs.spheres.iter().map(|r| r.coordination as i32).collect();
    let piece = UnstructuredGridPiece {
        points: flat(&|r| r.position).into(),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: (0..n as u64).collect(),
                offsets: (1..=n as u64).collect(),
            },
            types: vec![CellType::Vertex; n],
        },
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
    let vtk = Vtk {
        version: Version::new((1, 0)),
        title: format!("wgdem step {}", obs.step),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(piece),
    };
    let name = format!("particles_{:06}.vtu", obs.step);
    let path = dir.join(&name);
    // vtkio picks the format from the extension: export to a temporary .vtu, then rename.
    let tmp = dir.join(format!(".{}.tmp.vtu", obs.step));
    let err = |e: String| OutputError::Write {
        path: path.clone(),
        source: std::io::Error::other(e),
    };
    vtk.export(&tmp).map_err(|e| err(e.to_string()))?;
    std::fs::rename(&tmp, &path).map_err(|e| err(e.to_string()))?;
    update_series(dir)?;
    Ok(path)
}

/// Rewrite `particles.pvd` with every `particles_*.vtu` in the directory, by step.
fn update_series(dir: &Path) -> Result<(), OutputError> {
    let mut entries: Vec<(u64, String)> = std::fs::read_dir(dir)
        .map_err(|source| OutputError::Write {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            let step = name
                .strip_prefix("particles_")?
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
    atomic_write(&dir.join("particles.pvd"), text.as_bytes())
}
