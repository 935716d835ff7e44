//! Saving and restoring the GPU engine's state (checkpoints): its buffers word for word, or a CPU reference's
//! state carried into the device's layout. The CPU twin is `CpuEngine::save_state`/`restore_state`.
use super::*;

impl GpuEngine {
    /// Continue from a checkpoint of the CPU reference (its state at the start of step `st.step`, in the scene's
    /// numbering): the positions (split into hi + lo), the velocities and spins at t - dt/2, the periods crossed,
    /// and with friction each contact's shear (and rolling moment) as a HELD entry of the lists in use and each
    /// wall contact's in a wall slot, which the build at this step carries as it carries its own. Scenes with
    /// clumps, bonds, servo walls or mesh contacts are refused (their device state has no CPU counterpart here).
    pub(super) fn restore_cpu_state(&mut self, st: &crate::engine::CpuState) -> Result<(), String> {
        let n = self.n as usize;
        let unsupported = [
            (self.clumps.is_some() || !st.clumps.is_empty(), "clumps"),
            (
                self.bonds.is_some() || self.later_bonds.is_some() || !st.bonds.is_empty(),
                "bonds",
            ),
            (self.servo.is_some(), "servo walls"),
            (!st.mesh_contacts.is_empty(), "mesh contacts"),
        ];
        if let Some((_, what)) = unsupported.iter().find(|(has, _)| *has) {
            return Err(format!(
                "the checkpoint was written by the CPU engine, and the GPU engine resumes a CPU checkpoint only \
                 for scenes without clumps, bonds, servo walls or mesh contacts (this one has {what}); resume it \
                 with --backend cpu"
            ));
        }
        st.check_against(n, self.n_walls, 0)?;
        if !st.image.is_empty() && st.image.len() != n {
            return Err(format!(
                "the checkpoint holds the periods crossed of {} spheres, the scene has {n}",
                st.image.len()
            ));
        }
        if st.contacts.iter().any(|c| c.i >= c.j) {
            return Err("a contact's pair is not in order (the lower id first)".into());
        }
        let rolling = self.features.rolling;
        let moments = st.contacts.len() + st.wall_contacts.len();
        if rolling && !st.rolling.is_empty() && st.rolling.len() != moments {
            return Err(format!(
                "the checkpoint holds {} rolling moments for {moments} contacts",
                st.rolling.len()
            ));
        }
        let moment = |k: usize| st.rolling.get(k).copied().unwrap_or([0.0; 3]);
        // Each sphere's wall contacts, which take its first slots (grown below where a sphere has more).
        let mut slots = vec![0usize; n];
        for c in &st.wall_contacts {
            slots[c.sphere as usize] += 1;
        }
        let most = slots.iter().copied().max().unwrap_or(0);
        if self.features.friction && most > MAX_WALL_SLOTS.min(self.n_walls) {
            return Err(format!(
                "a sphere of the checkpoint touches {most} plane walls, more than the GPU's {} slots",
                MAX_WALL_SLOTS.min(self.n_walls)
            ));
        }
        self.submit();
        self.step = st.step;
        let precision = self.features.precision;
        let gpu = |e: GpuError| e.to_string();

        // The sphere state, keeping each row's w (radius, inverse mass, inverse inertia) as the scene gave it.
        let ([vel, spin], _) = self.velocities();
        let (vel, spin, pos) = (vel.clone(), spin.clone(), self.spheres.pos.clone());
        let raw = self.read(&[&pos, &vel, &spin]).map_err(gpu)?;
        let rows = |k: usize, values: &[[f64; 3]]| -> Vec<[f64; 4]> {
            precision
                .unpack(&raw[k])
                .iter()
                .zip(values)
                .map(|(r, v)| [v[0], v[1], v[2], r[3]])
                .collect()
        };
        let hi = |x: f64| precision.high_part(x);
        let pos_rows = rows(0, &st.position);
        let hi_rows: Vec<[f64; 4]> = pos_rows
            .iter()
            .map(|r| [hi(r[0]), hi(r[1]), hi(r[2]), r[3]])
            .collect();
        let lo_rows: Vec<[f64; 4]> = pos_rows
            .iter()
            .map(|r| [r[0] - hi(r[0]), r[1] - hi(r[1]), r[2] - hi(r[2]), 0.0])
            .collect();
        let queue = &self.ctx.queue;
        queue.write_buffer(&pos, 0, &precision.pack(&hi_rows));
        queue.write_buffer(&self.spheres.pos_lo, 0, &precision.pack(&lo_rows));
        queue.write_buffer(&vel, 0, &precision.pack(&rows(1, &st.velocity)));
        queue.write_buffer(&spin, 0, &precision.pack(&rows(2, &st.spin)));
        if self.periodic.is_some() {
            let image: Vec<[i32; 4]> = (0..n)
                .map(|i| st.image.get(i).map_or([0; 4], |m| [m[0], m[1], m[2], 0]))
                .collect();
            queue.write_buffer(&self.spheres.image, 0, bytemuck::cast_slice(&image));
        }

        // The contacts' history: the lists in use hold each contact twice (once in each sphere's list, sorted by
        // partner), HELD, with the pair's shear (body i the lower id, as `forces` keeps it).
        let mut ranges = vec![0u32; 2 * n];
        if self.features.friction {
            let mut lists: Vec<Vec<(u32, usize)>> = vec![Vec::new(); n];
            for (k, c) in st.contacts.iter().enumerate() {
                lists[c.i as usize].push((c.j, k));
                lists[c.j as usize].push((c.i, k));
            }
            let entries = 2 * st.contacts.len();
            if entries as u64 > self.params.capacity as u64 {
                let entries = u32::try_from(entries).map_err(|_| {
                    format!("the checkpoint's {entries} list entries exceed the GPU's lists")
                })?;
                self.buffer_plan()
                    .check(entries, &self.ctx.limits)
                    .map_err(gpu)?;
                self.grow(entries);
            }
            let words = 3 * self.features.history_rows() as usize;
            let mut partners = Vec::with_capacity(entries);
            let mut history = Vec::with_capacity(words * entries);
            for (i, list) in lists.iter_mut().enumerate() {
                list.sort_unstable();
                ranges[2 * i] = partners.len() as u32;
                ranges[2 * i + 1] = list.len() as u32;
                for &(j, k) in list.iter() {
                    partners.push(j | HELD);
                    history.extend(st.contacts[k].shear);
                    if rolling {
                        history.extend(moment(k));
                    }
                }
            }
            let l = &self.lists[IN_USE];
            if !partners.is_empty() {
                self.ctx
                    .queue
                    .write_buffer(&l.partners, 0, bytemuck::cast_slice(&partners));
                self.ctx
                    .queue
                    .write_buffer(&l.history, 0, &precision.pack_scalars(&history));
            }
            // The wall contacts in each sphere's first slots, in the order the checkpoint lists them.
            if most > self.params.wall_slots as usize {
                self.set_wall_slots(most).map_err(gpu)?;
            }
            let per = self.params.wall_slots as usize;
            let history_rows = self.features.history_rows() as usize;
            let total = (self.wall_history.size() / precision.row()) as usize;
            let mut wall_rows = vec![[0.0; 4]; total];
            slots.fill(0);
            for (m, c) in st.wall_contacts.iter().enumerate() {
                let i = c.sphere as usize;
                let row = history_rows * (i * per + slots[i]);
                slots[i] += 1;
                wall_rows[row] = [c.shear[0], c.shear[1], c.shear[2], (c.wall + 1) as f64];
                if rolling {
                    let r = moment(st.contacts.len() + m);
                    wall_rows[row + 1] = [r[0], r[1], r[2], 0.0];
                }
            }
            self.ctx
                .queue
                .write_buffer(&self.wall_history, 0, &precision.pack(&wall_rows));
        }
        self.ctx
            .queue
            .write_buffer(&self.lists[IN_USE].ranges, 0, bytemuck::cast_slice(&ranges));
        let status = GpuStatus {
            step: st.step as u32,
            ..GpuStatus::default()
        };
        self.ctx
            .queue
            .write_buffer(&self.status, 0, bytemuck::bytes_of(&status));
        self.resume_here()
    }

    /// After a restored state: the lists built at this step (the positions of the last build are not in a
    /// checkpoint), the material changes of the scene applied as of this step, the status checked from here.
    pub(super) fn resume_here(&mut self) -> Result<(), String> {
        self.build_lists_now();
        if let Some((scene, pending)) = &mut self.changes {
            *pending = scene.changes.clone();
            self.apply_changes().map_err(|e| e.to_string())?;
        }
        self.checked = self.step;
        Ok(())
    }

    /// Mark the current step for a list build, after the host changed what the lists depend on (the bonds, a
    /// restored state). Builds never change results (`shaders/contacts.wgsl`), only what a step costs.
    pub(super) fn build_lists_now(&mut self) {
        self.submit();
        self.ctx.queue.write_buffer(
            &self.status,
            std::mem::offset_of!(GpuStatus, rebuild_at) as u64,
            bytemuck::bytes_of(&(self.step as u32)),
        );
    }

    /// The per-sphere and status buffers of the state at a step boundary, by name.
    pub(super) fn core_state(&self) -> Vec<(&'static str, wgpu::Buffer)> {
        let s = &self.spheres;
        // At a step boundary the velocities step one reads next.
        let ([vel, spin], _) = self.velocities();
        let mut state = vec![
            ("pos", s.pos.clone()),
            ("pos_lo", s.pos_lo.clone()),
            ("vel", vel.clone()),
            ("spin", spin.clone()),
            ("image", s.image.clone()),
            ("wall_history", self.wall_history.clone()),
            ("status", self.status.clone()),
        ];
        if let Some(b) = &self.bonds {
            // The lists too: tables applied later in the run change them.
            state.extend([
                ("bond_offsets", b.buffers[0].clone()),
                ("bond_partners", b.buffers[1].clone()),
                ("bond_laws", b.buffers[2].clone()),
                ("bond_state", b.state.clone()),
            ]);
        }
        if let Some(c) = &self.clumps {
            state.push(("clump_state", c.state.clone()));
        }
        if let Some(v) = &self.servo {
            // The servo moves its walls in the tables.
            state.extend([("tables", self.tables.clone()), ("servo", v.state.clone())]);
        }
        state
    }

    /// The buffers that make up the state at a step boundary, by name: the sphere state, wall history, status and
    /// the contact lists in use (their history).
    pub(super) fn state_buffers(&self) -> (Vec<&'static str>, Vec<wgpu::Buffer>) {
        let old = &self.lists[IN_USE];
        let mut named = self.core_state();
        named.extend([
            ("ranges", old.ranges.clone()),
            ("partners", old.partners.clone()),
            ("history", old.history.clone()),
        ]);
        named.into_iter().unzip()
    }
}
