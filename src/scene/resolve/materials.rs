//! Resolving the scene file: Materials and their contact laws (`[[materials]]`).
use super::*;

impl Resolver<'_> {
    pub(super) fn materials(&self, f: &SceneFile) -> Result<Vec<Material>, SceneError> {
        if f.materials.is_empty() {
            return Err(SceneError::Parse {
                at: self.at("materials"),
                message: "at least one [[materials]] is needed".into(),
            });
        }
        let mut out: Vec<Material> = Vec::new();
        for (i, m) in f.materials.iter().enumerate() {
            let p = |k: &str| format!("materials[{i}].{k}");
            if out.iter().any(|o| o.name == m.name) {
                return Err(self.invalid(&p("name"), format!("\"{}\"", m.name), "defined twice"));
            }
            let density = self.positive(&p("density"), m.density)?;
            let model = match m.model.as_str() {
                "linear" => {
                    for (k, v) in [
                        ("youngs_modulus", m.youngs_modulus),
                        ("poisson_ratio", m.poisson_ratio),
                    ] {
                        if let Some(v) = v {
                            return Err(self.invalid(
                                &p(k),
                                v,
                                "belongs to model = \"hertz-mindlin\", not \"linear\"",
                            ));
                        }
                    }
                    let kn = m.kn.ok_or_else(|| {
                        self.invalid(&p("kn"), "(missing)", "model = \"linear\" needs kn [N/m]")
                    })?;
                    let kn = self.positive(&p("kn"), kn)?;
                    let ks = self.non_negative(&p("ks"), m.ks.unwrap_or(kn))?;
                    MaterialModel::Linear { kn, ks }
                }
                "hertz-mindlin" => {
                    for (k, v) in [("kn", m.kn), ("ks", m.ks)] {
                        if let Some(v) = v {
                            return Err(self.invalid(
                                &p(k),
                                v,
                                "belongs to model = \"linear\", not \"hertz-mindlin\"",
                            ));
                        }
                    }
                    let e = m.youngs_modulus.ok_or_else(|| {
                        self.invalid(
                            &p("youngs_modulus"),
                            "(missing)",
                            "model = \"hertz-mindlin\" needs youngs_modulus [Pa]",
                        )
                    })?;
                    let e = self.positive(&p("youngs_modulus"), e)?;
                    let nu = m.poisson_ratio.ok_or_else(|| {
                        self.invalid(
                            &p("poisson_ratio"),
                            "(missing)",
                            "model = \"hertz-mindlin\" needs poisson_ratio",
                        )
                    })?;
                    if !(nu > -1.0 && nu < 0.5) {
                        return Err(self.invalid(&p("poisson_ratio"), nu, "must be in (-1, 0.5)"));
                    }
                    MaterialModel::HertzMindlin {
                        youngs_modulus: e,
                        poisson_ratio: nu,
                    }
                }
                other => {
                    return Err(self.invalid(
                        &p("model"),
                        format!("\"{other}\""),
                        "must be \"linear\" or \"hertz-mindlin\"",
                    ));
                }
            };
            let friction = self.non_negative(&p("friction"), m.friction)?;
            let rolling_friction = self.non_negative(&p("rolling_friction"), m.rolling_friction)?;
            let law = match model {
                MaterialModel::Linear { .. } => NormalLaw::Linear,
                MaterialModel::HertzMindlin { .. } => NormalLaw::Hertz,
            };
            let damping_ratio_normal = match (m.restitution, m.damping_ratio_normal) {
                (Some(_), Some(z)) => {
                    return Err(self.invalid(
                        &p("damping_ratio_normal"),
                        z,
                        "give restitution or damping_ratio_normal, not both",
                    ));
                }
                (Some(e), None) => {
                    damping::damping_ratio_for_restitution(law, e, m.clip_attractive)
                        .map_err(|why| self.invalid(&p("restitution"), e, why))?
                }
                (None, Some(z)) => self.non_negative(&p("damping_ratio_normal"), z)?,
                (None, None) => 0.0,
            };
            let damping_ratio_shear =
                self.non_negative(&p("damping_ratio_shear"), m.damping_ratio_shear)?;
            if !(0.0..1.0).contains(&m.local_damping) {
                return Err(self.invalid(
                    &p("local_damping"),
                    m.local_damping,
                    "must be in [0, 1)",
                ));
            }
            if let Some(first) = out.first()
                && std::mem::discriminant(&first.model) != std::mem::discriminant(&model)
            {
                return Err(self.invalid(
                    &p("model"),
                    format!("\"{}\"", m.model),
                    format!(
                        "all materials of a scene share one contact model; \"{}\" differs",
                        first.name
                    ),
                ));
            }
            out.push(Material {
                name: m.name.clone(),
                density,
                model,
                friction,
                rolling_friction,
                damping_ratio_normal,
                damping_ratio_shear,
                clip_attractive: m.clip_attractive,
                local_damping: m.local_damping,
            });
        }
        Ok(out)
    }
}
