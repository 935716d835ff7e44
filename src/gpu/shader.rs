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

/// The override constants of each shader variant a scene may use: (stage, constants).
pub fn variants() -> Vec<(&'static str, Vec<(&'static str, f64)>)> {
    let mut v = Vec::new();
    for stage in STAGES {
        if stage == "forces" {
            for hertz in [false, true] {
                for (pairs, walls) in [(false, false), (true, false), (false, true), (true, true)] {
                    v.push((
                        stage,
                        super::forces::constants(hertz, super::forces::Record { pairs, walls }),
                    ));
                }
            }
        } else if stage == "integrate" {
            v.push((stage, vec![("HERTZ", 0.0)]));
            v.push((stage, vec![("HERTZ", 1.0)]));
        } else {
            v.push((stage, Vec::new()));
        }
    }
    v.push(("render", Vec::new()));
    v.push(("contact_law_probe", vec![("HERTZ", 0.0)]));
    v.push(("contact_law_probe", vec![("HERTZ", 1.0)]));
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
