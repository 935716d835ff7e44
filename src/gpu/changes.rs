//! Mid-run changes on the GPU: `[[changes]]` rewriting the laws, bond tables made during a run, bonds installed
//! into their buffers. CPU twin: `CpuEngine::apply_changes`, `make_bonds`.
use super::*;

impl GpuEngine {
    /// Make the bond lists, their stage and buffers from `made` (i < j, law, state, intact), and rebind what
    /// reads them.
    #[allow(
        clippy::type_complexity,
        reason = "the bonds as the scene makes them, used once"
    )]
    pub(super) fn install_bonds(
        &mut self,
        made: &[(
            u32,
            u32,
            crate::physics::bond::BondLaw,
            crate::physics::bond::BondState,
            bool,
        )],
    ) -> Result<(), GpuError> {
        let precision = self.features.precision;
        let l = bonds::lists(self.n as usize, made);
        self.install_bond_bytes([
            bytemuck::cast_slice(&l.offsets),
            bytemuck::cast_slice(&l.partners),
            &precision.pack(&l.laws),
            &precision.pack(&l.states),
        ])
    }

    /// `install_bonds` from the buffers' bytes (offsets, partners, laws, state), as a checkpoint holds them.
    pub(super) fn install_bond_bytes(
        &mut self,
        [offsets, partners, laws, state]: [&[u8]; 4],
    ) -> Result<(), GpuError> {
        let precision = self.features.precision;
        let dev = &self.ctx.device;
        let offsets = buffer_init(dev, "bond_offsets", offsets);
        let partners = buffer_init(dev, "bond_partners", partners);
        let law_buf = buffer_init(dev, "bond_laws", laws);
        let state = buffer_init(dev, "bond_state", state);
        let diag = buffer(dev, "bond_diag", precision.row() * self.n as u64);
        let stage = match self.bonds.take() {
            Some(b) => b.stage,
            None => bonds::stage(dev, self.features)?,
        };
        let group = Self::bond_group(
            dev,
            &stage,
            &self.params_buf,
            &self.spheres,
            [&offsets, &partners, &law_buf, &state, &diag, &self.status],
        );
        self.bonds = Some(Bonds {
            stage,
            group,
            buffers: [offsets, partners, law_buf],
            state,
            diag,
        });
        self.rebuild_groups();
        // Pairs glued by a contact bond are not listed: the lists are built again with the new bonds.
        self.build_lists_now();
        Ok(())
    }

    /// At a `[[bonds]]` table's step: read the positions and the bonds so far back, add the table's bonds
    /// (pairs already bonded keep theirs) and install the lists. One round trip per table.
    /// Rewrite the law rows of the tables for the materials `[[changes]]` give at the current step (the work
    /// queued so far runs first: it used the old laws).
    pub(super) fn apply_changes(&mut self) -> Result<(), GpuError> {
        // Steps since the last check may have overflowed their lists: redo them first, so that no redone step
        // would run with the new laws.
        self.check(false)?;
        let Some((scene, pending)) = &mut self.changes else {
            return Ok(());
        };
        let step = self.step;
        pending.retain(|c| c.step > step);
        let (pairs, walls, meshes) = scene.law_tables(&scene.materials_at(step));
        let rows: Vec<[f64; 4]> = pairs
            .iter()
            .chain(&walls)
            .chain(&meshes)
            .flat_map(layout::law_rows)
            .collect();
        self.submit();
        let bytes = self.features.precision.pack(&rows);
        self.ctx.queue.write_buffer(&self.tables, 0, &bytes);
        Ok(())
    }

    pub(super) fn apply_bond_rules(&mut self) -> Result<(), GpuError> {
        let Some((scene, rules)) = self.later_bonds.take() else {
            return Ok(());
        };
        let (due, rest): (Vec<_>, Vec<_>) = rules.into_iter().partition(|r| r.step <= self.step);
        if due.is_empty() {
            self.later_bonds = Some((scene, rest));
            return Ok(());
        }
        self.check(false)?;
        let s = &self.spheres;
        let (pos, pos_lo) = (s.pos.clone(), s.pos_lo.clone());
        let mut bufs = vec![&pos, &pos_lo];
        let old = self.bonds.as_ref().map(|b| {
            (
                b.buffers[0].clone(),
                b.buffers[1].clone(),
                b.buffers[2].clone(),
                b.state.clone(),
            )
        });
        if let Some(o) = &old {
            bufs.extend([&o.0, &o.1, &o.2, &o.3]);
        }
        let raw = self.read(&bufs)?;
        let precision = self.features.precision;
        let (hi, lo) = (precision.unpack(&raw[0]), precision.unpack(&raw[1]));
        let v3 = |a: &[f64; 4]| Vec3::new(a[0], a[1], a[2]);
        let p: Vec<Vec3> = (0..self.n as usize)
            .map(|i| v3(&hi[i]) + v3(&lo[i]))
            .collect();
        // The bonds so far, from the entry of their lower sphere.
        let mut all: std::collections::BTreeMap<(u32, u32), _> = Default::default();
        if old.is_some() {
            let offsets: &[u32] = bytemuck::cast_slice(&raw[2]);
            let partners: &[u32] = bytemuck::cast_slice(&raw[3]);
            let (laws, states) = (precision.unpack(&raw[4]), precision.unpack(&raw[5]));
            for i in 0..self.n as usize {
                for k in offsets[i] as usize..offsets[i + 1] as usize {
                    let j = partners[k] & !bonds::CONTACT_BOND;
                    if j as usize <= i {
                        continue;
                    }
                    let (a, b) = (laws[2 * k], laws[2 * k + 1]);
                    let law = crate::physics::bond::BondLaw {
                        kind: if b[2] > 0.5 {
                            crate::physics::bond::BondKind::Contact
                        } else {
                            crate::physics::bond::BondKind::Parallel
                        },
                        kn: a[0],
                        ks: a[1],
                        tensile_strength: a[2],
                        shear_strength: a[3],
                        radius_multiplier: b[0],
                        thickness: b[1],
                    };
                    let (s0, s1) = (states[2 * k], states[2 * k + 1]);
                    let state = crate::physics::bond::BondState {
                        normal: s0[3],
                        shear: v3(&s0),
                        moment: v3(&s1),
                    };
                    all.insert((i as u32, j), (law, state, s1[3] > 0.5));
                }
            }
        }
        for rule in &due {
            for b in scene.bonds_by_rule(rule, &p) {
                all.entry((b.0, b.1))
                    .or_insert_with(|| (b.2, scene.bond_start(&b, &p), true));
            }
        }
        let made: Vec<_> = all
            .into_iter()
            .map(|((i, j), (law, st, intact))| (i, j, law, st, intact))
            .collect();
        self.install_bonds(&made)?;
        if !rest.is_empty() {
            self.later_bonds = Some((scene, rest));
        }
        Ok(())
    }
}
