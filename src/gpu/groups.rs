//! The GPU engine's bind groups and list buffers: which buffer each stage's binding gets, remade when a buffer
//! is replaced (lists grown, wall slots added, bonds installed).
use super::*;

impl GpuEngine {
    /// Which of the two velocity (and spin) buffers the current step's step one reads where fused: `vel` at even
    /// steps, `vel_next` at odd ones (the device runs the same steps as the host, a replay included); 0 unfused.
    pub(super) fn parity(&self) -> usize {
        if self.features.fused {
            (self.step % 2) as usize
        } else {
            0
        }
    }

    /// The velocity and spin buffers of the current step: at t - dt/2 (what step one reads; at a step boundary the
    /// state) and at t + dt/2 (after step one).
    pub(super) fn velocities(&self) -> ([&wgpu::Buffer; 2], [&wgpu::Buffer; 2]) {
        velocity_buffers(&self.spheres, self.features, self.parity())
    }

    /// Each sphere's diagnostics after step one (row i, `shaders/forces.wgsl`), where fused with the forces at rows
    /// n + i (the torques of a recorded step are in the record, `GpuParams::torque_row`).
    pub(super) fn diag_buffer(&self) -> &wgpu::Buffer {
        if self.features.fused {
            &self.lists[BUILDING].partners
        } else {
            &self.spheres.diag
        }
    }

    /// The recording variant's record: the history buffer of the lists being built, which holds nothing between
    /// a commit and the next build (`Lists`).
    pub(super) fn record_buffer(&self) -> &wgpu::Buffer {
        &self.lists[BUILDING].history
    }

    /// Rows of the record: one per list entry (pairs), then per sphere and wall slot (walls); where fused, the
    /// torques follow them (`GpuParams::torque_row`).
    pub(super) fn record_rows(record: forces::Record, capacity: u32, sphere_walls: usize) -> u64 {
        let pairs = if record.pairs { capacity as u64 } else { 0 };
        pairs + if record.walls { sphere_walls as u64 } else { 0 }
    }

    /// Bytes of the record, the torques of a fused step one (a row per sphere; none without friction, where every
    /// torque is zero) included.
    pub(super) fn record_size(
        record: forces::Record,
        capacity: u32,
        sphere_walls: usize,
        features: shader::Features,
        n: usize,
    ) -> u64 {
        let torques = if features.fused && features.friction {
            n as u64
        } else {
            0
        };
        features.precision.row()
            * (Self::record_rows(record, capacity, sphere_walls) + torques).max(1)
    }

    /// Lists of `capacity` entries; the history and partners buffers hold at least `[record, step one]` bytes (the
    /// record and what step one keeps, `step_one_bytes`, in the lists being built).
    pub(super) fn lists(
        device: &wgpu::Device,
        n: usize,
        capacity: u32,
        features: shader::Features,
        [record_bytes, step_one_bytes]: [u64; 2],
    ) -> Lists {
        Lists {
            ranges: buffer(device, "ranges", (8 * n as u64).max(MIN_BUFFER)),
            partners: buffer(
                device,
                "partners",
                (4 * capacity as u64)
                    .max(step_one_bytes)
                    .max(MIN_BUFFER)
                    .next_multiple_of(features.precision.row()),
            ),
            // Shear history exists only with friction (three words per entry, six with rolling resistance);
            // otherwise a stand-in fills the binding.
            history: buffer(
                device,
                "history",
                // Whole rows, so that the buffer also binds as an array of vec4 (the record).
                (features.pair_history_bytes() * capacity as u64)
                    .max(record_bytes)
                    .max(MIN_BUFFER)
                    .next_multiple_of(features.precision.row()),
            ),
        }
    }

    #[allow(clippy::too_many_arguments, reason = "every buffer a bind group names")]
    pub(super) fn make_groups(
        device: &wgpu::Device,
        st: &Stages,
        params: &wgpu::Buffer,
        s: &SphereBuffers,
        cell_count: &wgpu::Buffer,
        cell_start: &wgpu::Buffer,
        lists: &[Lists; 2],
        built: &wgpu::Buffer,
        status: &wgpu::Buffer,
        wall_history: &wgpu::Buffer,
        tables: &wgpu::Buffer,
        [bond_offsets, bond_partners, bond_state]: [&wgpu::Buffer; 3],
        cells: u32,
        features: shader::Features,
    ) -> Groups {
        let contacts = {
            let (new, old) = (&lists[BUILDING], &lists[IN_USE]);
            st.contacts.bind(
                device,
                &[
                    ("params", params),
                    ("pos", &s.pos),
                    ("cell_start", cell_start),
                    ("sorted", &s.sorted),
                    ("ranges", &new.ranges),
                    ("partners", &new.partners),
                    ("history", &new.history),
                    ("old_ranges", &old.ranges),
                    ("old_partners", &old.partners),
                    ("old_history", &old.history),
                    ("status", status),
                    ("pos_lo", &s.pos_lo),
                    ("clump_of", &s.clump_of),
                    ("bond_offsets", bond_offsets),
                    ("bond_partners", bond_partners),
                    ("bond_state", bond_state),
                    ("built", built),
                ],
            )
        };
        // Parity p: the velocities and spins step one reads and the ones it leaves (`velocity_buffers`).
        let forces = |p: usize| {
            let l = &lists[IN_USE];
            let ([vel, spin], [vel_next, spin_next]) = velocity_buffers(s, features, p);
            // Fused, the diagnostics and forces go to the lists being built, force and torque are the next
            // velocities and spins (without friction a stand-in: the spins never change).
            let (out_a, out_b, diag) = if features.fused {
                let spin_next = if features.friction {
                    spin_next
                } else {
                    &s.spin_next
                };
                (vel_next, spin_next, &lists[BUILDING].partners)
            } else {
                (&s.force, &s.torque, &s.diag)
            };
            st.forces.bind(
                device,
                &[
                    ("params", params),
                    ("pos", &s.pos),
                    ("vel", vel),
                    ("spin", spin),
                    ("props", &s.props),
                    ("material", &s.material),
                    ("tables", tables),
                    ("record", &lists[BUILDING].history),
                    ("ranges", &l.ranges),
                    ("partners", &l.partners),
                    ("history", &l.history),
                    ("wall_history", wall_history),
                    ("force_or_vel", out_a),
                    ("torque_or_spin", out_b),
                    ("diag", diag),
                    ("status", status),
                    ("pos_lo", &s.pos_lo),
                ],
            )
        };
        // Step two reads the velocities step one left.
        let integrate = |p: usize| {
            let (_, [vel, spin]) = velocity_buffers(s, features, p);
            st.integrate.bind(
                device,
                &[
                    ("params", params),
                    ("pos", &s.pos),
                    ("vel", vel),
                    ("spin", spin),
                    ("before", &lists[BUILDING].partners),
                    ("force", &s.force),
                    ("torque", &s.torque),
                    ("props", &s.props),
                    ("material", &s.material),
                    ("status", status),
                    ("pos_lo", &s.pos_lo),
                    ("applied", &s.applied),
                    ("image", &s.image),
                    ("tables", tables),
                    ("built", built),
                ],
            )
        };
        Groups {
            hash: st.hash.bind(
                device,
                &[
                    ("params", params),
                    ("pos", &s.pos),
                    ("cell_count", cell_count),
                    ("cell_start", cell_start),
                    ("sorted", &s.sorted),
                    ("status", status),
                ],
            ),
            cell_scan: ScanPlan::new(
                device,
                &st.scan,
                cell_count,
                cell_start,
                cells + 1,
                status,
                true,
            ),
            contacts,
            forces: [forces(0), forces(1)],
            integrate: [integrate(0), integrate(1)],
        }
    }

    pub(super) fn servo_group(&self, stage: &Stage, state: &wgpu::Buffer) -> wgpu::BindGroup {
        let s = &self.spheres;
        stage.bind(
            &self.ctx.device,
            &[
                ("params", &self.params_buf),
                ("pos", &s.pos),
                ("pos_lo", &s.pos_lo),
                ("material", &s.material),
                ("tables", &self.tables),
                ("record", self.record_buffer()),
                ("servo", state),
                ("status", &self.status),
                ("props", &s.props),
            ],
        )
    }

    pub(super) fn rebuild_groups(&mut self) {
        let standin = &self.bond_standin;
        let bond_lists = match &self.bonds {
            Some(b) => [&b.buffers[0], &b.buffers[1], &b.state],
            None => [standin; 3],
        };
        self.groups = Self::make_groups(
            &self.ctx.device,
            &self.stages,
            &self.params_buf,
            &self.spheres,
            &self.cell_count,
            &self.cell_start,
            &self.lists,
            &self.built,
            &self.status,
            &self.wall_history,
            &self.tables,
            bond_lists,
            self.cells,
            self.features,
        );
        if let Some(v) = &self.servo {
            let group = self.servo_group(&v.stage, &v.state);
            if let Some(v) = &mut self.servo {
                v.group = group;
            }
        }
        if let Some(b) = &mut self.bonds {
            let [offsets, partners, laws] = &b.buffers;
            b.group = Self::bond_group(
                &self.ctx.device,
                &b.stage,
                &self.params_buf,
                &self.spheres,
                [offsets, partners, laws, &b.state, &b.diag, &self.status],
            );
        }
    }

    /// The bind group of the `bonds` stage.
    pub(super) fn bond_group(
        device: &wgpu::Device,
        stage: &Stage,
        params: &wgpu::Buffer,
        s: &SphereBuffers,
        [offsets, partners, laws, state, diag, status]: [&wgpu::Buffer; 6],
    ) -> wgpu::BindGroup {
        stage.bind(
            device,
            &[
                ("params", params),
                ("pos", &s.pos),
                ("pos_lo", &s.pos_lo),
                ("vel", &s.vel),
                ("spin", &s.spin),
                ("bond_offsets", offsets),
                ("bond_partners", partners),
                ("bond_laws", laws),
                ("bond_state", state),
                ("force", &s.force),
                ("torque", &s.torque),
                ("bond_diag", diag),
                ("status", status),
            ],
        )
    }
}
