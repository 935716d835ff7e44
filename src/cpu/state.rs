//! Saving and restoring the reference engine's state (checkpoints, the Morton re-ordering): every sphere's state,
//! contact histories, the neighbour list's build positions, clumps, bonds, servos and the energy books. GPU twin:
//! `gpu/state.rs`.
use super::*;
use contacts::{Contact, WallContact};

impl CpuEngine {
    /// The complete state at the start of the current step (after step two), for a checkpoint.
    pub fn save_state(&self) -> crate::engine::CpuState {
        let s = &self.spheres;
        let v3 = |v: &Vec3| [v.x, v.y, v.z];
        crate::engine::CpuState {
            step: self.step,
            position: s.position.iter().map(v3).collect(),
            velocity: s.velocity.iter().map(v3).collect(),
            spin: s.spin.iter().map(v3).collect(),
            contacts: self
                .contacts
                .iter()
                .map(|c| (c.i, c.j, v3(&c.state.shear), c.shear_strain_energy))
                .collect(),
            image: s.image.clone(),
            neighbour_positions: self.reference_positions.iter().map(v3).collect(),
            neighbour_step: self.neighbour_step,
            clumps: self
                .clumps
                .iter()
                .map(|c| {
                    let q = c.orientation.quaternion();
                    let mut r = [0.0; 16];
                    for (k, v) in [c.position, c.velocity, c.angular_momentum, c.spin]
                        .iter()
                        .enumerate()
                    {
                        r[3 * k..3 * k + 3].copy_from_slice(v.as_slice());
                    }
                    r[12..].copy_from_slice(&[q.i, q.j, q.k, q.w]);
                    r
                })
                .collect(),
            bonds: self
                .bonds
                .iter()
                .map(|b| {
                    let (sh, m, l) = (b.state.shear, b.state.moment, &b.law);
                    let intact = if b.intact { 1.0 } else { 0.0 };
                    let kind = match l.kind {
                        crate::physics::bond::BondKind::Parallel => 0.0,
                        crate::physics::bond::BondKind::Contact => 1.0,
                    };
                    [
                        b.i as f64,
                        b.j as f64,
                        b.state.normal,
                        sh.x,
                        sh.y,
                        sh.z,
                        m.x,
                        m.y,
                        m.z,
                        intact,
                        kind,
                        l.kn,
                        l.ks,
                        l.tensile_strength,
                        l.shear_strength,
                        l.radius_multiplier,
                        l.thickness,
                    ]
                })
                .collect(),
            rolling: self
                .rolling_moments
                .iter()
                .chain(&self.wall_rolling)
                .map(v3)
                .collect(),
            mesh_contacts: self
                .wall_contacts
                .iter()
                .filter(|c| c.mesh != contacts::NO_MESH)
                .map(|c| {
                    (
                        c.sphere,
                        c.mesh,
                        c.triangle,
                        v3(&c.state.shear),
                        c.shear_strain_energy,
                    )
                })
                .collect(),
            wall_contacts: self
                .wall_contacts
                .iter()
                .filter(|c| c.mesh == contacts::NO_MESH)
                .map(|c| (c.sphere, c.wall, v3(&c.state.shear), c.shear_strain_energy))
                .collect(),
            servo: self
                .walls
                .iter()
                .take(self.n_walls)
                .map(|w| [w.servo_offset, w.servo_velocity])
                .chain(
                    self.meshes
                        .iter()
                        .map(|m| [m.servo_offset, m.servo_velocity]),
                )
                .collect(),
            numbering: Vec::new(),
            cumulative: self.cumulative,
            initial_total: self.initial_total,
            initial_potential: self.initial_potential,
            max_scale: self.max_scale,
        }
    }

    /// The neighbour list the saved run had: built again from the positions it was built at (in the periodic cell
    /// of that step), so that the next build comes at the same step and the energies are summed over the same
    /// chunks of it. A state without them (written before they were kept) has its list built at this step.
    pub(super) fn restore_neighbours(&mut self, st: &crate::engine::CpuState) {
        self.moved_past_skin = None;
        self.reference_positions.clear();
        if st.neighbour_positions.is_empty() {
            return;
        }
        if let Some(c) = self.cell0 {
            self.grid.set_cell(c.at(st.neighbour_step as f64 * self.dt));
        }
        self.reference_positions
            .extend(st.neighbour_positions.iter().map(|p| Vec3::from(*p)));
        self.build_neighbours();
        self.neighbour_step = st.neighbour_step;
        if let Some(cell) = self.periodic {
            self.grid.set_cell(cell);
        }
    }

    /// Continue from a saved state of the same scene, its neighbour list as it was (`restore_neighbours`).
    pub fn restore_state(&mut self, st: &crate::engine::CpuState) -> Result<(), String> {
        let n = self.spheres.len();
        st.check_against(n, self.n_walls, self.meshes.len())?;
        // Servo states: per wall, then per mesh (older checkpoints: none, all at rest).
        if !st.servo.is_empty() && st.servo.len() != self.n_walls + self.meshes.len() {
            return Err(format!(
                "the checkpoint holds servo states for {} walls and meshes, the scene has {}",
                st.servo.len(),
                self.n_walls + self.meshes.len()
            ));
        }
        let (walls, meshes) = st.servo.split_at(st.servo.len().min(self.n_walls));
        for (w, v) in self.walls.iter_mut().zip(walls) {
            w.servo_offset = v[0];
            w.servo_velocity = v[1];
        }
        for (m, v) in self.meshes.iter_mut().zip(meshes) {
            m.servo_offset = v[0];
            m.servo_velocity = v[1];
        }
        // What a step one kept is not the restored state's.
        self.observed_step = None;
        let s = &mut self.spheres;
        for i in 0..n {
            s.position[i] = Vec3::from(st.position[i]);
            s.velocity[i] = Vec3::from(st.velocity[i]);
            s.spin[i] = Vec3::from(st.spin[i]);
        }
        let state = |f: [f64; 3]| crate::physics::ContactState {
            shear: Vec3::from(f),
        };
        // Into the lists there are (a re-ordering every `renumber::RESORT_EVERY` steps restores a state; the old
        // lists are not held beside new ones).
        self.contacts.clear();
        self.contacts.extend(st.contacts.iter().map(|c| Contact {
            i: c.0,
            j: c.1,
            state: state(c.2),
            shear_strain_energy: c.3,
        }));
        self.contact_records.clear();
        self.contact_records
            .resize(self.contacts.len(), Default::default());
        self.wall_contacts.clear();
        self.wall_contacts.extend(
            st.wall_contacts
                .iter()
                .map(|c| WallContact {
                    sphere: c.0,
                    wall: c.1,
                    mesh: contacts::NO_MESH,
                    state: state(c.2),
                    shear_strain_energy: c.3,
                    ..WallContact::default()
                })
                .chain(st.mesh_contacts.iter().map(|c| WallContact {
                    sphere: c.0,
                    mesh: c.1,
                    triangle: c.2,
                    state: state(c.3),
                    shear_strain_energy: c.4,
                    ..WallContact::default()
                })),
        );
        if let Some(c) = self.cell0 {
            let cell = c.at(st.step as f64 * self.dt);
            self.periodic = Some(cell);
            self.grid.set_cell(cell);
        }
        if self.periodic.is_some() && st.image.len() == n {
            self.spheres.image.clone_from(&st.image);
        }
        if st.clumps.len() != self.clumps.len() {
            return Err(format!(
                "the checkpoint holds {} clumps, the scene {}",
                st.clumps.len(),
                self.clumps.len(),
            ));
        }
        if st
            .bonds
            .iter()
            .any(|r| r[0] as usize >= n || r[1] as usize >= n)
        {
            return Err("a bond names a sphere the scene does not have".into());
        }
        for (c, r) in self.clumps.iter_mut().zip(&st.clumps) {
            let v = |k: usize| Vec3::new(r[3 * k], r[3 * k + 1], r[3 * k + 2]);
            (c.position, c.velocity, c.angular_momentum, c.spin) = (v(0), v(1), v(2), v(3));
            // Bit for bit (renormalising would change the last bits of a clump's pose).
            c.orientation = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
                r[15], r[12], r[13], r[14],
            ));
        }
        // The bonds made so far, and the tables still to come.
        self.bonds = st
            .bonds
            .iter()
            .map(|r| Bond {
                i: r[0] as u32,
                j: r[1] as u32,
                state: crate::physics::bond::BondState {
                    normal: r[2],
                    shear: Vec3::new(r[3], r[4], r[5]),
                    moment: Vec3::new(r[6], r[7], r[8]),
                },
                intact: r[9] > 0.5,
                law: crate::physics::bond::BondLaw {
                    kind: if r[10] > 0.5 {
                        crate::physics::bond::BondKind::Contact
                    } else {
                        crate::physics::bond::BondKind::Parallel
                    },
                    kn: r[11],
                    ks: r[12],
                    tensile_strength: r[13],
                    shear_strength: r[14],
                    radius_multiplier: r[15],
                    thickness: r[16],
                },
            })
            .collect();
        self.bond_rules = self
            .scene
            .as_ref()
            .map_or(Vec::new(), |s| s.bond_rules.clone());
        self.bond_rules.retain(|r| r.step >= st.step);
        self.changes = self
            .scene
            .as_ref()
            .map_or(Vec::new(), |s| s.changes.clone());
        self.step = st.step;
        self.apply_changes();
        // The rolling moments sit beside the contacts (zero when the checkpoint has none).
        self.rolling_moments.clear();
        self.wall_rolling.clear();
        if self.rolling {
            let all = if st.rolling.is_empty() {
                vec![[0.0; 3]; self.contacts.len() + self.wall_contacts.len()]
            } else {
                st.rolling.clone()
            };
            if all.len() != self.contacts.len() + self.wall_contacts.len() {
                return Err("the checkpoint's rolling moments do not match its contacts".into());
            }
            let (pairs, walls) = all.split_at(self.contacts.len());
            self.rolling_moments = pairs.iter().map(|m| Vec3::from(*m)).collect();
            self.wall_rolling = walls.iter().map(|m| Vec3::from(*m)).collect();
        }
        self.step = st.step;
        self.time = st.step as f64 * self.dt;
        self.cumulative = st.cumulative;
        self.initial_total = st.initial_total;
        self.initial_potential = st.initial_potential;
        self.max_scale = st.max_scale;
        self.restore_neighbours(st);
        Ok(())
    }
}
