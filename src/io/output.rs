//! Atomic file writing and the writers of `series.csv`, `particles_NNNNNN.csv` and `summary.json`.
use crate::cpu::{ContactStats, Energies};
use crate::engine::Observation;
use crate::scene::Scene;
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
    let err = |source| OutputError::Write {
        path: path.to_path_buf(),
        source,
    };
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("output");
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(e)
    })?;
    std::fs::rename(&tmp, path).map_err(|e| {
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
            let snapshot = name.starts_with("particles_")
                && (name.ends_with(".csv") || name.ends_with(".vtu"));
            if snapshot
                || [
                    "series.csv",
                    "summary.json",
                    "particles.pvd",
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

/// The columns of `series.csv` (documented in the README).
pub const SERIES_HEADER: &str = "time,step,kinetic_energy,rotational_energy,potential_energy,strain_energy,dissipated_energy,viscous_dissipation,local_damping_dissipation,friction_dissipation,boundary_work,total_energy,contacts,max_overlap,max_normal_force";

/// `series.csv`, one row per output step, rewritten atomically whenever it is flushed.
#[derive(Debug)]
pub struct Series {
    path: PathBuf,
    text: String,
}

impl Series {
    pub fn new(dir: &Path) -> Self {
        Series {
            path: dir.join("series.csv"),
            text: format!("{SERIES_HEADER}\n"),
        }
    }

    /// The rows an earlier run wrote before `step` (for a resumed run).
    pub fn resume(dir: &Path, step: u64) -> Result<Self, OutputError> {
        let path = dir.join("series.csv");
        let text = std::fs::read_to_string(&path).map_err(|source| OutputError::Write {
            path: path.clone(),
            source,
        })?;
        let mut kept = format!("{SERIES_HEADER}\n");
        for line in text.lines().skip(1) {
            let row_step = line.split(',').nth(1).and_then(|s| s.parse::<u64>().ok());
            if row_step.is_some_and(|s| s < step) {
                kept.push_str(line);
                kept.push('\n');
            }
        }
        Ok(Series { path, text: kept })
    }

    pub fn push(&mut self, time: f64, step: u64, e: &Energies, s: &ContactStats) {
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
}

pub fn write_summary(dir: &Path, summary: &Summary) -> Result<(), OutputError> {
    let path = dir.join("summary.json");
    let text =
        serde_json::to_string_pretty(summary).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    atomic_write(&path, text.as_bytes())
}
