//! Reading the GPU engine's buffers back: the lists, the contacts with their forces, wall poses and mesh shifts,
//! the forces (`Engine::contacts`, `observe`).
use super::*;

impl GpuEngine {
    /// Read buffers back (waits for the device).
    pub(super) fn read(&mut self, buffers: &[&wgpu::Buffer]) -> Result<Vec<Vec<u8>>, GpuError> {
        let total: u64 = buffers.iter().map(|b| b.size()).sum();
        let staging = self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: total.max(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut offset = 0;
        let enc = self.encoder.get_or_insert_with(|| {
            self.ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("read"),
                })
        });
        for b in buffers {
            enc.copy_buffer_to_buffer(b, 0, &staging, offset, b.size());
            offset += b.size();
        }
        self.submit();
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        if let Some(e) = self.ctx.take_error() {
            return Err(GpuError::Validation(e));
        }
        let view = staging
            .get_mapped_range(..)
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let mut out = Vec::new();
        let mut offset = 0usize;
        for b in buffers {
            out.push(view[offset..offset + b.size() as usize].to_vec());
            offset += b.size() as usize;
        }
        drop(view);
        staging.unmap();
        Ok(out)
    }

    /// Raw read-back of the stage outputs after the last step one, for the stage-twin tests.
    pub fn read_lists(&mut self) -> Result<StageOutputs, GpuError> {
        let l = &self.lists[IN_USE];
        let bufs = [
            self.cell_start.clone(),
            self.spheres.sorted.clone(),
            l.ranges.clone(),
            l.partners.clone(),
        ];
        let refs: Vec<&wgpu::Buffer> = bufs.iter().collect();
        let raw = self.read(&refs)?;
        let u = |b: &Vec<u8>, len: usize| -> Vec<u32> {
            bytemuck::cast_slice::<u8, u32>(b)
                .iter()
                .take(len)
                .copied()
                .collect()
        };
        let n = self.n as usize;
        let all = bytemuck::cast_slice::<u8, u32>(&raw[3]);
        let mut offsets = vec![0];
        let mut partners = Vec::new();
        for r in list_ranges(&raw[2], n, all.len())? {
            partners.extend(all[r].iter().map(|p| p & !HELD));
            offsets.push(partners.len() as u32);
        }
        let (cell_start, mut sorted) = (u(&raw[0], self.cells as usize + 1), u(&raw[1], 2 * n));
        let keys = sorted.split_off(n.min(sorted.len()));
        Ok(StageOutputs {
            cell_of: hash::cells_from_sorted(&cell_start, &sorted),
            cell_start,
            sorted,
            keys,
            partners,
            offsets,
        })
    }

    /// The contacts of the current step with the forces the recording variant kept (sphere pairs when the
    /// scene's outputs need them, wall contacts when it has walls); geometry from the f64 positions.
    /// Each wall's pose at the current step (after its step one): as prescribed, and for a servo wall with the
    /// displacement and velocity its servo gave this step, from the servo state's bytes (`servo_state`).
    pub(super) fn wall_poses(&self, servo_state: &[u8]) -> Vec<crate::physics::motion::WallPose> {
        let time = self.step as f64 * self.dt;
        let mut poses: Vec<_> = self.walls.iter().map(|w| w.pose(time)).collect();
        if let Some(v) = &self.servo {
            let rows = self.features.precision.unpack(servo_state);
            for (j, &k) in v.walls.iter().enumerate() {
                if k >= self.walls.len() {
                    continue;
                }
                let st = rows[layout::SERVO_ROWS * j + 5];
                // The state holds the next step's displacement; this step's is one step of velocity back.
                let offset = st[0] + st[1] - st[2] * self.dt;
                let w = &self.walls[k];
                let mut p = crate::physics::motion::wall_pose(
                    &w.motion,
                    w.point + w.normal * offset,
                    w.normal,
                    time,
                );
                p.velocity += w.normal * st[3];
                poses[k] = p;
            }
        }
        poses
    }

    /// Each mesh's displacement at the current step: as prescribed, plus a force control's along its axis (from
    /// the servo state's bytes, as `wall_poses`).
    pub(super) fn mesh_shifts(&self, servo_state: &[u8]) -> Vec<Vec3> {
        let time = self.step as f64 * self.dt;
        let mut out: Vec<Vec3> = self
            .meshes
            .iter()
            .map(|m| m.pose(time).0.centre - m.motion.pivot)
            .collect();
        if let Some(v) = &self.servo {
            let rows = self.features.precision.unpack(servo_state);
            for (j, &k) in v.walls.iter().enumerate() {
                let Some(m) = k.checked_sub(self.walls.len()) else {
                    continue;
                };
                let st = rows[layout::SERVO_ROWS * j + 5];
                if let Some(s) = self.meshes[m].servo {
                    out[m] += s.axis * (st[0] + st[1] - st[2] * self.dt);
                }
            }
        }
        out
    }

    pub fn contacts(&mut self) -> Result<Vec<ContactRow>, GpuError> {
        self.check(true)?;
        if self.recorded_step != Some(self.step) {
            return Err(GpuError::Readback(format!(
                "step {}: per-contact forces were not recorded (record_next_step before step one)",
                self.step
            )));
        }
        let l = &self.lists[IN_USE];
        let bufs = [
            self.spheres.pos.clone(),
            self.spheres.pos_lo.clone(),
            l.ranges.clone(),
            l.partners.clone(),
            self.record_buffer().clone(),
            self.servo
                .as_ref()
                .map_or(self.status.clone(), |v| v.state.clone()),
        ];
        let refs: Vec<&wgpu::Buffer> = bufs.iter().collect();
        let raw = self.read(&refs)?;
        let q = |k: usize| self.features.precision.unpack(&raw[k]);
        let u = |k: usize| -> &[u32] { bytemuck::cast_slice::<u8, u32>(&raw[k]) };
        let (pos, pos_lo, partners, record) = (q(0), q(1), u(3), q(4));
        let ranges = list_ranges(&raw[2], self.n as usize, partners.len())?;
        let wall_base = if self.record.pairs {
            self.params.capacity as usize
        } else {
            0
        };
        let v3 = |a: &[f64; 4]| Vec3::new(a[0], a[1], a[2]);
        let n = self.n as usize;
        let position = |i: usize| v3(&pos[i]) + v3(&pos_lo[i]);
        let radius = |i: usize| pos[i][3];
        let mut rows = Vec::new();
        if self.record.pairs {
            for (i, range) in ranges.iter().enumerate() {
                for k in range.clone() {
                    let j = (partners[k] & !HELD) as usize;
                    // Each pair once; entries within the skin but not touching are marked w = -1.
                    if j <= i || record[k][3] < 0.0 {
                        continue;
                    }
                    let d = position(j) - position(i);
                    let d = self.periodic.map_or(d, |c| c.min_image(d));
                    let dist = d.norm();
                    let normal = d / dist;
                    let overlap = radius(i) + radius(j) - dist;
                    rows.push(ContactRow {
                        i: i as u32,
                        partner: Partner::Sphere(j as u32),
                        point: position(i) + normal * (radius(i) - 0.5 * overlap),
                        normal,
                        overlap,
                        force: v3(&record[k]),
                        sliding: record[k][3] > 0.5,
                    });
                }
            }
        }
        if self.record.walls {
            let poses = self.wall_poses(&raw[5]);
            let slots = self.params.wall_slots as usize;
            for i in 0..n {
                // Each slot's code: 0 empty, else 1 + sliding + 2 wall; listed in wall order.
                let mut held: Vec<(usize, [f64; 4])> = record
                    [wall_base + i * slots..wall_base + (i + 1) * slots]
                    .iter()
                    .filter(|out| out[3] > 0.5)
                    .map(|out| ((out[3] as usize - 1) / 2, *out))
                    .collect();
                held.sort_by_key(|h| h.0);
                for (w, out) in held {
                    let pose = poses[w];
                    let normal = pose.normal;
                    let overlap = radius(i) - (position(i) - pose.point).dot(&normal);
                    rows.push(ContactRow {
                        i: i as u32,
                        partner: Partner::Wall(w as u32),
                        point: position(i) - normal * (radius(i) - 0.5 * overlap),
                        normal,
                        overlap,
                        force: v3(&out),
                        sliding: (out[3] as usize - 1) % 2 == 1,
                    });
                }
            }
        }
        if self.features.meshes {
            let base = wall_base + n * self.params.wall_slots as usize;
            for i in 0..n {
                for slot in 0..MESH_SLOTS {
                    let k = base + 2 * (i * MESH_SLOTS + slot);
                    let (out, geo) = (record[k], record[k + 1]);
                    if out[3] < 0.5 {
                        continue;
                    }
                    let code = out[3] as u32 - 1;
                    let normal = v3(&geo);
                    rows.push(ContactRow {
                        i: i as u32,
                        partner: Partner::Mesh(code / 2),
                        point: position(i) - normal * (radius(i) - 0.5 * geo[3]),
                        normal,
                        overlap: geo[3],
                        force: v3(&out),
                        sliding: code % 2 == 1,
                    });
                }
            }
        }
        Ok(rows)
    }

    /// Per-sphere force and torque after the last step one (f32 widened to f64 in the f32 kernels). Where `forces`
    /// does step one (`Features::fused`) the torques are kept only at a recorded step (`record_next_step`).
    pub fn read_forces(&mut self) -> Result<(Vec<Vec3>, Vec<Vec3>), GpuError> {
        let n = self.n as usize;
        let v = |rows: &[[f64; 4]]| -> Vec<Vec3> {
            rows.iter().map(|q| Vec3::new(q[0], q[1], q[2])).collect()
        };
        if self.features.fused {
            if self.recorded_step != Some(self.step) {
                return Err(GpuError::Readback(format!(
                    "step {}: the torques were not kept (record_next_step before step one)",
                    self.step
                )));
            }
            let bufs = [self.diag_buffer().clone(), self.record_buffer().clone()];
            let raw = self.read(&[&bufs[0], &bufs[1]])?;
            let (rows, record) = (
                self.features.precision.unpack(&raw[0]),
                self.features.precision.unpack(&raw[1]),
            );
            let t = self.params.torque_row as usize;
            let torques = if self.features.friction {
                v(&record[t..t + n])
            } else {
                vec![Vec3::zeros(); n]
            };
            return Ok((v(&rows[n..2 * n]), torques));
        }
        let bufs = [self.spheres.force.clone(), self.spheres.torque.clone()];
        let raw = self.read(&[&bufs[0], &bufs[1]])?;
        let rows = |b: &Vec<u8>| {
            let mut r = self.features.precision.unpack(b);
            r.truncate(n);
            r
        };
        Ok((v(&rows(&raw[0])), v(&rows(&raw[1]))))
    }
}
