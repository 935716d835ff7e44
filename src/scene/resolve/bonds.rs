//! Resolving the scene file: Bonds made at the start and bond rules applied later (`[[bonds]]`).
use super::*;

impl Resolver<'_> {
    /// `[[bonds]]`: the rules, and the bonds of those at step 0 (every pair with surfaces within `gap`, nearest
    /// images in a periodic cell, both of whose materials are listed — any, when none are — and not of one clump);
    /// a later table's law replaces an earlier one's for a pair both would bond.
    #[allow(
        clippy::type_complexity,
        reason = "the bonds and their rules as the resolver returns them, used once"
    )]
    pub(super) fn bonds(
        &self,
        f: &SceneFile,
        materials: &[Material],
        spheres: &[SphereInit],
        periodic: Option<&Periodic>,
        planar: Option<f64>,
        clumps: &[Clump],
    ) -> Result<
        (
            Vec<(u32, u32, crate::physics::bond::BondLaw)>,
            Vec<BondRule>,
        ),
        SceneError,
    > {
        use crate::physics::bond::{BondKind, BondLaw};
        let mut out: std::collections::BTreeMap<(u32, u32), BondLaw> = Default::default();
        let mut later = Vec::new();
        for (k, b) in f.bonds.iter().enumerate() {
            let t = |x: &str| format!("bonds[{k}].{x}");
            let kind = match b.kind.as_str() {
                "parallel" => BondKind::Parallel,
                "contact" => BondKind::Contact,
                other => {
                    return Err(self.invalid(
                        &t("kind"),
                        format!("\"{other}\""),
                        "must be \"parallel\" or \"contact\"",
                    ));
                }
            };
            let (kn, ks) = match kind {
                BondKind::Parallel => {
                    let need = |field: &str, v: Option<f64>| {
                        let v = v.ok_or_else(|| {
                            self.invalid(&t(field), "(missing)", "a parallel bond needs it [Pa/m]")
                        })?;
                        self.positive(&t(field), v)
                    };
                    (
                        need("normal_stiffness", b.normal_stiffness)?,
                        need("shear_stiffness", b.shear_stiffness)?,
                    )
                }
                BondKind::Contact => {
                    for (field, v) in [
                        ("normal_stiffness", b.normal_stiffness),
                        ("shear_stiffness", b.shear_stiffness),
                    ] {
                        if let Some(v) = v {
                            return Err(self.invalid(
                                &t(field),
                                v,
                                "a contact bond has the contact's stiffness (the materials' kn, ks)",
                            ));
                        }
                    }
                    if let Some(m) = materials
                        .iter()
                        .find(|m| !matches!(m.model, MaterialModel::Linear { .. }))
                    {
                        return Err(self.invalid(
                            &t("kind"),
                            "\"contact\"",
                            format!(
                                "PFC's contact bond belongs to the linear model; material \"{}\" is not linear",
                                m.name
                            ),
                        ));
                    }
                    (0.0, 0.0)
                }
            };
            if b.step < 0 {
                return Err(self.invalid(&t("step"), b.step, "must be zero or a positive step"));
            }
            let law = BondLaw {
                kind,
                kn,
                ks,
                tensile_strength: self.positive(&t("tensile_strength"), b.tensile_strength)?,
                shear_strength: self.positive(&t("shear_strength"), b.shear_strength)?,
                radius_multiplier: self.positive(&t("radius_multiplier"), b.radius_multiplier)?,
                thickness: planar.unwrap_or(0.0),
            };
            let mut allowed = vec![b.materials.is_empty(); materials.len()];
            for name in &b.materials {
                allowed[self.material_index(&t("materials"), name, materials)?] = true;
            }
            let at_time = match b.time {
                Some(_) if b.step != 0 => {
                    return Err(self.invalid(
                        &t("time"),
                        b.time.unwrap_or(0.0),
                        "give step or time, not both",
                    ));
                }
                Some(time) => Some(self.non_negative(&t("time"), time)?).filter(|&t| t > 0.0),
                None => None,
            };
            let rule = BondRule {
                // A time becomes a step once dt is known (`resolve`).
                step: if at_time.is_some() {
                    u64::MAX
                } else {
                    b.step as u64
                },
                time: at_time,
                gap: self.non_negative(&t("gap"), b.gap)?,
                allowed,
                law,
            };
            if rule.step > 0 {
                later.push(rule);
                continue;
            }
            let p: Vec<Vec3> = spheres.iter().map(|s| s.position).collect();
            for (i, j, l) in bonds_by_rule(&rule, spheres, &p, periodic, clumps, materials) {
                out.insert((i, j), l);
            }
        }
        later.sort_by_key(|r| r.step);
        Ok((
            out.into_iter().map(|((i, j), l)| (i, j, l)).collect(),
            later,
        ))
    }
}
