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
