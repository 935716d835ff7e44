//! Finds the line of a field path such as `materials[1].density` in a TOML text (for error messages).
use toml::de::{DeTable, DeValue};

/// 1-based line of the deepest part of `field` present in `text` (the whole path if it is there).
pub fn line_of(text: &str, field: &str) -> Option<usize> {
    let root = DeTable::parse(text).ok()?;
    let mut best: Option<usize> = None;
    let mut value: Option<&toml::Spanned<DeValue<'_>>> = None;
    for part in field.split('.') {
        let (key, indices) = split_indices(part);
        let table = match value {
            None => root.get_ref(),
            Some(v) => match v.get_ref() {
                DeValue::Table(t) => t,
                _ => break,
            },
        };
        let Some(v) = table.get(key) else { break };
        value = Some(v);
        best = Some(v.span().start);
        for i in indices {
            let Some(cur) = value else { break };
            let DeValue::Array(a) = cur.get_ref() else {
                break;
            };
            let Some(item) = a.get(i) else { break };
            value = Some(item);
            best = Some(item.span().start);
        }
    }
    best.map(|offset| line_at(text, offset))
}

/// 1-based line of a byte offset.
pub fn line_at(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// `name[2][0]` -> ("name", [2, 0]).
fn split_indices(part: &str) -> (&str, Vec<usize>) {
    let key_end = part.find('[').unwrap_or(part.len());
    let indices = part[key_end..]
        .split(['[', ']'])
        .filter(|s| !s.is_empty())
        .filter_map(|s| s.parse().ok())
        .collect();
    (&part[..key_end], indices)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nested_fields() {
        let text = "[simulation]\nsteps = 3\n\n[[materials]]\nname = \"a\"\n\n[[materials]]\nname = \"b\"\ndensity = -1\n";
        assert_eq!(line_of(text, "simulation.steps"), Some(2));
        assert_eq!(line_of(text, "materials[1].density"), Some(9));
        // A missing key falls back to its table.
        assert!(line_of(text, "materials[1].kn").is_some());
    }
}
