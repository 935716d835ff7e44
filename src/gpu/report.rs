//! What the GPU engine reports about itself: dispatches, optional stages, memory, features, kernel times and
//! device traffic (`wgdem bench`, `wgdem info`).
use super::*;

impl GpuEngine {
    /// Compute dispatches per step: nine kernels (eight where `forces` does step one) plus the cells' prefix sum (the
    /// list build's dispatched every step).
    pub fn dispatches_per_step(&self) -> u32 {
        9 - u32::from(self.features.fused)
            + self.groups.cell_scan.dispatches()
            + u32::from(self.bonds.is_some())
            + 2 * u32::from(self.clumps.is_some())
            + 2 * u32::from(self.servo.is_some())
    }

    /// The stages built only for scenes that need them ("bonds", "clumps", "servo"), and the bytes of the per-sphere
    /// buffers they add to the core stages (the clump ids `contacts` reads; a one-row stand-in without clumps).
    pub fn optional_stages(&self) -> (Vec<&'static str>, u64) {
        let mut v = Vec::new();
        if self.bonds.is_some() {
            v.push("bonds");
        }
        if self.clumps.is_some() {
            v.push("clumps");
        }
        if self.servo.is_some() {
            v.push("servo");
        }
        (v, self.spheres.clump_of.size())
    }

    /// Device memory of the engine's buffers [bytes].
    pub fn memory_bytes(&self) -> u64 {
        let s = &self.spheres;
        let mut total = 0;
        for b in s.all() {
            total += b.size();
        }
        total += self.cell_count.size()
            + self.cell_start.size()
            + self.built.size()
            + self.wall_history.size()
            + self.tables.size();
        for l in &self.lists {
            total += l.ranges.size() + l.partners.size() + l.history.size();
        }
        if let Some(b) = &self.bonds {
            total +=
                b.state.size() + b.diag.size() + b.buffers.iter().map(|x| x.size()).sum::<u64>();
        }
        if let Some(c) = &self.clumps {
            total += c.state.size() + c.buffers.iter().map(|x| x.size()).sum::<u64>();
        }
        if let Some(v) = &self.servo {
            total += v.state.size();
        }
        total
    }

    /// The features the device was created with.
    pub fn device_features(&self) -> wgpu::Features {
        self.ctx.device.features()
    }

    /// GPU time per kernel [ns per step], stamped over the next `steps` steps (each kernel in a compute pass of its
    /// own); None where the adapter has no timestamp queries. Copies, clears and the gaps between passes are not in
    /// the stamps, so the kernels' sum is below a step's wall-clock time.
    pub fn stage_times(&mut self, steps: u32) -> Result<Option<Vec<(String, f64)>>, GpuError> {
        let timestamps = wgpu::Features::TIMESTAMP_QUERY;
        if steps == 0 || !self.ctx.device.features().contains(timestamps) {
            return Ok(None);
        }
        self.submit();
        self.profiler = Some(profile::Profiler::new(&self.ctx.device));
        for _ in 0..steps {
            Engine::step_one(self).map_err(|e| GpuError::Readback(e.to_string()))?;
            Engine::step_two(self);
        }
        let Some(profiler) = self.profiler.take() else {
            return Ok(None);
        };
        profiler.resolve(self.encoder());
        let stamps = self.read(&[&profiler.resolve])?;
        let period = self.ctx.queue.get_timestamp_period() as f64;
        Ok(Some(
            profiler
                .times(&stamps[0], period)
                .into_iter()
                .map(|(k, ns)| (k, ns / steps as f64))
                .collect(),
        ))
    }

    /// The traffic of the current step (after step one), counted per kernel, and its floor
    /// (`gpu::traffic`): the list sizes and the cell populations the contact search visits are read back.
    pub fn traffic(
        &mut self,
        builds_per_step: f64,
    ) -> Result<(Vec<crate::engine::KernelTraffic>, u64), GpuError> {
        self.require_observed()?;
        let out = self.read_lists()?;
        let diag = self.diag_buffer().clone();
        let diag = self.features.precision.unpack(&self.read(&[&diag])?[0]);
        // Directed sphere contacts, wall contacts, and the spheres without one (a pass over the diagnostics).
        let (touching, wall_contacts, wall_free) = diag
            .iter()
            .take(self.n as usize)
            .map(|d| contact_counts(d[0]))
            .fold((0.0, 0.0, 0u64), |(a, b, c), (x, y)| {
                (a + x, b + y, c + u64::from(y == 0.0))
            });
        // Each sphere's position and radius at the last build, which its search tested the keys from.
        let built = self.built.clone();
        let built = self.features.precision.unpack(&self.read(&[&built])?[0]);
        let [dx, dy, dz, _] = self.params.grid_dims.to_array().map(|d| d as i64);
        let wraps = [0, 1, 2].map(|k| self.features.periodic && self.params.period[k] > 0.0);
        let mut candidates = 0;
        let mut passed = 0;
        // The lists longer than `contacts_fill` keeps in registers: spheres, candidates, those the keys passed,
        // entries.
        let mut restaged = [0; 4];
        for (i, &c) in out.cell_of.iter().enumerate() {
            let c = c as i64;
            let (x, y, z) = (c % dx, c / dx % dy, c / (dx * dy));
            let own = built.get(i).map_or([0.0; 4], |b| b.map(|v| v as f32));
            let near = contacts::Near::of(own, &self.params, wraps);
            let (mut visited, mut near_ones) = (0, 0);
            for k in 0..27 {
                let o = [k % 3 - 1, k / 3 % 3 - 1, k / 9 - 1];
                let (cx, cy, cz) = (x + o[0] as i64, y + o[1] as i64, z + o[2] as i64);
                if cx < 0 || cy < 0 || cz < 0 || cx >= dx || cy >= dy || cz >= dz {
                    continue;
                }
                let cell = (cx + dx * (cy + dy * cz)) as usize;
                let range = out.cell_start[cell] as usize..out.cell_start[cell + 1] as usize;
                visited += range.len() as u64;
                near_ones += out
                    .keys
                    .get(range)
                    .unwrap_or_default()
                    .iter()
                    .filter(|&&key| contacts::key_near(&near, key, o))
                    .count() as u64;
            }
            candidates += visited;
            passed += near_ones;
            let len = (out.offsets[i + 1] - out.offsets[i]) as u64;
            if len > traffic::STAGED {
                restaged = [
                    restaged[0] + 1,
                    restaged[1] + visited,
                    restaged[2] + near_ones,
                    restaged[3] + len,
                ];
            }
        }
        let shape = traffic::StepShape {
            spheres: self.n as u64,
            entries: out.partners.len() as u64,
            touching: touching as u64,
            cells: self.cells as u64,
            walls: self.n_walls as u64,
            wall_slots: self.params.wall_slots as u64,
            wall_contacts: wall_contacts as u64,
            wall_free,
            table_rows: self.tables.size() / self.features.precision.row(),
            first_wall_row: self.params.wall_rows as u64,
            candidates,
            passed,
            restaged,
            builds_per_step,
            // Where observations are announced, the count is an unobserved step's.
            observed_per_step: if self.announced { 0.0 } else { 1.0 },
        };
        Ok((
            traffic::per_step(shape, self.features),
            traffic::floor(shape, self.features),
        ))
    }

    pub fn params(&self) -> &GpuParams {
        &self.params
    }
}
