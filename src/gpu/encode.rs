//! Encoding a step's kernels (step one, step two) into command buffers, submitted every few steps; a deforming
//! cell's parameters rewritten before each step.
use super::*;

impl GpuEngine {
    /// Where the host announces its observations, the current step must have been announced (its diagnostics are
    /// written only then).
    pub(super) fn require_observed(&self) -> Result<(), GpuError> {
        crate::engine::require_announced(self.announced, self.observed_step, self.step)
            .map_err(|e| GpuError::Readback(e.to_string()))
    }

    pub(super) fn encoder(&mut self) -> &mut wgpu::CommandEncoder {
        self.encoder.get_or_insert_with(|| {
            self.ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("steps"),
                })
        })
    }

    pub(super) fn submit(&mut self) {
        if let Some(e) = self.encoder.take() {
            self.ctx.queue.submit([e.finish()]);
        }
        self.pending = 0;
    }

    /// Encode step one: hash, contacts, forces, velocities.
    /// A deforming cell: the cell at the current step in the parameters (period, lower corner, the grid over it,
    /// the flow and this step's remap), written after the work queued so far (which used the cell before).
    pub(super) fn deform_params(&mut self) {
        let Some(start) = self.cell0 else {
            return;
        };
        let (t, dt) = (self.step as f64 * self.dt, self.dt);
        let cell = start.at(t);
        self.periodic = Some(cell);
        let p = &mut self.params;
        (p.period, p.period_lo) = split_f32(cell.lengths());
        (p.cell_min, p.cell_min_lo) = split_f32(cell.min);
        (p.cell_centre, p.cell_centre_lo) = split_f32(0.5 * (cell.min + cell.max));
        for a in 0..3 {
            if cell.axes[a] {
                p.grid_origin[a] = cell.min[a] as f32;
                p.grid_inv[a] = (p.grid_dims[a] as f64 / (cell.max[a] - cell.min[a])) as f32;
                p.strain_rate[a] = start.strain_rate[a] as f32;
                p.remap[a] = (start.strain_rate[a] * dt).exp_m1() as f32;
            }
        }
        self.submit();
        self.ctx
            .queue
            .write_buffer(&self.params_buf, 0, bytemuck::bytes_of(&self.params));
    }

    pub(super) fn encode_step_one(&mut self) {
        if self.cell0.is_some() {
            self.deform_params();
        }
        let (n, cells, p) = (self.n, self.cells, self.parity());
        if self.recording {
            self.recorded_step = Some(self.step);
        }
        let observed = !self.announced || self.observing || self.recording;
        if observed {
            self.observed_step = Some(self.step);
        }
        let enc = self.encoder.get_or_insert_with(|| {
            self.ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("steps"),
                })
        });
        let (st, g) = (&self.stages, &self.groups);
        // Every kernel of the list build (hash, cell scan, fill, commit) is dispatched every step and does its work
        // only at the steps the step before (`advance_positions`), the host or a breaking contact bond marks for
        // a rebuild.
        let hash_count = |pass: &mut wgpu::ComputePass<'_>| {
            st.hash.dispatch(pass, "hash_count", &g.hash, n);
        };
        let variant = if self.recording && forces::recording_variant(self.features, self.record) {
            1
        } else if observed {
            0
        } else {
            forces::quiet_variant(self.features, self.record)
        };
        let cell_scan = |pass: &mut wgpu::ComputePass<'_>| g.cell_scan.encode(&st.scan, pass);
        let scatter = |pass: &mut wgpu::ComputePass<'_>| {
            st.hash.dispatch(pass, "hash_scatter", &g.hash, n);
        };
        let sort = |pass: &mut wgpu::ComputePass<'_>| {
            st.hash.dispatch(pass, "hash_sort_cells", &g.hash, cells);
        };
        let fill = |pass: &mut wgpu::ComputePass<'_>| {
            st.contacts
                .dispatch(pass, "contacts_fill", &g.contacts, n.max(1));
        };
        let forces = |pass: &mut wgpu::ComputePass<'_>| {
            st.forces
                .dispatch_variant(pass, "forces", variant, &g.forces[p], n);
        };
        let commit = |pass: &mut wgpu::ComputePass<'_>| {
            st.contacts
                .dispatch(pass, "contacts_commit", &g.contacts, n.max(1));
        };
        let mut kernels: Vec<profile::Kernel<'_>> = vec![
            ("hash_count", &hash_count),
            ("scan (cells)", &cell_scan),
            ("hash_scatter", &scatter),
            ("hash_sort_cells", &sort),
            ("contacts_fill", &fill),
            ("contacts_commit", &commit),
            ("forces", &forces),
        ];
        // One workgroup per servo wall, then (all having read the walls where they were) the moves.
        let servo_walls = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(v) = &self.servo {
                v.stage
                    .dispatch(pass, "servo_walls", &v.group, 64 * v.count);
            }
        };
        let servo_apply = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(v) = &self.servo {
                v.stage.dispatch(pass, "servo_apply", &v.group, v.count);
            }
        };
        if self.servo.is_some() {
            kernels.push(("servo_walls", &servo_walls));
            kernels.push(("servo_apply", &servo_apply));
        }
        let bonds = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(b) = &self.bonds {
                b.stage.dispatch(pass, "bonds", &b.group, n);
            }
        };
        if self.bonds.is_some() {
            kernels.push(("bonds", &bonds));
        }
        let velocities = |pass: &mut wgpu::ComputePass<'_>| {
            st.integrate
                .dispatch(pass, "integrate_velocities", &g.integrate[p], n);
        };
        // Fused, `forces` has done it.
        if !self.features.fused {
            kernels.push(("integrate_velocities", &velocities));
        }
        let clump_velocities = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(c) = &self.clumps {
                c.stage
                    .dispatch(pass, "clump_velocities", &c.group, c.count);
            }
        };
        if self.clumps.is_some() {
            kernels.push(("clump_velocities", &clump_velocities));
        }
        profile::encode(enc, "step one", &kernels, self.profiler.as_mut());
    }

    /// Encode step two: the clumps' members placed, every sphere's position (and, where it now is, the next step's
    /// list build and wall-slot guard), the device step counter.
    pub(super) fn encode_step_two(&mut self) {
        let (n, p) = (self.n, self.parity());
        let enc = self.encoder.get_or_insert_with(|| {
            self.ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("steps"),
                })
        });
        let (st, g) = (&self.stages, &self.groups);
        let positions = |pass: &mut wgpu::ComputePass<'_>| {
            st.integrate
                .dispatch(pass, "advance_positions", &g.integrate[p], n.max(1));
        };
        let clump_positions = |pass: &mut wgpu::ComputePass<'_>| {
            if let Some(c) = &self.clumps {
                c.stage.dispatch(pass, "clump_positions", &c.group, c.count);
            }
        };
        let step_end = |pass: &mut wgpu::ComputePass<'_>| {
            st.integrate.dispatch(pass, "step_end", &g.integrate[p], 1);
        };
        let mut kernels: Vec<profile::Kernel<'_>> = Vec::new();
        if self.clumps.is_some() {
            kernels.push(("clump_positions", &clump_positions));
        }
        kernels.push(("advance_positions", &positions));
        kernels.push(("step_end", &step_end));
        profile::encode(enc, "integrate", &kernels, self.profiler.as_mut());
        self.step += 1;
        self.pending += 1;
    }
}
