//! `--set KEY=VALUE`: edits of the parsed scenario document, in place.

use crate::ScenarioError;

/// Set one `key=value` in a parsed document. The value must be exactly one TOML value
/// (anything that would add keys or tables is refused) or a bare word
/// (`[A-Za-z_][A-Za-z0-9_-]*`), read as a string.
pub(crate) fn apply(doc: &mut toml::Table, spec: &str) -> Result<(), ScenarioError> {
    let bad = |reason: String| ScenarioError::Override {
        spec: shorten(spec),
        reason,
    };
    let (key, raw) = spec
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=VALUE, e.g. simulation.duration=20".into()))?;
    let key = key.trim();
    let value = parse_value(raw.trim()).map_err(bad)?;
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(bad("empty key part".into()));
    }
    let Some((last, path)) = parts.split_last() else {
        return Err(bad("empty key".into()));
    };
    let mut cur: &mut toml::Value = match path.first() {
        None => {
            let slot = doc
                .get_mut(*last)
                .ok_or_else(|| bad(format!("no key '{last}' in the scenario")))?;
            *slot = value;
            return Ok(());
        }
        Some(first) => doc
            .get_mut(*first)
            .ok_or_else(|| bad(format!("no key '{first}' in the scenario")))?,
    };
    for p in &path[1..] {
        cur = step(cur, p).ok_or_else(|| bad(format!("no key '{p}' under '{key}'")))?;
    }
    let slot = step(cur, last).ok_or_else(|| {
        bad(format!(
            "no key '{last}' there: only existing keys can be set (add optional keys to the file)"
        ))
    })?;
    *slot = value;
    Ok(())
}

fn parse_value(raw: &str) -> Result<toml::Value, String> {
    if let Ok(mut t) = toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        if t.len() == 1 {
            if let Some(v) = t.remove("v") {
                return Ok(v);
            }
        }
        return Err("the value must be one TOML value; it would add other keys or tables".into());
    }
    let bare = raw
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && raw
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if bare {
        Ok(toml::Value::String(raw.to_string()))
    } else {
        Err(format!(
            "'{}' is not a TOML value (quote strings: KEY='\"text\"')",
            shorten(raw)
        ))
    }
}

/// At most 80 characters of user text in a message.
fn shorten(s: &str) -> String {
    let one: String = s
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    if one.chars().count() > 80 {
        format!("{}...", one.chars().take(80).collect::<String>())
    } else {
        one
    }
}

/// A table's field or an array's element, by name or index.
fn step<'a>(v: &'a mut toml::Value, p: &str) -> Option<&'a mut toml::Value> {
    match v {
        toml::Value::Table(t) => t.get_mut(p),
        toml::Value::Array(a) => p.parse::<usize>().ok().and_then(|i| a.get_mut(i)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regression_issue7_set_cannot_inject_tables() {
        let mut doc: toml::Table = toml::from_str("[simulation]\nduration = 1.0\n").unwrap();
        let e = apply(&mut doc, "simulation.duration=20\n[extra]\nx=1").unwrap_err();
        assert!(e.to_string().contains("one TOML value"), "{e}");
        let e = apply(&mut doc, "simulation.duration=20\nstep = 3").unwrap_err();
        assert!(e.to_string().contains("one TOML value"), "{e}");
        assert!(!doc.contains_key("extra"));
        apply(&mut doc, "simulation.duration=20").unwrap();
        assert_eq!(doc["simulation"]["duration"].as_integer(), Some(20));
        apply(&mut doc, "simulation.duration=back-calculation").unwrap();
        assert_eq!(
            doc["simulation"]["duration"].as_str(),
            Some("back-calculation")
        );
        let e = apply(&mut doc, "simulation.duration=1 2").unwrap_err();
        assert!(e.to_string().contains("not a TOML value"), "{e}");
    }
}
