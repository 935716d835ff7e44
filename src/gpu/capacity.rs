//! Capacity and growth on the GPU: the status checked every `CHECK_EVERY` steps, contact lists grown and the
//! frozen steps redone, wall-contact slots added.
use super::*;

impl GpuEngine {
    /// Check the contact lists. A list that overflowed froze the device at that step (`status.step`; every
    /// kernel since returned at once, `shaders/shared/status.wgsl`), so the state there is intact: grow the lists
    /// (keeping the half that step carries its history from), thaw the device and redo the steps up to where we
    /// were (`mid_step`: the current step's step one had been encoded too). No copy of the state is kept.
    pub(super) fn check(&mut self, mid_step: bool) -> Result<(), GpuError> {
        loop {
            let status_buf = self.status.clone();
            let bytes = self.read(&[&status_buf])?;
            let status: GpuStatus =
                bytemuck::pod_read_unaligned(&bytes[0][..std::mem::size_of::<GpuStatus>()]);
            self.checked = self.step;
            self.builds = status.rebuilds as u64;
            if status.wall_slots_lost != 0 {
                return Err(GpuError::Validation(format!(
                    "by step {}: a sphere touched more plane walls than its {} wall-contact slots (step two's guard \
                     should have grown them first); its wall contacts were lost",
                    status.step, self.params.wall_slots
                )));
            }
            if status.overflow == 0 {
                return Ok(());
            }
            // The device counts steps in a u32: how far it stopped behind the host, modulo 2^32.
            let target = self.step;
            let behind = (target as u32).wrapping_sub(status.step) as u64;
            if behind > target {
                return Err(GpuError::Readback(format!(
                    "the device froze at step {}, after the host's step {target}",
                    status.step
                )));
            }
            let frozen = target - behind;
            // A list overflow (the step's fill needed more entries), a sphere about to reach more plane walls
            // than it has slots for (`step_end` froze the step), or both.
            if status.max_contacts > self.params.capacity {
                let needed = (status.max_contacts as u64 * 3 / 2 + 1024)
                    .max(2 * self.params.capacity as u64);
                let row = self.features.precision.row();
                let fits = self.ctx.limits.max_storage_buffer_binding_size / row;
                if status.max_contacts as u64 > fits {
                    return Err(GpuError::TooLarge {
                        what: "contact entries".into(),
                        needed: status.max_contacts as u64,
                        fits,
                        limit: format!("max_storage_buffer_binding_size / {row} B"),
                    });
                }
                // The lists as large as asked where the buffers allow it, else as large as the step needs; where
                // not even that fits, the run stops here (the device state is the frozen step's).
                let plan = self.buffer_plan();
                let limits = &self.ctx.limits;
                let capacity = [needed.min(fits) as u32, status.max_contacts]
                    .into_iter()
                    .find(|&c| plan.check(c, limits).is_ok());
                match capacity {
                    Some(c) => self.grow(c),
                    None => {
                        let (what, bytes) = plan.largest(status.max_contacts);
                        return Err(GpuError::TooLarge {
                            what: format!(
                                "contact entries at step {} (the `{what}` buffer would need {bytes} B)",
                                status.step
                            ),
                            needed: status.max_contacts as u64,
                            fits: self.params.capacity as u64,
                            limit: format!(
                                "max_storage_buffer_binding_size {} B per buffer",
                                limits.max_storage_buffer_binding_size
                            ),
                        });
                    }
                }
            }
            if status.wall_slots_needed > self.params.wall_slots {
                self.grow_wall_slots(status.wall_slots_needed as usize)?;
            }
            // The step that overflowed is built again (a wall-slot freeze came before its build, if any).
            let thawed = GpuStatus {
                overflow: 0,
                rebuild_at: status.step,
                wall_slots_needed: 0,
                list_fill: 0,
                ..status
            };
            self.submit();
            self.ctx
                .queue
                .write_buffer(&self.status, 0, bytemuck::bytes_of(&thawed));
            self.step = frozen;
            let recording = std::mem::take(&mut self.recording);
            let observing = std::mem::take(&mut self.observing);
            while self.step < target {
                self.encode_step_one();
                self.encode_step_two();
                if self.pending >= SUBMIT_EVERY {
                    self.submit();
                }
            }
            (self.recording, self.observing) = (recording, observing);
            if mid_step {
                self.encode_step_one();
            }
            self.replays += 1;
        }
    }

    /// Record rows per sphere and wall slot in all (a row per plane-wall slot, two per mesh slot).
    pub(super) fn sphere_wall_rows(&self) -> usize {
        let slots = if self.features.meshes { MESH_SLOTS } else { 0 };
        self.n as usize * (self.params.wall_slots as usize + 2 * slots)
    }

    /// Bytes of the record at `capacity` list entries and the current wall slots.
    pub(super) fn record_bytes(&self, capacity: u32) -> u64 {
        Self::record_size(
            self.record,
            capacity,
            self.sphere_wall_rows(),
            self.features,
            self.n as usize,
        )
    }

    /// `GpuParams::torque_row` at the current capacity and wall slots.
    pub(super) fn torque_row(&self) -> u32 {
        Self::record_rows(self.record, self.params.capacity, self.sphere_wall_rows()) as u32
    }

    /// At least `needed` plane-wall slots per sphere (at a frozen step boundary): the wall history laid out again
    /// with each sphere's slots where they were, the record (in the lists being built) sized to match.
    pub(super) fn grow_wall_slots(&mut self, needed: usize) -> Result<(), GpuError> {
        let nw = self.n_walls;
        if needed > MAX_WALL_SLOTS && nw > MAX_WALL_SLOTS {
            return Err(too_many_walls(needed));
        }
        let new = needed
            .max(2 * self.params.wall_slots as usize)
            .min(nw)
            .min(MAX_WALL_SLOTS);
        self.set_wall_slots(new)
    }

    /// `new` plane-wall slots per sphere, each sphere's first ones kept where they were.
    pub(super) fn set_wall_slots(&mut self, new: usize) -> Result<(), GpuError> {
        let old = self.params.wall_slots as usize;
        let kept = old.min(new);
        let n = self.n as usize;
        if self.features.friction {
            let history = self.wall_history.clone();
            let raw = self.read(&[&history])?;
            let row = (self.features.precision.row() * self.features.history_rows()) as usize;
            let mesh = if self.features.meshes { MESH_SLOTS } else { 0 };
            let mut bytes = vec![0u8; n * (new + mesh) * row];
            for i in 0..n {
                bytes[i * new * row..(i * new + kept) * row]
                    .copy_from_slice(&raw[0][i * old * row..(i * old + kept) * row]);
            }
            bytes[n * new * row..].copy_from_slice(&raw[0][n * old * row..n * (old + mesh) * row]);
            self.wall_history = buffer_init(&self.ctx.device, "wall_history", &bytes);
        }
        self.params.wall_slots = new as u32;
        self.params.torque_row = self.torque_row();
        self.submit();
        self.ctx
            .queue
            .write_buffer(&self.params_buf, 0, bytemuck::bytes_of(&self.params));
        let record = self.record_bytes(self.params.capacity);
        self.lists[BUILDING] = Self::lists(
            &self.ctx.device,
            n,
            self.params.capacity,
            self.features,
            [record, step_one_bytes(n, self.features)],
        );
        self.rebuild_groups();
        Ok(())
    }

    /// New lists of `capacity` entries, the ones in use holding what they held (the ones being built are all
    /// written by the next build).
    pub(super) fn grow(&mut self, capacity: u32) {
        // The old lists as the work queued so far leaves them.
        self.submit();
        let device = &self.ctx.device;
        self.params.capacity = capacity;
        self.params.torque_row = self.torque_row();
        self.params_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&self.params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let record_bytes = self.record_bytes(capacity);
        let old = std::mem::replace(
            &mut self.lists,
            [
                Self::lists(device, self.n as usize, capacity, self.features, [0, 0]),
                Self::lists(
                    device,
                    self.n as usize,
                    capacity,
                    self.features,
                    [record_bytes, step_one_bytes(self.n as usize, self.features)],
                ),
            ],
        );
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("grow"),
        });
        let (from, to) = (&old[IN_USE], &self.lists[IN_USE]);
        for (a, b) in [
            (&from.ranges, &to.ranges),
            (&from.partners, &to.partners),
            (&from.history, &to.history),
        ] {
            enc.copy_buffer_to_buffer(a, 0, b, 0, a.size().min(b.size()));
        }
        self.ctx.queue.submit([enc.finish()]);
        self.rebuild_groups();
    }
}
