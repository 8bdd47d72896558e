//! `--set key.path=value`: one value of the scene's tables replaced before the tables
//! are read into the schema (so an override is checked exactly like the file).

use super::message::clip;

/// `a.b.c=value`: value is read as a TOML value (number, bool, array, quoted string),
/// else taken as a bare string. A numeric segment indexes an array (`material.types.1.eps`).
pub fn apply_override(table: &mut toml::Table, o: &str) -> Result<(), String> {
    let (key, raw) = o
        .split_once('=')
        .ok_or_else(|| "expected key.path=value".to_string())?;
    let key = key.trim();
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").expect("the table read from `v = ...` has v"),
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("bad key path `{}`", clip(key)));
    }
    let mut node: &mut toml::Value = table
        .entry(parts[0].to_string())
        .or_insert_with(|| toml::Value::Table(Default::default()));
    for (depth, part) in parts.iter().enumerate().skip(1) {
        let here = clip(&parts[..depth].join("."));
        node = match node {
            toml::Value::Table(t) => t
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(Default::default())),
            toml::Value::Array(a) => {
                let i: usize = part
                    .parse()
                    .map_err(|_| format!("`{here}` is a list: index it with a number"))?;
                let len = a.len();
                a.get_mut(i)
                    .ok_or_else(|| format!("`{here}` has {len} entries, no index {i}"))?
            }
            _ => return Err(format!("`{here}` is a value, not a table")),
        };
    }
    *node = value;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> toml::Table {
        toml::from_str(s).unwrap()
    }

    #[test]
    fn values_are_typed_and_paths_index_lists() {
        let mut t =
            table("[material]\n[[material.types]]\neps = 1.0\n[[material.types]]\neps = 2.0");
        apply_override(&mut t, "material.types.1.eps=3.5").unwrap();
        apply_override(&mut t, "sampler.kind=tempering").unwrap();
        apply_override(&mut t, "sampler.quench=true").unwrap();
        apply_override(&mut t, "sampler.ladder=[1e-4, 2e-4]").unwrap();
        assert_eq!(t["material"]["types"][1]["eps"].as_float(), Some(3.5));
        assert_eq!(t["material"]["types"][0]["eps"].as_float(), Some(1.0));
        assert_eq!(t["sampler"]["kind"].as_str(), Some("tempering"));
        assert_eq!(t["sampler"]["quench"].as_bool(), Some(true));
        assert_eq!(t["sampler"]["ladder"].as_array().map(|a| a.len()), Some(2));
    }

    #[test]
    fn bad_paths_say_why() {
        let mut t = table("[mesh]\np = 3\n[material]\n[[material.types]]\neps = 1.0");
        let e = apply_override(&mut t, "mesh.p.x=1").unwrap_err();
        assert_eq!(e, "`mesh.p` is a value, not a table");
        let e = apply_override(&mut t, "material.types.4.eps=1").unwrap_err();
        assert_eq!(e, "`material.types` has 1 entries, no index 4");
        let e = apply_override(&mut t, "material.types.hard.eps=1").unwrap_err();
        assert!(e.contains("index it with a number"), "{e}");
        assert!(apply_override(&mut t, "mesh..p=1").is_err());
        assert!(apply_override(&mut t, "no equals sign").is_err());
        let long = format!("{}..x=1", "k".repeat(5000));
        assert!(apply_override(&mut t, &long).unwrap_err().len() < 200);
    }
}
