//! WGSL sources of the stages, with the one-line preprocessor that splices `//! include shared/<file>.wgsl`.
//! Every stage's source and variant is validated with naga by `tests/it/gpu_shaders.rs` (no adapter needed).

/// The stages, by name (`shaders/<name>.wgsl`).
pub const STAGES: [&str; 8] = [
    "hash",
    "scan",
    "contacts",
    "forces",
    "servo",
    "bonds",
    "integrate",
    "clumps",
];

fn raw(name: &str) -> Option<&'static str> {
    Some(match name {
        "hash" => include_str!("../../shaders/hash.wgsl"),
        "scan" => include_str!("../../shaders/scan.wgsl"),
        "contacts" => include_str!("../../shaders/contacts.wgsl"),
        "forces" => include_str!("../../shaders/forces.wgsl"),
        "integrate" => include_str!("../../shaders/integrate.wgsl"),
        "bonds" => include_str!("../../shaders/bonds.wgsl"),
        "clumps" => include_str!("../../shaders/clumps.wgsl"),
        "servo" => include_str!("../../shaders/servo.wgsl"),
        "shared/wall.wgsl" => include_str!("../../shaders/shared/wall.wgsl"),
        "shared/mesh.wgsl" => include_str!("../../shaders/shared/mesh.wgsl"),
        "shared/quat.wgsl" => include_str!("../../shaders/shared/quat.wgsl"),
        "shared/params.wgsl" => include_str!("../../shaders/shared/params.wgsl"),
        "shared/status.wgsl" => include_str!("../../shaders/shared/status.wgsl"),
        "shared/grid.wgsl" => include_str!("../../shaders/shared/grid.wgsl"),
        "shared/contact.wgsl" => include_str!("../../shaders/shared/contact.wgsl"),
        "shared/velocity.wgsl" => include_str!("../../shaders/shared/velocity.wgsl"),
        "shared/real.wgsl" => include_str!("../../shaders/shared/real.wgsl"),
        "shared/real64.wgsl" => include_str!("../../shaders/shared/real64.wgsl"),
        "contact_law_probe" => include_str!("../../shaders/contact_law_probe.wgsl"),
        "render" => include_str!("../../shaders/render.wgsl"),
        _ => return None,
    })
}

/// The float type of the state buffers and the contact arithmetic of the kernels (WGSL `real`). F64 needs the
/// adapter's SHADER_F64 (lavapipe has it, llvmpipe over GL does not) and doubles the float buffers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    #[default]
    F32,
    F64,
}

impl Precision {
    /// Bytes of one float.
    pub fn bytes(self) -> u64 {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }

    /// Bytes of one `vec4<real>` row.
    pub fn row(self) -> u64 {
        4 * self.bytes()
    }

    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }

    /// From "f32" or "f64".
    pub fn parse(text: &str) -> Option<Precision> {
        match text {
            "f32" => Some(Precision::F32),
            "f64" => Some(Precision::F64),
            _ => None,
        }
    }

    /// Rows of f64 values as this precision's bytes (what the kernels read).
    pub fn pack(self, rows: &[[f64; 4]]) -> Vec<u8> {
        self.pack_scalars(bytemuck::cast_slice(rows))
    }

    /// The high part of a position's coordinate as the kernels keep it (hi + lo): in f32 the nearest f32, the
    /// rest in the low part; in f64 the whole value, the low part zero.
    pub fn high_part(self, x: f64) -> f64 {
        match self {
            Precision::F32 => x as f32 as f64,
            Precision::F64 => x,
        }
    }

    /// Single f64 values as this precision's bytes (an `array<real>` the kernels read).
    pub fn pack_scalars(self, values: &[f64]) -> Vec<u8> {
        match self {
            Precision::F32 => {
                let v: Vec<f32> = values.iter().map(|&x| x as f32).collect();
                bytemuck::cast_slice(&v).to_vec()
            }
            Precision::F64 => bytemuck::cast_slice(values).to_vec(),
        }
    }

    /// Bytes the kernels wrote as rows of f64 values (f32 widened exactly).
    pub fn unpack(self, bytes: &[u8]) -> Vec<[f64; 4]> {
        match self {
            Precision::F32 => bytes
                .chunks_exact(16)
                .map(|c| {
                    let r: [f32; 4] = bytemuck::pod_read_unaligned(c);
                    r.map(|x| x as f64)
                })
                .collect(),
            Precision::F64 => bytes
                .chunks_exact(32)
                .map(bytemuck::pod_read_unaligned::<[f64; 4]>)
                .collect(),
        }
    }
}

/// The full source of a stage: each `//! include shared/x.wgsl` line replaced by that file (once per stage).
pub fn source(name: &str) -> Result<String, String> {
    source_in(name, Precision::F32)
}

/// `source` with `real` of the given precision (`shared/real.wgsl` or `shared/real64.wgsl`).
pub fn source_in(name: &str, precision: Precision) -> Result<String, String> {
    let text = raw(name).ok_or_else(|| format!("no shader stage named {name}"))?;
    preprocess(text, precision, &mut Vec::new())
}

fn preprocess(text: &str, precision: Precision, seen: &mut Vec<String>) -> Result<String, String> {
    let mut out = String::with_capacity(text.len() * 2);
    for line in text.lines() {
        match line.trim().strip_prefix("//! include ") {
            Some(file) => {
                let mut file = file.trim().to_string();
                if file == "shared/real.wgsl" && precision == Precision::F64 {
                    file = "shared/real64.wgsl".into();
                }
                if !seen.contains(&file) {
                    let inner = raw(&file).ok_or_else(|| format!("unknown include {file}"))?;
                    seen.push(file);
                    out.push_str(&preprocess(inner, precision, seen)?);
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
    /// Rolling resistance: a second history row per contact and a rolling moment (implies `friction`'s history
    /// and moments).
    pub rolling: bool,
    /// Fluid drag law (none: compiled out).
    pub drag: crate::physics::fluid::DragLaw,
    /// Applied loads on some spheres (a per-sphere buffer of force and moment).
    pub applied: bool,
    /// A periodic cell (nearest images, wrapped cells and positions, an image buffer).
    pub periodic: bool,
    /// Parallel bonds (the `bonds` stage and its buffers; spins are integrated).
    pub bonds: bool,
    /// 2D discs: `integrate` holds velocity z and spin x, y at zero.
    pub planar: bool,
    /// Clumps (the `clumps` stage and its buffers; `contacts` skips pairs within a clump).
    pub clumps: bool,
    /// Contact bonds (`contacts` skips the pairs they glue).
    pub contact_bonds: bool,
    /// Servo-controlled walls (the `servo` stage; `forces` keeps the wall rows of `record` on every step).
    pub servo: bool,
    /// Mesh walls (`forces` looks up triangles; history slots per sphere after the wall histories).
    pub meshes: bool,
    /// A deforming periodic cell (`integrate` remaps positions, `forces` adds the cell's flow).
    pub deform: bool,
    /// Step one's velocity update done by `forces` (FUSED in `shaders/forces.wgsl`): no force and torque buffers
    /// and no `integrate_velocities`, the velocities and spins double-buffered instead. Only for scenes without
    /// clumps, bonds or applied loads, whose stages read the forces (`GpuEngine::with_options` clears it there).
    pub fused: bool,
    /// Every sphere is of material 0, none is fixed and none a clump member: `forces` reads no material words
    /// (ONE_MATERIAL). A scene property, like `clumps`.
    pub one_material: bool,
    /// Not physics but arithmetic: the kernels' float type (the scene's own is f32).
    pub precision: Precision,
}

impl Features {
    pub fn of(scene: &crate::scene::Scene) -> Features {
        let f = Features {
            hertz: scene.materials.iter().any(|m| {
                matches!(
                    m.model,
                    crate::physics::material::MaterialModel::HertzMindlin { .. }
                )
            }),
            // History and moments exist with friction or rolling resistance.
            friction: scene.has_friction() || scene.has_rolling_resistance(),
            rolling: scene.has_rolling_resistance(),
            viscous: scene.has_viscous_damping(),
            local_damping: scene.has_local_damping(),
            drag: scene.fluid.map(|f| f.drag).unwrap_or_default(),
            applied: !scene.loads.is_empty(),
            periodic: scene.periodic.is_some(),
            bonds: !scene.bonds.is_empty() || !scene.bond_rules.is_empty(),
            planar: scene.thickness.is_some(),
            clumps: !scene.clumps.is_empty(),
            contact_bonds: scene
                .bonds
                .iter()
                .map(|b| b.2.kind)
                .chain(scene.bond_rules.iter().map(|r| r.law.kind))
                .any(|k| k == crate::physics::bond::BondKind::Contact),
            servo: scene.walls.iter().any(|w| w.servo.is_some())
                || scene.meshes.iter().any(|m| m.servo.is_some()),
            meshes: !scene.meshes.is_empty(),
            deform: scene.periodic.is_some_and(|c| c.deforms()),
            fused: true,
            one_material: scene.clumps.is_empty()
                && scene.spheres.iter().all(|b| b.material == 0 && !b.fixed),
            precision: Precision::F32,
        };
        Features {
            fused: f.can_fuse(),
            ..f
        }
    }

    /// Whether a sphere's position at the step before is x - v dt and the walls' poses then computable (no servo
    /// walls, periodic cell or clumps): `forces` then reads no wall-slot words of a sphere that touched no wall at
    /// the step before (FRESH_SLOTS).
    pub fn fresh_slots(&self) -> bool {
        !self.servo && !self.periodic && !self.clumps
    }

    /// Whether `forces` may do step one for these features (none of the stages that read the forces is built).
    pub fn can_fuse(&self) -> bool {
        !self.clumps && !self.bonds && !self.applied
    }

    /// Rows of history per wall or mesh contact slot (`vec4` rows: xyz, w = in contact): the shear force, and
    /// the rolling moment with rolling resistance.
    pub fn history_rows(&self) -> u64 {
        if self.rolling { 2 } else { 1 }
    }

    /// Bytes of history per sphere–sphere list entry (WGSL `pair_word` in `shaders/forces.wgsl`): three words of
    /// shear, three more of rolling moment with rolling resistance; none without friction.
    pub fn pair_history_bytes(&self) -> u64 {
        if self.friction {
            3 * self.history_rows() * self.precision.bytes()
        } else {
            0
        }
    }

    /// Everything on (what a scene using every feature gets).
    pub const ALL: Features = Features {
        hertz: false,
        friction: true,
        viscous: true,
        local_damping: true,
        rolling: true,
        drag: crate::physics::fluid::DragLaw::None,
        applied: false,
        periodic: false,
        bonds: false,
        planar: false,
        clumps: false,
        contact_bonds: false,
        servo: false,
        meshes: false,
        deform: false,
        fused: true,
        one_material: false,
        precision: Precision::F32,
    };

    /// The override constants of `stage` for these features (`forces` also takes its record flags).
    pub fn constants(&self, stage: &str) -> Vec<(&'static str, f64)> {
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        match stage {
            "forces" => vec![
                ("HERTZ", b(self.hertz)),
                ("FRICTION", b(self.friction)),
                ("VISCOUS", b(self.viscous)),
                ("ROLLING", b(self.rolling)),
                ("PERIODIC", b(self.periodic)),
                ("MESHES", b(self.meshes)),
                ("DEFORM", b(self.deform)),
                // Step one's specialisations (`shared/velocity.wgsl`), used only with FUSED.
                ("FUSED", b(self.fused)),
                ("LOCAL_DAMPING", b(self.fused && self.local_damping)),
                (
                    "DRAG",
                    if self.fused {
                        self.drag_constant()
                    } else {
                        0.0
                    },
                ),
                ("PLANAR", b(self.fused && self.planar)),
                ("ONE_MATERIAL", b(self.one_material)),
                ("FRESH_SLOTS", b(self.fresh_slots())),
            ],
            "contacts" => vec![
                ("HISTORY", b(self.friction)),
                ("ROLLING", b(self.rolling)),
                ("PERIODIC", b(self.periodic)),
                ("CLUMPS", b(self.clumps)),
                ("CONTACT_BONDS", b(self.contact_bonds)),
            ],
            "clumps" => vec![("APPLIED", b(self.applied)), ("PLANAR", b(self.planar))],
            "bonds" => vec![("PERIODIC", b(self.periodic))],
            "integrate" => vec![
                ("ROTATION", b(self.friction || self.bonds)),
                ("LOCAL_DAMPING", b(self.local_damping)),
                ("DRAG", self.drag_constant()),
                ("APPLIED", b(self.applied)),
                ("PERIODIC", b(self.periodic)),
                ("PLANAR", b(self.planar)),
                ("DEFORM", b(self.deform)),
                ("CLUMPS", b(self.clumps)),
            ],
            "contact_law_probe" => vec![("HERTZ", b(self.hertz))],
            // The record's layout (pair rows first) is the forces stage's: see `forces::pair_rows`.
            "servo" => vec![("HERTZ", b(self.hertz)), ("VISCOUS", b(self.viscous))],
            _ => Vec::new(),
        }
    }

    /// WGSL `DRAG` (`shaders/shared/velocity.wgsl`): 0 none, 1 Stokes, 2 Di Felice.
    fn drag_constant(&self) -> f64 {
        match self.drag {
            crate::physics::fluid::DragLaw::None => 0.0,
            crate::physics::fluid::DragLaw::Stokes => 1.0,
            crate::physics::fluid::DragLaw::DiFelice => 2.0,
        }
    }

    /// Every combination, for validating each variant.
    pub fn every() -> Vec<Features> {
        let mut v = Vec::new();
        use crate::physics::fluid::DragLaw;
        for k in 0..32u32 {
            for drag in [DragLaw::None, DragLaw::Stokes, DragLaw::DiFelice] {
                for applied in [false, true] {
                    v.push(Features {
                        hertz: k & 1 != 0,
                        friction: k & 2 != 0 || k & 16 != 0,
                        viscous: k & 4 != 0,
                        local_damping: k & 8 != 0,
                        rolling: k & 16 != 0,
                        drag,
                        applied,
                        // Toggled with `applied` (each only adds a buffer or a line): every value validated.
                        periodic: applied,
                        bonds: applied,
                        planar: applied,
                        clumps: applied,
                        contact_bonds: applied,
                        servo: applied,
                        meshes: applied,
                        deform: applied,
                        // Fused where it may be; `planar` is validated unfused, drag and damping both ways.
                        fused: !applied,
                        one_material: !applied,
                        precision: Precision::F32,
                    });
                }
            }
        }
        v
    }
}

/// A compute stage's binding and entry-point tables (`BINDINGS`, `ENTRIES` in its module), by the stage's name
/// (one of `STAGES`); what `tests/it/gpu_shaders.rs` checks against naga's reflection of the WGSL.
pub fn stage_tables(
    stage: &str,
) -> Option<(
    &'static super::kernel::Bindings,
    &'static super::kernel::Entries,
)> {
    use super::{bonds, clumps, contacts, forces, hash, integrate, scan, servo};
    Some(match stage {
        "hash" => (&hash::BINDINGS, &hash::ENTRIES),
        "scan" => (&scan::BINDINGS, &scan::ENTRIES),
        "contacts" => (&contacts::BINDINGS, &contacts::ENTRIES),
        "forces" => (&forces::BINDINGS, &forces::ENTRIES),
        "integrate" => (&integrate::BINDINGS, &integrate::ENTRIES),
        "servo" => (&servo::BINDINGS, &servo::ENTRIES),
        "bonds" => (&bonds::BINDINGS, &bonds::ENTRIES),
        "clumps" => (&clumps::BINDINGS, &clumps::ENTRIES),
        _ => return None,
    })
}

/// The stages that compute in `real` and so have an f64 variant.
pub const REAL_STAGES: [&str; 7] = [
    "hash",
    "contacts",
    "forces",
    "servo",
    "bonds",
    "integrate",
    "clumps",
];

/// One shader variant: a stage, its precision and its override constants.
pub type Variant = (&'static str, Precision, Vec<(&'static str, f64)>);

/// Every shader variant a scene may use: each stage in f32 with each set of override constants, and the stages
/// of `REAL_STAGES` in f64 as well.
pub fn variants() -> Vec<Variant> {
    let mut v: Vec<Variant> = Vec::new();
    for stage in STAGES
        .iter()
        .copied()
        .chain(["contact_law_probe", "render"])
    {
        let precisions: &[Precision] = if REAL_STAGES.contains(&stage) {
            &[Precision::F32, Precision::F64]
        } else {
            &[Precision::F32]
        };
        for &precision in precisions {
            let mut seen: Vec<Vec<(&'static str, f64)>> = Vec::new();
            for f in Features::every() {
                let records: &[(bool, bool)] = if stage == "forces" || stage == "servo" {
                    &[(false, false), (true, false), (false, true), (true, true)]
                } else {
                    &[(false, false)]
                };
                for &(pairs, walls) in records {
                    let record = super::forces::Record { pairs, walls };
                    for (torques, observed) in [(false, true), (true, true), (false, false)] {
                        let c = match stage {
                            "forces" => {
                                super::forces::constants(f, record, pairs, torques, observed)
                            }
                            "servo" => super::servo::constants(f, pairs),
                            _ => f.constants(stage),
                        };
                        if !seen.contains(&c) {
                            seen.push(c.clone());
                            v.push((stage, precision, c));
                        }
                    }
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

    #[test]
    fn the_f64_variant_swaps_only_the_real_alias() {
        let f32 = source_in("forces", Precision::F32).expect("f32");
        let f64 = source_in("forces", Precision::F64).expect("f64");
        assert_eq!(f32.matches("alias real = f32;").count(), 1);
        assert_eq!(f64.matches("alias real = f64;").count(), 1);
        assert!(!f64.contains("alias real = f32;"));
        // Everything outside the alias file is the same text.
        let body = |s: &str| s[s.find("struct Params").expect("Params")..].to_string();
        assert_eq!(body(&f32), body(&f64));
    }

    #[test]
    fn rows_round_trip_through_either_precision() {
        let rows = [[1.0, -2.5, 1.0 / 3.0, 1e-30]];
        assert_eq!(
            Precision::F64.unpack(&Precision::F64.pack(&rows)),
            rows.to_vec()
        );
        let back = Precision::F32.unpack(&Precision::F32.pack(&rows));
        assert_eq!(back[0][2], (1.0f64 / 3.0) as f32 as f64);
        assert_eq!(Precision::F32.pack(&rows).len(), 16);
        assert_eq!(Precision::F64.pack(&rows).len(), 32);
    }
}
