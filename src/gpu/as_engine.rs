//! The GPU engine as an `engine::Engine`: the two half-steps, observations, contacts and checkpoints the run loop
//! asks of it. The CPU reference implements the same trait in `cpu/mod.rs`.
use super::*;

impl Engine for GpuEngine {
    fn step_one(&mut self) -> Result<(), EngineError> {
        let step = self.step;
        if self
            .changes
            .as_ref()
            .is_some_and(|(_, c)| c.first().is_some_and(|c| c.step <= step))
        {
            self.apply_changes()
                .map_err(|e| EngineError::Gpu(e.to_string()))?;
        }
        if self.later_bonds.is_some() {
            self.apply_bond_rules()
                .map_err(|e| EngineError::Gpu(e.to_string()))?;
        }
        self.encode_step_one();
        Ok(())
    }

    fn step_two(&mut self) {
        self.recording = false;
        self.observing = false;
        self.encode_step_two();
        if self.pending >= SUBMIT_EVERY {
            self.submit();
        }
        if self.step - self.checked >= CHECK_EVERY {
            // A failed check surfaces at the next observation, which checks again.
            let _ = self.check(false);
        }
    }

    fn observe(&mut self, spheres: bool) -> Result<Observation, EngineError> {
        self.require_observed()
            .map_err(|e| EngineError::Gpu(e.to_string()))?;
        self.check(true)
            .map_err(|e| EngineError::Gpu(e.to_string()))?;
        let s = &self.spheres;
        let ([vel0, spin0], [vel1, spin1]) = self.velocities();
        let fused = self.features.fused;
        // Unfused, the velocities before step one are in the lists being built; fused, they are where they were
        // and the lists being built hold the diagnostics and the forces.
        let bufs = [
            s.pos.clone(),
            s.pos_lo.clone(),
            vel1.clone(),
            spin1.clone(),
            self.lists[BUILDING].partners.clone(),
            if fused { vel0.clone() } else { s.force.clone() },
            if fused { spin0.clone() } else { s.diag.clone() },
            self.status.clone(),
            s.image.clone(),
            self.bonds
                .as_ref()
                .map_or(self.status.clone(), |b| b.diag.clone()),
            self.servo
                .as_ref()
                .map_or(self.status.clone(), |v| v.state.clone()),
        ];
        let refs: Vec<&wgpu::Buffer> = bufs.iter().collect();
        let raw = self
            .read(&refs)
            .map_err(|e| EngineError::Gpu(e.to_string()))?;
        // Unwrapped positions (for the potential energy) in a periodic cell.
        let image: &[[i32; 4]] = bytemuck::cast_slice(&raw[8]);
        let period = self.periodic.map(|p| p.lengths());
        let unwrapped = |i: usize, p: Vec3| match period {
            Some(l) => {
                p + l.component_mul(&Vec3::new(
                    image[i][0] as f64,
                    image[i][1] as f64,
                    image[i][2] as f64,
                ))
            }
            None => p,
        };
        let q = |k: usize| self.features.precision.unpack(&raw[k]);
        let n = self.n as usize;
        let (pos, pos_lo, vel, spin) = (q(0), q(1), q(2), q(3));
        let (before, force, diag) = if fused {
            // Rows: diagnostics, then forces; the velocities and spins before interleaved as unfused.
            let rows = q(4);
            let (v0, w0) = (q(5), q(6));
            let before: Vec<[f64; 4]> = (0..n).flat_map(|i| [v0[i], w0[i]]).collect();
            (before, rows[n..2 * n].to_vec(), rows[..n].to_vec())
        } else {
            (q(4), q(5), q(6))
        };
        let v3 = |a: &[f64; 4]| Vec3::new(a[0], a[1], a[2]);
        let time = self.step as f64 * self.dt;
        let mut e = Energies {
            viscous: f64::NAN,
            local_damping: f64::NAN,
            friction: f64::NAN,
            boundary_work: f64::NAN,
            ..Energies::default()
        };
        let mut stats = ContactStats::default();
        let (mut directed, mut boundary) = (0.0, 0.0);
        let mut rows = Vec::with_capacity(if spheres { self.n as usize } else { 0 });
        for i in 0..self.n as usize {
            let p = v3(&pos[i]) + v3(&pos_lo[i]);
            let (v1, w1) = (v3(&vel[i]), v3(&spin[i]));
            let (v0, w0) = (v3(&before[2 * i]), v3(&before[2 * i + 1]));
            if !(p
                .iter()
                .chain(v1.iter())
                .chain(w1.iter())
                .all(|x| x.is_finite()))
            {
                return Err(EngineError::NonFinite {
                    step: self.step,
                    time,
                    sphere: i,
                    what: "position or velocity",
                    dt: self.dt,
                    dt_crit: self.dt_crit,
                });
            }
            if !self.fixed[i] {
                e.kinetic += 0.25 * self.inertial_mass[i] * (v0.norm_squared() + v1.norm_squared());
                e.rotational += 0.25 * self.inertia[i] * (w0.norm_squared() + w1.norm_squared());
                e.potential -= self.mass[i] * self.gravity.dot(&unwrapped(i, p));
            }
            let d = diag[i];
            e.strain += d[3];
            let (with_spheres, with_walls) = contact_counts(d[0]);
            directed += with_spheres;
            boundary += with_walls;
            stats.max_overlap = stats.max_overlap.max(d[1]);
            stats.max_normal_force = stats.max_normal_force.max(d[2]);
            if spheres {
                rows.push(SphereRow {
                    position: p,
                    velocity: 0.5 * (v0 + v1),
                    spin: 0.5 * (w0 + w1),
                    force: v3(&force[i]),
                    coordination: d[0] as u32,
                });
            }
        }
        let clock = crate::engine::Clock {
            step: self.step,
            time,
            dt: self.dt,
            dt_crit: self.dt_crit,
        };
        crate::engine::check_domain(
            &self.domain,
            clock,
            (0..self.n as usize).map(|i| v3(&pos[i]) + v3(&pos_lo[i])),
        )?;
        crate::engine::check_motion(
            clock,
            (0..n).map(|i| {
                if self.fixed[i] {
                    0.0
                } else {
                    v3(&vel[i]).norm()
                }
            }),
            (0..n).map(|i| {
                if self.fixed[i] {
                    0.0
                } else {
                    diag[i][1] / pos[i][3]
                }
            }),
            (0..n).map(|i| pos[i][3]).fold(f64::INFINITY, f64::min),
            self.overlap_limit,
        )?;
        if self.bonds.is_some() {
            // Each bond is seen from both partners.
            let d = self.features.precision.unpack(&raw[9]);
            let (mut intact, mut broken) = (0.0, 0.0);
            for r in d.iter().take(n) {
                intact += r[0];
                broken += r[1];
                stats.bond_energy += r[2];
            }
            stats.bonds = (intact / 2.0).round() as usize;
            stats.broken_bonds = (broken / 2.0).round() as usize;
            e.strain += stats.bond_energy;
        }
        // Sphere–sphere contacts are seen from both partners, wall and mesh contacts once.
        stats.contacts = (0.5 * directed + boundary).round() as usize;
        stats.sphere_contacts = (0.5 * directed).round() as usize;
        Ok(Observation {
            step: self.step,
            time,
            energies: e,
            stats,
            spheres: rows,
            walls: self.wall_poses(&raw[10]),
            meshes: self.mesh_shifts(&raw[10]),
        })
    }

    fn record_next_step(&mut self) {
        self.recording = forces::recording_variant(self.features, self.record);
    }

    fn observe_only_announced(&mut self) -> Result<(), EngineError> {
        if !self.announced {
            self.stages.forces = forces::stage(&self.ctx.device, self.features, self.record, true)
                .map_err(|e| EngineError::Gpu(e.to_string()))?;
            // The groups bound to the stage as it was.
            self.rebuild_groups();
            self.announced = true;
        }
        Ok(())
    }

    fn observe_next_step(&mut self) {
        self.observing = true;
    }

    /// List builds up to the last check (every 512 steps, and before each observation).
    fn neighbour_builds(&self) -> u64 {
        self.builds
    }

    fn traffic(
        &mut self,
        builds_per_step: f64,
    ) -> Option<(Vec<crate::engine::KernelTraffic>, u64)> {
        GpuEngine::traffic(self, builds_per_step).ok()
    }

    fn stage_times(&mut self, steps: u32) -> Result<Option<Vec<(String, f64)>>, EngineError> {
        GpuEngine::stage_times(self, steps).map_err(|e| EngineError::Gpu(e.to_string()))
    }

    fn contacts(&mut self) -> Result<Vec<ContactRow>, EngineError> {
        GpuEngine::contacts(self).map_err(|e| EngineError::Gpu(e.to_string()))
    }

    fn label(&self) -> String {
        format!(
            "gpu {} ({}, {:?})",
            self.features.precision.name(),
            self.ctx.info.name,
            self.ctx.info.backend
        )
    }

    fn memory_bytes(&self) -> u64 {
        GpuEngine::memory_bytes(self)
    }

    fn save_state(&mut self) -> Result<crate::engine::EngineState, EngineError> {
        let gpu = |e: GpuError| EngineError::Gpu(e.to_string());
        self.check(false).map_err(gpu)?;
        let (names, buffers) = self.state_buffers();
        let refs: Vec<&wgpu::Buffer> = buffers.iter().collect();
        let raw = self.read(&refs).map_err(gpu)?;
        Ok(crate::engine::EngineState::Gpu(crate::engine::GpuState {
            step: self.step,
            // The lists are no longer double-buffered (kept for checkpoints written before).
            parity: 0,
            capacity: self.params.capacity,
            wall_slots: self.params.wall_slots,
            precision: Some(self.features.precision.name().into()),
            buffers: names
                .iter()
                .zip(raw)
                .map(|(n, b)| crate::engine::DeviceBuffer {
                    name: n.to_string(),
                    words: bytemuck::cast_slice::<u8, u32>(&b).to_vec(),
                })
                .collect(),
        }))
    }

    fn restore_state(&mut self, state: &crate::engine::EngineState) -> Result<(), String> {
        let st = match state {
            crate::engine::EngineState::Gpu(st) => st,
            crate::engine::EngineState::Cpu(cpu) => return self.restore_cpu_state(cpu),
        };
        let saved = st.precision.as_deref().unwrap_or("f32");
        if saved != self.features.precision.name() {
            return Err(format!(
                "the checkpoint was written by the {saved} GPU kernels; resume it with --precision {saved}"
            ));
        }
        self.submit();
        if st.capacity > self.params.capacity {
            self.buffer_plan()
                .check(st.capacity, &self.ctx.limits)
                .map_err(|e| format!("the checkpoint's {} list entries: {e}", st.capacity))?;
            self.grow(st.capacity);
        }
        if st.wall_slots != self.params.wall_slots {
            if st.wall_slots as usize > MAX_WALL_SLOTS.min(self.n_walls) {
                return Err(format!(
                    "the checkpoint holds {} wall-contact slots per sphere, this scene at most {}",
                    st.wall_slots,
                    MAX_WALL_SLOTS.min(self.n_walls)
                ));
            }
            self.set_wall_slots(st.wall_slots as usize)
                .map_err(|e| e.to_string())?;
        }
        // The bonds as they were then (tables applied later may have added some), and the tables still to come.
        let saved = |name: &str| {
            st.buffers
                .iter()
                .find(|b| b.name == name)
                .map(|b| bytemuck::cast_slice::<u32, u8>(&b.words))
        };
        if let (Some(o), Some(p), Some(l), Some(b)) = (
            saved("bond_offsets"),
            saved("bond_partners"),
            saved("bond_laws"),
            saved("bond_state"),
        ) {
            self.install_bond_bytes([o, p, l, b])
                .map_err(|e| e.to_string())?;
        }
        if let Some((_, rules)) = &mut self.later_bonds {
            rules.retain(|r| r.step >= st.step);
        }
        // Whatever its parity, a checkpoint holds the lists in use; the velocities go where the step's parity
        // reads them.
        self.step = st.step;
        let (names, buffers) = self.state_buffers();
        if names.len() != st.buffers.len() {
            return Err(format!(
                "the checkpoint holds {} device buffers, this engine {}",
                st.buffers.len(),
                names.len()
            ));
        }
        for ((name, buf), saved) in names.iter().zip(&buffers).zip(&st.buffers) {
            let (saved_name, words) = (&saved.name, &saved.words);
            // Checkpoints written before the lists were kept as ranges hold n + 1 offsets (CSR) instead.
            let ranges;
            let (saved_name, words) = if *name == "ranges" && saved_name == "offsets" {
                ranges = ranges_from_offsets(words);
                ("ranges", &ranges)
            } else {
                (saved_name.as_str(), words)
            };
            let bytes: &[u8] = bytemuck::cast_slice(words);
            if *name != saved_name || bytes.len() as u64 > buf.size() {
                return Err(format!(
                    "device buffer {saved_name} ({} B) does not fit this scene's {name} ({} B)",
                    bytes.len(),
                    buf.size()
                ));
            }
            self.ctx.queue.write_buffer(buf, 0, bytes);
        }
        self.step = st.step;
        // A status saved before it had the build's fill counter is shorter; at a step boundary the counter is zero.
        self.ctx.queue.write_buffer(
            &self.status,
            std::mem::offset_of!(GpuStatus, list_fill) as u64,
            bytemuck::bytes_of(&0u32),
        );
        self.resume_here()
    }
}
