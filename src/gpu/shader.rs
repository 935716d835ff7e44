//! WGSL sources of the stages, with the one-line preprocessor that splices `//! include shared/<file>.wgsl`.
//! Every stage's source and variant is validated with naga by `tests/gpu_shaders.rs` (no adapter needed).

/// The stages, by name (`shaders/<name>.wgsl`).
pub const STAGES: [&str; 5] = ["hash", "scan", "contacts", "forces", "integrate"];

fn raw(name: &str) -> Option<&'static str> {
    Some(match name {
        "hash" => include_str!("../../shaders/hash.wgsl"),
        "scan" => include_str!("../../shaders/scan.wgsl"),
        "contacts" => include_str!("../../shaders/contacts.wgsl"),
        "forces" => include_str!("../../shaders/forces.wgsl"),
        "integrate" => include_str!("../../shaders/integrate.wgsl"),
        "shared/params.wgsl" => include_str!("../../shaders/shared/params.wgsl"),
        "shared/status.wgsl" => include_str!("../../shaders/shared/status.wgsl"),
        "shared/grid.wgsl" => include_str!("../../shaders/shared/grid.wgsl"),
        "shared/contact.wgsl" => include_str!("../../shaders/shared/contact.wgsl"),
        "contact_law_probe" => include_str!("../../shaders/contact_law_probe.wgsl"),
        "render" => include_str!("../../shaders/render.wgsl"),
        _ => return None,
    })
}

/// The full source of a stage: each `//! include shared/x.wgsl` line replaced by that file (once per stage).
pub fn source(name: &str) -> Result<String, String> {
    let text = raw(name).ok_or_else(|| format!("no shader stage named {name}"))?;
    preprocess(text, &mut Vec::new())
}

fn preprocess(text: &str, seen: &mut Vec<String>) -> Result<String, String> {
    let mut out = String::with_capacity(text.len() * 2);
    for line in text.lines() {
        match line.trim().strip_prefix("//! include ") {
            Some(file) => {
                let file = file.trim().to_string();
                if !seen.contains(&file) {
                    let inner = raw(&file).ok_or_else(|| format!("unknown include {file}"))?;
                    seen.push(file);
                    out.push_str(&preprocess(inner, seen)?);
                }
            }
            None => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    Ok(out)
}

/// The physics a scene uses; the kernels are specialised to it through override constants (a scene without
/// friction builds kernels without shear history, moments or spin updates, and allocates no history buffers).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Features {
    pub hertz: bool,
    pub friction: bool,
    pub viscous: bool,
    pub local_damping: bool,
}

impl Features {
    pub fn of(scene: &crate::scene::Scene) -> Features {
        Features {
            hertz: scene.materials.iter().any(|m| {
                matches!(
                    m.model,
                    crate::physics::material::MaterialModel::HertzMindlin { .. }
                )
            }),
            friction: scene.has_friction(),
            viscous: scene.has_viscous_damping(),
            local_damping: scene.has_local_damping(),
        }
    }

    /// Everything on (what a scene using every feature gets).
    pub const ALL: Features = Features {
        hertz: false,
        friction: true,
        viscous: true,
        local_damping: true,
    };

    /// The override constants of `stage` for these features (`forces` also takes its record flags).
    pub fn constants(&self, stage: &str) -> Vec<(&'static str, f64)> {
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        match stage {
            "forces" => vec![
                ("HERTZ", b(self.hertz)),
                ("FRICTION", b(self.friction)),
                ("VISCOUS", b(self.viscous)),
            ],
            "contacts" => vec![("HISTORY", b(self.friction))],
            "integrate" => vec![
                ("ROTATION", b(self.friction)),
                ("LOCAL_DAMPING", b(self.local_damping)),
            ],
            "contact_law_probe" => vec![("HERTZ", b(self.hertz))],
            _ => Vec::new(),
        }
    }

    /// Every combination, for validating each variant.
    pub fn every() -> Vec<Features> {
        let mut v = Vec::new();
        for k in 0..16u32 {
            v.push(Features {
                hertz: k & 1 != 0,
                friction: k & 2 != 0,
                viscous: k & 4 != 0,
                local_damping: k & 8 != 0,
            });
        }
        v
    }
}

/// The override constants of each shader variant a scene may use: (stage, constants).
pub fn variants() -> Vec<(&'static str, Vec<(&'static str, f64)>)> {
    let mut v: Vec<(&'static str, Vec<(&'static str, f64)>)> = Vec::new();
    for stage in STAGES
        .iter()
        .copied()
        .chain(["contact_law_probe", "render"])
    {
        let mut seen: Vec<Vec<(&'static str, f64)>> = Vec::new();
        for f in Features::every() {
            let records: &[(bool, bool)] = if stage == "forces" {
                &[(false, false), (true, false), (false, true), (true, true)]
            } else {
                &[(false, false)]
            };
            for &(pairs, walls) in records {
                let c = if stage == "forces" {
                    super::forces::constants(f, super::forces::Record { pairs, walls })
                } else {
                    f.constants(stage)
                };
                if !seen.contains(&c) {
                    seen.push(c.clone());
                    v.push((stage, c));
                }
            }
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn includes_are_spliced_once() {
        let s = source("forces").expect("forces");
        assert_eq!(s.matches("struct Params {").count(), 1);
        assert!(s.contains("fn contact_force("));
        assert!(!s.contains("//! include"));
        let s = source("contacts").expect("contacts");
        assert_eq!(s.matches("struct Status {").count(), 1);
        assert!(source("nope").is_err());
    }
}
