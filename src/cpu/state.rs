//! Saving and restoring the reference engine's state (checkpoints, the Morton re-ordering): every sphere's state,
//! contact histories, the neighbour list's build positions, clumps, bonds, servos and the energy books. GPU twin:
//! `gpu/state.rs`.
use super::*;
use crate::engine::{
    BondKindRecord, BondRecord, ClumpRecord, MeshHistory, PairHistory, ServoRecord, WallHistory,
};
use crate::physics::bond::{BondKind, BondLaw, BondState};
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
                .map(|c| PairHistory {
                    i: c.i,
                    j: c.j,
                    shear: v3(&c.state.shear),
                    energy: c.shear_strain_energy,
                })
                .collect(),
            image: s.image.clone(),
            neighbour_positions: self.reference_positions.iter().map(v3).collect(),
            neighbour_step: self.neighbour_step,
            clumps: self
                .clumps
                .iter()
                .map(|c| {
                    let q = c.orientation.quaternion();
                    ClumpRecord {
                        centre: v3(&c.position),
                        velocity: v3(&c.velocity),
                        angular_momentum: v3(&c.angular_momentum),
                        spin: v3(&c.spin),
                        orientation: [q.i, q.j, q.k, q.w],
                    }
                })
                .collect(),
            bonds: self
                .bonds
                .iter()
                .map(|b| {
                    let l = &b.law;
                    BondRecord {
                        i: b.i,
                        j: b.j,
                        normal: b.state.normal,
                        shear: v3(&b.state.shear),
                        moment: v3(&b.state.moment),
                        intact: b.intact,
                        kind: match l.kind {
                            BondKind::Parallel => BondKindRecord::Parallel,
                            BondKind::Contact => BondKindRecord::Contact,
                        },
                        kn: l.kn,
                        ks: l.ks,
                        tensile_strength: l.tensile_strength,
                        shear_strength: l.shear_strength,
                        radius_multiplier: l.radius_multiplier,
                        thickness: l.thickness,
                    }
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
                .map(|c| MeshHistory {
                    sphere: c.sphere,
                    mesh: c.mesh,
                    triangle: c.triangle,
                    shear: v3(&c.state.shear),
                    energy: c.shear_strain_energy,
                })
                .collect(),
            wall_contacts: self
                .wall_contacts
                .iter()
                .filter(|c| c.mesh == contacts::NO_MESH)
                .map(|c| WallHistory {
                    sphere: c.sphere,
                    wall: c.wall,
                    shear: v3(&c.state.shear),
                    energy: c.shear_strain_energy,
                })
                .collect(),
            servo: self
                .walls
                .iter()
                .take(self.n_walls)
                .map(|w| ServoRecord {
                    offset: w.servo_offset,
                    velocity: w.servo_velocity,
                })
                .chain(self.meshes.iter().map(|m| ServoRecord {
                    offset: m.servo_offset,
                    velocity: m.servo_velocity,
                }))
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
    /// chunks of it. A state without them (saved before its first step) has its list built at this step.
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
            (w.servo_offset, w.servo_velocity) = (v.offset, v.velocity);
        }
        for (m, v) in self.meshes.iter_mut().zip(meshes) {
            (m.servo_offset, m.servo_velocity) = (v.offset, v.velocity);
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
            i: c.i,
            j: c.j,
            state: state(c.shear),
            shear_strain_energy: c.energy,
        }));
        self.contact_records.clear();
        self.contact_records
            .resize(self.contacts.len(), Default::default());
        self.wall_contacts.clear();
        self.wall_contacts.extend(
            st.wall_contacts
                .iter()
                .map(|c| WallContact {
                    sphere: c.sphere,
                    wall: c.wall,
                    mesh: contacts::NO_MESH,
                    state: state(c.shear),
                    shear_strain_energy: c.energy,
                    ..WallContact::default()
                })
                .chain(st.mesh_contacts.iter().map(|c| WallContact {
                    sphere: c.sphere,
                    mesh: c.mesh,
                    triangle: c.triangle,
                    state: state(c.shear),
                    shear_strain_energy: c.energy,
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
            .any(|b| b.i as usize >= n || b.j as usize >= n)
        {
            return Err("a bond names a sphere the scene does not have".into());
        }
        for (c, r) in self.clumps.iter_mut().zip(&st.clumps) {
            (c.position, c.velocity, c.angular_momentum, c.spin) = (
                Vec3::from(r.centre),
                Vec3::from(r.velocity),
                Vec3::from(r.angular_momentum),
                Vec3::from(r.spin),
            );
            // Bit for bit (renormalising would change the last bits of a clump's pose).
            let [i, j, k, w] = r.orientation;
            c.orientation = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(w, i, j, k));
        }
        // The bonds made so far, and the tables still to come.
        self.bonds = st
            .bonds
            .iter()
            .map(|r| Bond {
                i: r.i,
                j: r.j,
                state: BondState {
                    normal: r.normal,
                    shear: Vec3::from(r.shear),
                    moment: Vec3::from(r.moment),
                },
                intact: r.intact,
                law: BondLaw {
                    kind: match r.kind {
                        BondKindRecord::Parallel => BondKind::Parallel,
                        BondKindRecord::Contact => BondKind::Contact,
                    },
                    kn: r.kn,
                    ks: r.ks,
                    tensile_strength: r.tensile_strength,
                    shear_strength: r.shear_strength,
                    radius_multiplier: r.radius_multiplier,
                    thickness: r.thickness,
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
