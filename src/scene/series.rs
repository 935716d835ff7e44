//! The columns of `series.csv` a scene gives (its header): the scene checks its plots against them, `io::output`
//! writes the rows in this order.
use super::Scene;
use std::fmt::Write;

/// The columns of `series.csv` every scene has (documented in the README); `series_header` adds the scene's
/// wall-force and measurement columns.
pub const SERIES_HEADER: &str = "time,step,kinetic_energy,rotational_energy,potential_energy,strain_energy,dissipated_energy,viscous_dissipation,local_damping_dissipation,friction_dissipation,boundary_work,total_energy,contacts,max_overlap,max_normal_force";

/// The header of `series.csv` for a scene: the common columns, then per wall k the force on it
/// (`wall<k>_fx,wall<k>_fy,wall<k>_fz`), then per measurement region its columns (`region_columns`), then
/// with parallel bonds `bonds,broken_bonds,bond_energy`.
pub fn series_header(scene: &Scene) -> String {
    let mut h = String::from(SERIES_HEADER);
    for k in 0..scene.walls.len() {
        let _ = write!(h, ",wall{k}_fx,wall{k}_fy,wall{k}_fz");
    }
    for m in 0..scene.meshes.len() {
        let _ = write!(
            h,
            ",mesh{m}_fx,mesh{m}_fy,mesh{m}_fz,mesh{m}_dx,mesh{m}_dy,mesh{m}_dz"
        );
    }
    for (k, w) in scene.walls.iter().enumerate() {
        if w.servo.is_some() || w.face.is_some() {
            let _ = write!(h, ",wall{k}_stress");
        }
    }
    let axes: &[&str] = if scene.thickness.is_some() {
        &["x", "y"]
    } else {
        &["x", "y", "z"]
    };
    for b in 0..scene.boxes.len() {
        for a in axes {
            let _ = write!(h, ",box{b}_length_{a}");
        }
        for a in axes {
            let _ = write!(h, ",box{b}_strain_{a}");
        }
        let _ = write!(
            h,
            ",box{b}_volumetric_strain,box{b}_porosity,box{b}_mean_stress,box{b}_deviatoric_stress"
        );
    }
    for r in &scene.output.regions {
        for c in region_columns(&r.name) {
            h.push(',');
            h.push_str(&c);
        }
        let _ = write!(h, ",{0}_mass,{0}_outflow", r.name);
    }
    if scene.output.heap.is_some() {
        h.push_str(",heap_angle");
    }
    if !scene.bonds.is_empty() || !scene.bond_rules.is_empty() {
        h.push_str(",bonds,broken_bonds,bond_energy");
    }
    h
}

/// The `series.csv` columns of a region.
pub fn region_columns(name: &str) -> Vec<String> {
    [
        "porosity",
        "coordination",
        "sliding_fraction",
        "sxx",
        "syy",
        "szz",
        "sxy",
        "sxz",
        "syz",
    ]
    .iter()
    .map(|c| format!("{name}_{c}"))
    .collect()
}
