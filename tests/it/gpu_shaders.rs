//! CPU-only checks of the WGSL (no adapter needed): every stage and every variant (override constants) parses and
//! validates with naga, and each Rust GPU struct has the size and field offsets naga computes for its WGSL twin.
use wgdem::gpu::{layout, shader};

fn parse(stage: &str) -> naga::Module {
    parse_in(stage, shader::Precision::F32)
}

fn parse_in(stage: &str, precision: shader::Precision) -> naga::Module {
    let src = shader::source_in(stage, precision).unwrap_or_else(|e| panic!("{e}"));
    naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{stage}: {}", e.emit_to_string(&src)))
}

#[test]
fn every_shader_variant_validates() {
    let mut f64_variants = 0;
    for (stage, precision, constants) in shader::variants() {
        let module = parse_in(stage, precision);
        let src = shader::source_in(stage, precision).unwrap_or_else(|e| panic!("{e}"));
        f64_variants += usize::from(precision == shader::Precision::F64);
        let mut validator = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        );
        let info = validator
            .validate(&module)
            .unwrap_or_else(|e| panic!("{stage} {precision:?}: {}", e.emit_to_string(&src)));
        let mut map = naga::back::PipelineConstants::default();
        for (k, v) in &constants {
            map.insert(k.to_string(), *v);
        }
        let (resolved, _) =
            naga::back::pipeline_constants::process_overrides(&module, &info, None, &map)
                .unwrap_or_else(|e| panic!("{stage} {precision:?} {constants:?}: {e:?}"));
        validator
            .validate_resolved_overrides(&resolved)
            .unwrap_or_else(|e| panic!("{stage} {precision:?} {constants:?}: {e:?}"));
        assert!(
            !resolved.entry_points.is_empty(),
            "{stage} has entry points"
        );
    }
    assert!(f64_variants >= 4, "every real stage has f64 variants");
}

/// SPIR-V's GLSL.std.450 has its trigonometric, hyperbolic, exponential and power functions for 16- and 32-bit
/// floats only: naga validates `sin` of an f64 and writes it, and lavapipe then returns what it likes (the f64
/// servo's cyclic target stayed at its mean). No f64 stage may call one on an f64; `shared/real64.wgsl`'s
/// `sin_cos` is the f64 sine and cosine.
#[test]
fn no_f64_stage_calls_a_transcendental_on_an_f64() {
    use naga::MathFunction as M;
    let unsupported = [
        M::Sin,
        M::Cos,
        M::Tan,
        M::Asin,
        M::Acos,
        M::Atan,
        M::Atan2,
        M::Sinh,
        M::Cosh,
        M::Tanh,
        M::Asinh,
        M::Acosh,
        M::Atanh,
        M::Exp,
        M::Exp2,
        M::Log,
        M::Log2,
        M::Pow,
    ];
    let mut checked = 0;
    let mut offenders = Vec::new();
    for stage in shader::REAL_STAGES {
        let module = parse_in(stage, shader::Precision::F64);
        let info = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{stage}: {e:?}"));
        let functions = module.functions.iter().map(|(h, f)| (f, &info[h])).chain(
            module
                .entry_points
                .iter()
                .enumerate()
                .map(|(k, e)| (&e.function, info.get_entry_point(k))),
        );
        for (function, fi) in functions {
            for (_, expr) in function.expressions.iter() {
                if let naga::Expression::Math { fun, arg, .. } = *expr {
                    checked += 1;
                    let width = fi[arg]
                        .ty
                        .inner_with(&module.types)
                        .scalar()
                        .map(|s| s.width);
                    if unsupported.contains(&fun) && width == Some(8) {
                        offenders.push(format!("{stage}: {fun:?} in {:?}", function.name));
                    }
                }
            }
        }
    }
    assert!(checked > 100, "only {checked} math calls seen");
    assert!(
        offenders.is_empty(),
        "64-bit transcendentals: {offenders:?}"
    );
}

#[test]
fn rust_structs_match_their_wgsl_twins() {
    // Where each twin is declared.
    let home = [
        ("Params", "hash"),
        ("StatusView", "contacts"),
        ("Law", "forces"),
        ("ScanParams", "scan"),
        ("Camera", "render"),
        ("ProbeInput", "contact_law_probe"),
        ("ProbeOutput", "contact_law_probe"),
    ];
    let sizes = layout::sizes();
    for (name, fields) in layout::offsets() {
        let stage = home.iter().find(|h| h.0 == name).map(|h| h.1).unwrap();
        let module = parse(stage);
        let (ty, span) = module
            .types
            .iter()
            .find_map(|(_, t)| match &t.inner {
                naga::TypeInner::Struct { members, span } if t.name.as_deref() == Some(name) => {
                    Some((members.clone(), *span))
                }
                _ => None,
            })
            .unwrap_or_else(|| panic!("no struct {name} in {stage}.wgsl"));
        let size = sizes.iter().find(|s| s.0 == name).unwrap().1;
        assert_eq!(span as usize, size, "{name}: size");
        assert_eq!(ty.len(), fields.len(), "{name}: field count");
        for (member, (field, offset)) in ty.iter().zip(&fields) {
            assert_eq!(member.name.as_deref(), Some(*field), "{name}: field order");
            assert_eq!(member.offset as usize, *offset, "{name}.{field}: offset");
        }
    }
}

/// llvmpipe over GL offers 16 storage buffers per stage (the smallest of the adapters tested); a stage with more
/// fails to build there. Counted from the WGSL itself.
#[test]
fn every_stage_fits_sixteen_storage_buffers() {
    for stage in shader::STAGES {
        let module = parse_in(stage, shader::Precision::F64);
        let storage = module
            .global_variables
            .iter()
            .filter(|(_, g)| matches!(g.space, naga::AddressSpace::Storage { .. }))
            .count();
        assert!(storage <= 16, "{stage}: {storage} storage buffers");
    }
}

/// Every compute stage's Rust tables against the WGSL, in every variant (after its override constants): binding k
/// is the WGSL variable the table names at index k, bound as the table says (uniform, read-only or read-write
/// storage), no binding is missing or extra; every entry point the table names exists with its workgroup size,
/// and the WGSL has no entry point the table lacks.
#[test]
fn every_stage_declares_its_bindings_and_entry_points_as_the_wgsl_has_them() {
    use wgdem::gpu::kernel::Slot;
    let mut checked = 0;
    for (stage, precision, constants) in shader::variants() {
        let Some((bindings, entries)) = shader::stage_tables(stage) else {
            continue;
        };
        let module = parse_in(stage, precision);
        let info = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap();
        let mut map = naga::back::PipelineConstants::default();
        for (k, v) in &constants {
            map.insert(k.to_string(), *v);
        }
        let (module, _) =
            naga::back::pipeline_constants::process_overrides(&module, &info, None, &map).unwrap();
        let mut found: Vec<(u32, String, Slot)> = module
            .global_variables
            .iter()
            .filter_map(|(_, g)| {
                let b = g.binding.as_ref()?;
                assert_eq!(b.group, 0, "{stage}: {:?} outside group 0", g.name);
                let slot = match g.space {
                    naga::AddressSpace::Uniform => Slot::Uniform,
                    naga::AddressSpace::Storage { access }
                        if access.contains(naga::StorageAccess::STORE) =>
                    {
                        Slot::ReadWrite
                    }
                    naga::AddressSpace::Storage { .. } => Slot::Read,
                    other => panic!("{stage}: {:?} in {other:?}", g.name),
                };
                Some((b.binding, g.name.clone().unwrap_or_default(), slot))
            })
            .collect();
        found.sort_by_key(|f| f.0);
        let declared: Vec<(u32, String, Slot)> = bindings
            .iter()
            .enumerate()
            .map(|(k, (name, slot))| (k as u32, name.to_string(), *slot))
            .collect();
        assert_eq!(
            found, declared,
            "{stage} {precision:?} {constants:?}: the WGSL's bindings against BINDINGS"
        );
        let mut wgsl: Vec<(String, u32)> = module
            .entry_points
            .iter()
            .map(|e| {
                assert_eq!(e.workgroup_size[1..], [1, 1], "{stage}: {}", e.name);
                (e.name.clone(), e.workgroup_size[0])
            })
            .collect();
        let mut table: Vec<(String, u32)> =
            entries.iter().map(|(n, w)| (n.to_string(), *w)).collect();
        wgsl.sort();
        table.sort();
        assert_eq!(
            wgsl, table,
            "{stage}: the WGSL's entry points against ENTRIES"
        );
        checked += 1;
    }
    assert!(checked > 100, "{checked} variants checked");
}

/// A bind group that names a binding the stage does not have, or an entry point it lacks, is a programmer's
/// mistake: it panics naming the stage and the name (a typo once skipped a kernel silently).
#[test]
fn an_unknown_entry_point_or_binding_fails_loudly() {
    let Ok(ctx) = wgdem::gpu::GpuContext::new() else {
        eprintln!("no adapter: the dispatch's check is not exercised here");
        return;
    };
    let stage = wgdem::gpu::scan::stage(&ctx.device).unwrap();
    let entry = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        stage.workgroup_size("scan_blcks")
    }));
    let message = entry.expect_err("an unknown entry point must panic");
    let text = message
        .downcast_ref::<String>()
        .cloned()
        .unwrap_or_default();
    assert!(
        text.contains("`scan`") && text.contains("`scan_blcks`"),
        "{text}"
    );
    let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: 256,
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let bind = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        stage.bind(&ctx.device, &[("params", &buffer), ("dta", &buffer)]);
    }));
    let message = bind.expect_err("a wrong binding name must panic");
    let text = message
        .downcast_ref::<String>()
        .cloned()
        .unwrap_or_default();
    assert!(text.contains("`scan`") && text.contains("dta"), "{text}");
}
