//! The layers only point down: a file under `src/<module>/` names `crate::<other>` only where <other> is of a lower
//! layer (physics < scene < engine < cpu, gpu < io < cli; cpu and gpu never name each other). Unit-test modules at
//! the end of a file, comments and string literals are not read. The same rule as `../shared/tools/layers.py`.
use std::path::Path;

const LAYERS: &[&[&str]] = &[
    &["physics"],
    &["scene"],
    &["engine"],
    &["cpu", "gpu"],
    &["io"],
    &["cli"],
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// The code of a file without its trailing `#[cfg(test)] mod`, comments and the contents of string literals.
fn code_of(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod ") {
        Some(k) => &text[..k],
        None => text,
    };
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut k = 0;
    while k < b.len() {
        if b[k..].starts_with(b"//") {
            while k < b.len() && b[k] != b'\n' {
                k += 1;
            }
        } else if b[k..].starts_with(b"/*") {
            k += 2;
            while k < b.len() && !b[k..].starts_with(b"*/") {
                k += 1;
            }
            k += 2;
        } else if b[k] == b'"' {
            k += 1;
            while k < b.len() && b[k] != b'"' {
                k += if b[k] == b'\\' { 2 } else { 1 };
            }
            k += 1;
            out.push_str("\"\"");
        } else if b[k] == b'\'' && k + 2 < b.len() && (b[k + 2] == b'\'' || b[k + 1] == b'\\') {
            // A char literal ('"' or '\n'), not a lifetime.
            let end = b[k + 1..]
                .iter()
                .position(|&c| c == b'\'')
                .map_or(b.len(), |e| k + 2 + e);
            k = end;
        } else {
            out.push(b[k] as char);
            k += 1;
        }
    }
    out
}

/// The modules a piece of code names as `crate::m` or `crate::{m::..., n}`.
fn named_modules(code: &str) -> Vec<String> {
    let ident = |s: &str| -> String {
        s.trim_start()
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    let mut names = Vec::new();
    for (k, _) in code.match_indices("crate::") {
        let boundary = k == 0 || {
            let c = code.as_bytes()[k - 1];
            !(c.is_ascii_alphanumeric() || c == b'_')
        };
        if !boundary {
            continue;
        }
        let rest = &code[k + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let group = &group[..group.find('}').unwrap_or(group.len())];
            names.extend(group.split(',').map(ident));
        } else {
            names.push(ident(rest));
        }
    }
    names
}

#[test]
fn every_import_points_down_the_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    let mut dirs = vec![src.clone()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                files.push(p);
            }
        }
    }
    assert!(files.len() > 20, "src/ has {} files", files.len());
    let mut bad = Vec::new();
    let mut checked = 0;
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let first = rel.iter().next().unwrap().to_string_lossy();
        let module = first.trim_end_matches(".rs");
        let Some(own) = layer_of(module) else {
            continue;
        };
        checked += 1;
        let code = code_of(&std::fs::read_to_string(f).unwrap());
        for n in named_modules(&code) {
            if let Some(other) = layer_of(&n)
                && n != module
                && other >= own
            {
                bad.push(format!("{}: {module} names crate::{n}", rel.display()));
            }
        }
    }
    assert!(checked > 20);
    assert!(
        bad.is_empty(),
        "imports against the layers:\n{}",
        bad.join("\n")
    );
}

/// The check itself finds what it should: an upward path, a braced group and one across cpu and gpu.
#[test]
fn the_check_sees_paths_groups_and_skips_comments() {
    let code = code_of(
        "use crate::{io::output, physics};\n// crate::cli in a comment\nlet s = \"crate::cli\";\nfn f() -> crate::gpu::X {}\n#[cfg(test)]\nmod tests { use crate::cli; }\n",
    );
    assert_eq!(named_modules(&code), ["io", "physics", "gpu"]);
}
