//! Sizing the GPU engine for a scene before anything is made: the cell grid of the neighbour search (a pure
//! function, tested below), the wall slots, and every buffer that grows with the scene against the adapter's limits
//! (`BufferPlan`, checked at construction, before the lists grow and by `wgdem check --backend gpu`).
use super::*;

/// What sizes the buffers that grow with the scene: the spheres, the list capacity (given apart, since it grows),
/// the wall slots, the record, the cells and the tables.
#[derive(Clone, Copy, Debug)]
pub(super) struct BufferPlan {
    pub n: usize,
    pub features: shader::Features,
    pub wall_slots: usize,
    pub record: forces::Record,
    pub cells: u32,
    pub table_bytes: u64,
}

impl BufferPlan {
    /// The bytes of each storage buffer that grows with the scene, as `with_options`, `lists` and `grow` make them
    /// with `capacity` list entries (the stand-ins of features a scene lacks are left out).
    pub fn sizes(&self, capacity: u32) -> [(&'static str, u64); 10] {
        let (n, f) = (self.n, self.features);
        let (row, n64, cap) = (f.precision.row(), self.n as u64, capacity as u64);
        let wall_rows = n * (self.wall_slots + 2 * mesh_slots(f));
        let record = GpuEngine::record_size(self.record, capacity, wall_rows, f, n);
        [
            ("pos", row * n64),
            ("applied", if f.applied { 2 * row * n64 } else { 0 }),
            ("image", if f.periodic { 16 * n64 } else { 0 }),
            ("sorted", 8 * n64),
            ("cell_start", 4 * (self.cells as u64 + 1)),
            ("ranges", 8 * n64),
            ("partners", (4 * cap).max(step_one_bytes(n, f))),
            ("history", (f.pair_history_bytes() * cap).max(record)),
            (
                "wall_history",
                if f.friction {
                    f.history_rows() * row * (n * (self.wall_slots + mesh_slots(f))) as u64
                } else {
                    0
                },
            ),
            ("tables", self.table_bytes),
        ]
    }

    /// The largest buffer and its bytes.
    pub fn largest(&self, capacity: u32) -> (&'static str, u64) {
        self.sizes(capacity)
            .into_iter()
            .max_by_key(|s| s.1)
            .unwrap_or(("pos", 0))
    }

    /// Refuse, before a buffer is made, buffers larger than one storage binding (or one buffer) of the adapter:
    /// the error names the buffer, its bytes, the limit that binds and about how many spheres would fit.
    pub fn check(&self, capacity: u32, limits: &wgpu::Limits) -> Result<(), GpuError> {
        let (binding, buffer) = (
            limits.max_storage_buffer_binding_size,
            limits.max_buffer_size,
        );
        let (limit, name) = if binding <= buffer {
            (binding, "max_storage_buffer_binding_size")
        } else {
            (buffer, "max_buffer_size")
        };
        let (what, bytes) = self.largest(capacity);
        if bytes <= limit {
            return Ok(());
        }
        Err(GpuError::TooLarge {
            what: format!("spheres (the `{what}` buffer needs {bytes} B)"),
            needed: self.n as u64,
            fits: (self.n as u128 * limit as u128 / bytes as u128) as u64,
            limit: format!("{name} {limit} B per buffer"),
        })
    }
}

/// Mesh-contact slots per sphere (none without meshes).
pub(super) fn mesh_slots(features: shader::Features) -> usize {
    if features.meshes { MESH_SLOTS } else { 0 }
}

/// Plane-wall contact slots per sphere (three, or as many as a sphere starts within reach of), refused where a
/// sphere is within reach of more walls than `MAX_WALL_SLOTS`, or where the rows of the spheres' slots do not fit
/// one storage binding (`fits` rows of `binding` bytes).
pub(super) fn wall_slots_for(
    scene: &Scene,
    features: shader::Features,
    fits: u64,
    binding: u64,
) -> Result<usize, GpuError> {
    let (n, nw) = (scene.spheres.len(), scene.walls.len());
    let reach = walls_in_reach(scene);
    if reach > MAX_WALL_SLOTS && nw > MAX_WALL_SLOTS {
        return Err(too_many_walls(reach));
    }
    let wall_slots = nw.min(reach.max(FIRST_WALL_SLOTS));
    // A row per sphere and wall slot, two per mesh slot (the record's).
    let slot_rows = n * (wall_slots + 2 * mesh_slots(features));
    if n.max(slot_rows) as u64 > fits {
        return Err(GpuError::TooLarge {
            what: "spheres".into(),
            needed: n.max(slot_rows) as u64,
            fits,
            limit: format!(
                "max_storage_buffer_binding_size {binding} B / {} B per sphere and wall slot",
                features.precision.row()
            ),
        });
    }
    Ok(wall_slots)
}

/// The cell grid of the neighbour search: it covers the initial spheres and the wall points plus a diameter
/// (spheres leaving it are clamped into its boundary cells: still found, only slower), a periodic cell exactly
/// along its axes, and holds at most 8 N + 64 cells (cells grow for very dispersed scenes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct GridPlan {
    /// The lower corner.
    pub lo: Vec3,
    /// The edge of a cell: at least a diameter and the skin, so the 27 cells around a sphere hold its list.
    pub cell: f64,
    pub dims: [u32; 3],
    /// Cells per metre along each axis (along a periodic axis the cell count over the period).
    pub inv: [f32; 3],
    /// The Verlet skin (none in a deforming cell, whose lists are built every step).
    pub skin: f64,
    pub r_max: f64,
}

impl GridPlan {
    pub(super) fn for_scene(scene: &Scene, n: usize, fits: u64) -> GridPlan {
        let r_max = scene.spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        let bounds = match crate::scene::point_bounds(&scene.spheres, &scene.walls) {
            Some(b) if n > 0 => b,
            _ => (Vec3::zeros(), Vec3::zeros()),
        };
        let end = scene
            .periodic
            .filter(|p| p.deforms())
            .map(|p| p.at(scene.steps as f64 * scene.dt));
        let skin = if scene.periodic.is_some_and(|p| p.deforms()) {
            0.0
        } else {
            scene.skin
        };
        let max_cells = (8 * n + 64).min(fits as usize - 1);
        GridPlan::new(
            bounds,
            r_max,
            skin,
            scene.thickness.is_some(),
            scene.periodic,
            end,
            max_cells,
        )
    }

    /// The grid over `bounds` (widened by a diameter) for spheres of radius up to `r_max`: in 2D (`planar`) one
    /// layer of cells; along the axes of a periodic cell the cell tiled by whole cells, of at least a diameter in
    /// the shortest a deforming cell gets (`end`, the cell at the last step); at most `max_cells` cells.
    pub(super) fn new(
        (mut lo, mut hi): (Vec3, Vec3),
        r_max: f64,
        skin: f64,
        planar: bool,
        periodic: Option<crate::physics::periodic::Periodic>,
        end: Option<crate::physics::periodic::Periodic>,
        max_cells: usize,
    ) -> GridPlan {
        lo -= Vec3::repeat(2.0 * r_max);
        hi += Vec3::repeat(2.0 * r_max);
        // 2D: one layer of cells (every disc has z = 0), so no empty layer is searched.
        if planar {
            lo.z = 0.0;
            hi.z = 0.0;
        }
        let periodic_axis = |a: usize| periodic.is_some_and(|p| p.axes[a]);
        if let Some(p) = &periodic {
            for a in 0..3 {
                if p.axes[a] {
                    lo[a] = p.min[a];
                    hi[a] = p.max[a];
                }
            }
        }
        let mut extent = hi - lo;
        if let Some(end) = end {
            for a in 0..3 {
                if periodic_axis(a) {
                    extent[a] = extent[a].min(end.max[a] - end.min[a]);
                }
            }
        }
        let mut cell = (2.0 * r_max + skin).max(extent.max() * 1e-6).max(1e-30) * (1.0 + 1e-6);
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
        let inv = [0, 1, 2].map(|c| {
            if periodic_axis(c) {
                (dims[c] as f64 / (hi[c] - lo[c])) as f32
            } else {
                (1.0 / cell) as f32
            }
        });
        GridPlan {
            lo,
            cell,
            dims,
            inv,
            skin,
            r_max,
        }
    }

    pub fn cells(&self) -> u32 {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::periodic::Periodic;

    /// Spheres of radius 1 mm over a 10 x 20 x 5 mm box with a skin of 0.2 mm: cells of 2.2 mm (a diameter and the
    /// skin), covering the box widened by a diameter; a periodic x axis is tiled by whole cells exactly; a cap on
    /// the cells makes them larger, never fewer than the spheres need.
    #[test]
    fn the_grid_holds_a_diameter_and_the_skin_and_tiles_a_period() {
        let bounds = (Vec3::zeros(), Vec3::new(0.010, 0.020, 0.005));
        let g = GridPlan::new(bounds, 1e-3, 2e-4, false, None, None, 1 << 20);
        assert!((g.cell - 2.2e-3).abs() < 1e-8, "cell {}", g.cell);
        assert_eq!(g.lo, Vec3::repeat(-2e-3));
        for a in 0..3 {
            let covered = g.lo[a] + g.dims[a] as f64 * g.cell;
            assert!(
                covered >= bounds.1[a] + 2e-3,
                "axis {a} covers to {covered}"
            );
        }
        assert_eq!(g.dims, [7, 11, 5]);
        let cell = Periodic {
            axes: [true, false, false],
            min: Vec3::zeros(),
            max: Vec3::new(0.010, 0.0, 0.0),
            strain_rate: Vec3::zeros(),
        };
        let p = GridPlan::new(bounds, 1e-3, 2e-4, false, Some(cell), None, 1 << 20);
        assert_eq!(p.lo.x, 0.0);
        assert_eq!(p.dims[0], 4, "10 mm / 2.2 mm, whole cells");
        assert!((p.inv[0] as f64 - 400.0).abs() < 1e-3, "{}", p.inv[0]);
        let capped = GridPlan::new(bounds, 1e-3, 2e-4, false, None, None, 64);
        assert!(capped.cells() <= 64 && capped.cell > g.cell);
        let flat = GridPlan::new(bounds, 1e-3, 2e-4, true, None, None, 1 << 20);
        assert_eq!(flat.dims[2], 1, "2D: one layer");
    }

    /// The lists may grow only as far as one binding holds them: with friction and recorded pair forces, 10,000
    /// spheres in a box of walls fit 128 MiB bindings up to about 8.3e6 entries (the record's 16 B an entry and a
    /// row per sphere and wall slot, plus the torques); beyond, the plan refuses, naming `history` and the limit,
    /// which `check` turns into the run's stop instead of a validation error at the next bind group.
    #[test]
    fn the_lists_grow_only_as_far_as_a_binding_holds_them() {
        let plan = BufferPlan {
            n: 10_000,
            features: shader::Features {
                rolling: false,
                ..shader::Features::ALL
            },
            wall_slots: 3,
            record: forces::Record {
                pairs: true,
                walls: true,
            },
            cells: 80_064,
            table_bytes: 4096,
        };
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: 128 << 20,
            max_buffer_size: 256 << 20,
            ..wgpu::Limits::default()
        };
        // Entries + wall rows + torques, 16 B each, at most 128 MiB: 8,388,608 rows.
        let most = (128u64 << 20) / 16 - 10_000 * 3 - 10_000;
        assert!(plan.check(most as u32, &limits).is_ok());
        let refusal = plan
            .check(most as u32 + 1, &limits)
            .unwrap_err()
            .to_string();
        assert!(
            refusal.contains("`history`") && refusal.contains("134217728"),
            "{refusal}"
        );
        assert_eq!(plan.largest(most as u32), ("history", 128 << 20));
    }
}
