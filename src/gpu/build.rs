//! Making the GPU engine for a scene (`GpuEngine::new`): the grid, the parameters, the buffers and their upload,
//! the pipelines, then the servo, clump and bond state a scene has. The CPU engine's twin is `CpuEngine::new`.
use super::*;

impl GpuEngine {
    pub fn new(scene: &Scene, ctx: GpuContext) -> Result<Self, GpuError> {
        Self::with_capacity(scene, ctx, None)
    }

    /// As `new`, with the initial contact-list capacity (directed entries) given; it grows when exceeded.
    pub fn with_capacity(
        scene: &Scene,
        ctx: GpuContext,
        capacity: Option<u32>,
    ) -> Result<Self, GpuError> {
        Self::with_options(scene, ctx, capacity, shader::Features::of(scene))
    }

    /// As `new`, with the kernels computing in `precision` (F64 needs the adapter's SHADER_F64).
    pub fn with_precision(
        scene: &Scene,
        ctx: GpuContext,
        precision: shader::Precision,
    ) -> Result<Self, GpuError> {
        let features = shader::Features {
            precision,
            ..shader::Features::of(scene)
        };
        Self::with_options(scene, ctx, None, features)
    }

    /// As `with_capacity`, with the kernels specialised to `features` instead of the scene's own (a superset of
    /// the scene's: `Features::ALL` measures what specialisation saves). The steps: the features the scene allows,
    /// the wall slots and the size checks, the grid, the parameters, the buffers (uploaded), the pipelines and their
    /// bind groups, then the servo, clump and bond state the scene has.
    pub fn with_options(
        scene: &Scene,
        ctx: GpuContext,
        capacity: Option<u32>,
        features: shader::Features,
    ) -> Result<Self, GpuError> {
        let features = features_for(scene, features);
        if features.precision == shader::Precision::F64 && !ctx.has_f64() {
            return Err(GpuError::NoF64(ctx.info.name.clone()));
        }
        let Sizing {
            wall_slots,
            grid,
            capacity,
            record,
            params,
            tables,
            plan: _,
        } = Sizing::for_scene(scene, features, capacity, &ctx.limits)?;
        let (n, row) = (scene.spheres.len(), features.precision.row());
        let device = &ctx.device;
        let params_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let status = buffer_init(device, "status", bytemuck::bytes_of(&GpuStatus::default()));
        let spheres = SphereBuffers::upload(device, scene, features);
        let cells = grid.cells();
        let cell_count = buffer(device, "cell_count", 4 * (cells as u64 + 1));
        let cell_start = buffer(device, "cell_start", 4 * (cells as u64 + 1));
        let wall_rows = n * (wall_slots + 2 * mesh_slots(features));
        let record_bytes = Self::record_size(record, capacity, wall_rows, features, n);
        let lists = [
            Self::lists(device, n, capacity, features, [0, 0]),
            Self::lists(
                device,
                n,
                capacity,
                features,
                [record_bytes, step_one_bytes(n, features)],
            ),
        ];
        let built = buffer(device, "built", (row * n as u64).max(MIN_BUFFER));
        // Each sphere's wall and then mesh contacts (`shaders/shared/mesh.wgsl`); shear history exists only with
        // friction, otherwise a one-row stand-in fills the binding.
        let wall_history = buffer(
            device,
            "wall_history",
            if features.friction {
                features.history_rows() * row * (n * (wall_slots + mesh_slots(features))) as u64
            } else {
                MIN_BUFFER
            },
        );
        let tables = buffer_init(device, "tables", &tables);
        let stages = Stages {
            hash: hash::stage(device, features.precision)?,
            scan: scan::stage(device)?,
            contacts: contacts::stage(device, features)?,
            forces: forces::stage(device, features, record, false)?,
            integrate: integrate::stage(device, features)?,
        };
        let bond_standin = buffer(device, "bond_standin", MIN_BUFFER);
        let groups = Self::make_groups(
            device,
            &stages,
            &params_buf,
            &spheres,
            &cell_count,
            &cell_start,
            &lists,
            &built,
            &status,
            &wall_history,
            &tables,
            [&bond_standin; 3],
            cells,
            features,
        );
        let s = &scene.spheres;
        let clump_of = crate::scene::Clump::membership(&scene.clumps, n);
        let member = |i: usize| clump_of.get(i).is_some_and(|&c| c != u32::MAX);
        let mut engine = GpuEngine {
            groups,
            ctx,
            n: n as u32,
            cells,
            params,
            params_buf,
            status,
            spheres,
            cell_count,
            cell_start,
            lists,
            built,
            builds: 0,
            wall_history,
            tables,
            record,
            features,
            recording: false,
            recorded_step: None,
            announced: false,
            observing: false,
            observed_step: None,
            n_walls: scene.walls.len(),
            domain: scene.domain,
            overlap_limit: crate::engine::overlap_limit(scene),
            walls: scene.walls.clone(),
            meshes: scene.meshes.clone(),
            cell0: scene.periodic.filter(|c| c.deforms()),
            periodic: scene.periodic,
            stages,
            encoder: None,
            pending: 0,
            step: 0,
            dt: scene.dt,
            dt_crit: scene.dt_crit,
            gravity: scene.gravity,
            mass: s.iter().map(|b| b.mass).collect(),
            // A member's kinetic energy with its own mass (its inertial mass is the clump's, for the dashpots):
            // the members' energies sum to the clump's.
            inertial_mass: s
                .iter()
                .enumerate()
                .map(|(i, b)| if member(i) { b.mass } else { b.inertial_mass })
                .collect(),
            inertia: s.iter().map(|b| b.inertia).collect(),
            fixed: s.iter().map(|b| b.fixed).collect(),
            checked: 0,
            replays: 0,
            profiler: None,
            bonds: None,
            later_bonds: None,
            bond_standin,
            clumps: None,
            servo: None,
            changes: (!scene.changes.is_empty())
                .then(|| (std::sync::Arc::new(scene.clone()), scene.changes.clone())),
        };
        engine.install_servo(scene)?;
        engine.install_clumps(scene)?;
        engine.install_scene_bonds(scene)?;
        // Pipelines and bind groups are validated as they are made: a refusal (a limit of this adapter, say) is
        // reported now instead of as silently wrong results later.
        if let Some(e) = engine.ctx.take_error() {
            return Err(GpuError::Validation(e));
        }
        Ok(engine)
    }

    /// Whether a scene's buffers fit an adapter's limits, as `with_options` would make them for `precision`,
    /// without making any (`wgdem check --backend gpu`): the largest buffer's name and bytes, or the refusal.
    pub fn fits(
        scene: &Scene,
        limits: &wgpu::Limits,
        precision: shader::Precision,
    ) -> Result<(&'static str, u64), GpuError> {
        let features = features_for(
            scene,
            shader::Features {
                precision,
                ..shader::Features::of(scene)
            },
        );
        let sizing = Sizing::for_scene(scene, features, None, limits)?;
        Ok(sizing.plan.largest(sizing.capacity))
    }

    /// The plan of this engine's buffers (for growth: `grow` checks the lists it would make).
    pub(super) fn buffer_plan(&self) -> BufferPlan {
        BufferPlan {
            n: self.n as usize,
            features: self.features,
            wall_slots: self.params.wall_slots as usize,
            record: self.record,
            cells: self.cells,
            table_bytes: self.tables.size(),
        }
    }

    /// Servo walls, then force-controlled meshes (as n_walls + mesh): their state rows, stage and bind group.
    fn install_servo(&mut self, scene: &Scene) -> Result<(), GpuError> {
        if !self.features.servo {
            return Ok(());
        }
        let walls: Vec<usize> = (0..scene.walls.len())
            .filter(|&k| scene.walls[k].servo.is_some())
            .chain(
                (0..scene.meshes.len())
                    .filter(|&m| scene.meshes[m].servo.is_some())
                    .map(|m| scene.walls.len() + m),
            )
            .collect();
        let rows: Vec<[f64; 4]> = walls
            .iter()
            .filter_map(|&k| match k.checked_sub(scene.walls.len()) {
                None => layout::servo_rows(scene, k),
                Some(m) => layout::mesh_servo_rows(scene, m),
            })
            .flatten()
            .collect();
        let dev = &self.ctx.device;
        let state = buffer_init(dev, "servo", &self.features.precision.pack(&rows));
        let stage = servo::stage(dev, self.features, self.record.pairs)?;
        let group = Self::servo_group(self, &stage, &state);
        self.servo = Some(Servo {
            stage,
            group,
            state,
            count: walls.len() as u32,
            walls,
        });
        Ok(())
    }

    /// The clumps' rigid-body state (centre hi + lo, velocity, angular momentum, orientation), their members, the
    /// stage and its bind group.
    fn install_clumps(&mut self, scene: &Scene) -> Result<(), GpuError> {
        if scene.clumps.is_empty() {
            return Ok(());
        }
        let precision = self.features.precision;
        let hi = |x: f64| precision.high_part(x);
        let dev = &self.ctx.device;
        let (first, offsets) = clumps::members(&scene.clumps);
        let rows: Vec<[f64; 4]> = scene
            .clumps
            .iter()
            .flat_map(|c| layout::clump_rows(c, &hi))
            .collect();
        let state = buffer_init(dev, "clump_state", &precision.pack(&rows));
        let first = buffer_init(dev, "clump_first", bytemuck::cast_slice(&first));
        let offsets = buffer_init(dev, "clump_offsets", &precision.pack(&offsets));
        let stage = clumps::stage(dev, self.features)?;
        let s = &self.spheres;
        let group = stage.bind(
            dev,
            &[
                ("params", &self.params_buf),
                ("pos", &s.pos),
                ("pos_lo", &s.pos_lo),
                ("vel", &s.vel),
                ("spin", &s.spin),
                ("force", &s.force),
                ("torque", &s.torque),
                ("applied", &s.applied),
                ("clump_state", &state),
                ("clump_first", &first),
                ("clump_offsets", &offsets),
                ("status", &self.status),
            ],
        );
        self.clumps = Some(Clumps {
            stage,
            group,
            state,
            buffers: [first, offsets],
            count: scene.clumps.len() as u32,
        });
        Ok(())
    }

    /// The scene's bonds made at the start, and its bond tables due later.
    fn install_scene_bonds(&mut self, scene: &Scene) -> Result<(), GpuError> {
        if !scene.bonds.is_empty() {
            let p: Vec<Vec3> = scene.spheres.iter().map(|b| b.position).collect();
            let made: Vec<_> = scene
                .bonds
                .iter()
                .map(|b| (b.0, b.1, b.2, scene.bond_start(b, &p), true))
                .collect();
            self.install_bonds(&made)?;
        }
        if !scene.bond_rules.is_empty() {
            self.later_bonds = Some((std::sync::Arc::new(scene.clone()), scene.bond_rules.clone()));
        }
        Ok(())
    }
}

/// The features the kernels are specialised to: the contact model, the drag law, the loads and the scene's other
/// own features whatever `features` asks; fused only where no stage reads the forces; one material only where the
/// scene has one.
fn features_for(scene: &Scene, features: shader::Features) -> shader::Features {
    let own = shader::Features::of(scene);
    let features = shader::Features {
        hertz: own.hertz,
        drag: own.drag,
        applied: own.applied,
        periodic: own.periodic,
        bonds: own.bonds,
        contact_bonds: own.contact_bonds,
        clumps: own.clumps,
        planar: own.planar,
        ..features
    };
    shader::Features {
        fused: features.fused && features.can_fuse(),
        one_material: features.one_material && own.one_material,
        ..features
    }
}

/// What a scene needs of the device, worked out before anything is made: the wall slots, the grid, the list
/// capacity (`capacity`, else 8 N + 1024, at most a binding's rows), the record, the parameters, the tables, and the
/// plan of every buffer that grows with the scene, checked against the adapter's limits.
struct Sizing {
    wall_slots: usize,
    grid: GridPlan,
    capacity: u32,
    record: forces::Record,
    params: GpuParams,
    tables: Vec<u8>,
    plan: BufferPlan,
}

impl Sizing {
    fn for_scene(
        scene: &Scene,
        features: shader::Features,
        capacity: Option<u32>,
        limits: &wgpu::Limits,
    ) -> Result<Sizing, GpuError> {
        let n = scene.spheres.len();
        let binding = limits.max_storage_buffer_binding_size;
        let fits = binding / features.precision.row();
        let wall_slots = wall_slots_for(scene, features, fits, binding)?;
        let grid = GridPlan::for_scene(scene, n, fits);
        let capacity = capacity
            .map(|c| c.max(1) as u64)
            .unwrap_or(8 * n as u64 + 1024)
            .min(fits) as u32;
        let record = forces::Record {
            pairs: scene.output.needs_pair_contacts(),
            walls: !scene.walls.is_empty() || features.meshes,
        };
        let params = params_for(scene, features, &grid, capacity, wall_slots, record);
        let tables = tables_for(scene, &params, features.precision)?;
        let plan = BufferPlan {
            n,
            features,
            wall_slots,
            record,
            cells: grid.cells(),
            table_bytes: tables.len() as u64,
        };
        plan.check(capacity, limits)?;
        Ok(Sizing {
            wall_slots,
            grid,
            capacity,
            record,
            params,
            tables,
            plan,
        })
    }
}

/// The uniform parameters every kernel reads (`GpuParams`, `shaders/shared/params.wgsl`).
fn params_for(
    scene: &Scene,
    features: shader::Features,
    grid: &GridPlan,
    capacity: u32,
    wall_slots: usize,
    record: forces::Record,
) -> GpuParams {
    let precision = features.precision;
    let (n, nw, nm) = (
        scene.spheres.len(),
        scene.walls.len(),
        scene.materials.len(),
    );
    let (period, cell_min) = match &scene.periodic {
        Some(p) => (p.lengths(), p.min),
        None => (Vec3::zeros(), Vec3::zeros()),
    };
    let ((period, period_lo), (cell_min, cell_min_lo)) = (split_f32(period), split_f32(cell_min));
    // Per sphere a row per wall slot and two per mesh slot (force, then normal and overlap).
    let wall_rows = n * (wall_slots + 2 * mesh_slots(features));
    // One material's local damping (`GpuParams::alpha`; `props` hold each sphere's).
    let alpha = scene.materials.first().map_or(0.0, |m| m.local_damping);
    let (lo, dims) = (grid.lo, grid.dims);
    GpuParams {
        n: n as u32,
        n_walls: nw as u32,
        n_materials: nm as u32,
        capacity,
        grid_dims: glam::UVec4::new(dims[0], dims[1], dims[2], grid.cells()),
        grid_origin: v4(lo, 1.0 / grid.cell),
        gravity: v4(scene.gravity, scene.dt),
        // The f64 kernels add back what f32 lost of gravity and dt; the f32 kernels see zero.
        gravity_lo: match precision {
            shader::Precision::F32 => glam::Vec4::ZERO,
            shader::Precision::F64 => split_f32(scene.gravity).1.with_w(f32_rest(scene.dt)),
        },
        row_threads: ROW_THREADS,
        unit: 1.0,
        fluid_density: scene.fluid.map_or(0.0, |f| f.density) as f32,
        n_clumps: scene.clumps.len() as u32,
        fluid: scene
            .fluid
            .map_or(glam::Vec4::ZERO, |f| v4(f.velocity, f.viscosity)),
        grid_inv: glam::Vec3::from_array(grid.inv).extend((grid.r_max + grid.skin) as f32),
        period,
        period_lo,
        cell_min,
        cell_min_lo,
        n_meshes: scene.meshes.len() as u32,
        // The tables: the laws (2 rows each: sphere pairs, sphere-wall, sphere-mesh), the walls, the meshes.
        wall_rows: (2 * nm * (nm + nw + scene.meshes.len())) as u32,
        mesh_rows: (2 * nm * (nm + nw + scene.meshes.len()) + layout::WALL_ROWS * nw) as u32,
        skin: grid.skin as f32,
        // Set each step for a deforming cell (`deform_params`).
        strain_rate: glam::Vec4::ZERO,
        cell_centre: glam::Vec4::ZERO,
        cell_centre_lo: glam::Vec4::ZERO,
        remap: glam::Vec4::ZERO,
        wall_slots: wall_slots as u32,
        // The record's rows before the torques.
        torque_row: GpuEngine::record_rows(record, capacity, wall_rows) as u32,
        alpha: alpha as f32,
        alpha_lo: match precision {
            shader::Precision::F32 => 0.0,
            shader::Precision::F64 => f32_rest(alpha),
        },
    }
}

/// The `tables` buffer's rows: the laws (2 rows each: sphere pairs, sphere-wall, sphere-mesh), then the walls
/// (`layout::WALL_ROWS` each), then the meshes, as `shaders/forces.wgsl` reads them; packed.
fn tables_for(
    scene: &Scene,
    params: &GpuParams,
    precision: shader::Precision,
) -> Result<Vec<u8>, GpuError> {
    let (nm, nw) = (scene.materials.len(), scene.walls.len());
    let mut table_rows: Vec<[f64; 4]> = Vec::with_capacity(2 * (nm * nm + nm * nw) + 3 * nw);
    for a in 0..nm {
        for b in 0..nm {
            table_rows.extend(layout::law_rows(&scene.pair_law(a, b)));
        }
    }
    for m in 0..nm {
        for w in &scene.walls {
            table_rows.extend(layout::law_rows(&scene.wall_law(m, w)));
        }
    }
    for m in 0..nm {
        for mesh in &scene.meshes {
            table_rows.extend(layout::law_rows(&scene.mesh_law(m, mesh)));
        }
    }
    debug_assert_eq!(table_rows.len(), params.wall_rows as usize);
    for w in &scene.walls {
        table_rows.extend(layout::wall_rows(w));
    }
    debug_assert_eq!(table_rows.len(), params.mesh_rows as usize);
    table_rows.extend(layout::mesh_rows(&scene.meshes, table_rows.len()));
    if table_rows.len() >= 1 << 24 {
        return Err(GpuError::TooLarge {
            what: "table rows (laws, walls, meshes)".into(),
            needed: table_rows.len() as u64,
            fits: 1 << 24,
            limit: "indices kept as f32".into(),
        });
    }
    Ok(precision.pack(&table_rows))
}

impl SphereBuffers {
    /// The per-sphere buffers, the initial state uploaded: positions as hi + lo (`Precision::high_part`), velocities
    /// with 1/m, spins with 1/I, the constants, materials with their flags, loads and clump membership.
    fn upload(device: &wgpu::Device, scene: &Scene, features: shader::Features) -> SphereBuffers {
        let precision = features.precision;
        let n = scene.spheres.len();
        let s = &scene.spheres;
        let map = |f: &dyn Fn(&crate::scene::SphereInit) -> [f64; 4]| -> Vec<u8> {
            precision.pack(&s.iter().map(f).collect::<Vec<_>>())
        };
        let hi = |x: f64| precision.high_part(x);
        let pos = map(&|b| r4(b.position.map(hi), b.radius));
        let pos_lo = map(&|b| r4(b.position - b.position.map(hi), 0.0));
        let vel = map(&|b| r4(b.velocity, 1.0 / b.inertial_mass));
        let spin = map(&|b| r4(b.spin, 1.0 / b.inertia));
        let props = map(&|b| {
            [
                b.mass,
                scene.materials[b.material].local_damping,
                b.inertial_mass,
                b.inertia,
            ]
        });
        let clump_of = crate::scene::Clump::membership(&scene.clumps, n);
        let member = |i: usize| clump_of.get(i).is_some_and(|&c| c != u32::MAX);
        let material: Vec<u32> = s
            .iter()
            .enumerate()
            .map(|(i, b)| {
                b.material as u32
                    | if b.fixed { FIXED } else { 0 }
                    | if member(i) { MEMBER } else { 0 }
            })
            .collect();
        // Applied force and moment rows per sphere, only for scenes with loads.
        let applied = if scene.loads.is_empty() {
            vec![0u8; MIN_BUFFER as usize]
        } else {
            let mut rows = vec![[0.0; 4]; 2 * n];
            for &(i, f, t) in &scene.loads {
                rows[2 * i] = r4(f, 0.0);
                rows[2 * i + 1] = r4(t, 0.0);
            }
            precision.pack(&rows)
        };
        let rows = precision.row() * n as u64;
        // Where fused, the second velocity (and, with friction, spin) buffers instead of force, torque and diag.
        let (fused, spins) = (features.fused, features.fused && features.friction);
        let unfused = if fused { MIN_BUFFER } else { rows };
        SphereBuffers {
            pos: buffer_init(device, "pos", &pos),
            pos_lo: buffer_init(device, "pos_lo", &pos_lo),
            vel: buffer_init(device, "vel", &vel),
            spin: buffer_init(device, "spin", &spin),
            vel_next: buffer(device, "vel_next", if fused { rows } else { MIN_BUFFER }),
            spin_next: buffer(device, "spin_next", if spins { rows } else { MIN_BUFFER }),
            force: buffer(device, "force", unfused),
            torque: buffer(device, "torque", unfused),
            props: buffer_init(device, "props", &props),
            material: buffer_init(device, "material", bytemuck::cast_slice(&material)),
            diag: buffer(device, "diag", unfused),
            sorted: buffer(device, "sorted", 8 * n as u64),
            applied: buffer_init(device, "applied", &applied),
            clump_of: buffer_init(device, "clump_of", bytemuck::cast_slice(&clump_of)),
            image: buffer(
                device,
                "image",
                if scene.periodic.is_some() {
                    16 * n as u64
                } else {
                    MIN_BUFFER
                },
            ),
        }
    }
}
