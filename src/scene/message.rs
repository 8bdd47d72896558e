//! One-line messages: TOML syntax errors with their position, serde errors with the key
//! path, numbers printed compactly and long echoed values cut short.

use std::path::Path;

use super::InputError;

/// Longest run of a user's text (a value, a key, an override) a message repeats.
pub const ECHO_MAX: usize = 100;

pub use crate::error::Num;

/// `s` cut to `ECHO_MAX` characters (with a note of how much was left out).
pub fn clip(s: &str) -> String {
    let n = s.chars().count();
    if n <= ECHO_MAX {
        s.to_string()
    } else {
        let head: String = s.chars().take(ECHO_MAX).collect();
        format!("{head}... ({} more characters)", n - ECHO_MAX)
    }
}

/// A message with every quoted ("..." or `...`) run longer than `ECHO_MAX` cut short,
/// on one line.
pub fn clip_quoted(msg: &str) -> String {
    let msg = msg.trim().replace('\n', " ");
    let mut out = String::with_capacity(msg.len().min(1000));
    let mut rest = msg.as_str();
    while let Some(open) = rest.find(['"', '`']) {
        let q = rest.as_bytes()[open] as char;
        out.push_str(&rest[..=open]);
        let body = &rest[open + 1..];
        // The closing quote: the next unescaped one (serde quotes strings with `{:?}`).
        let mut end = None;
        let mut escaped = false;
        for (i, c) in body.char_indices() {
            if escaped {
                escaped = false;
            } else if c == '\\' && q == '"' {
                escaped = true;
            } else if c == q {
                end = Some(i);
                break;
            }
        }
        match end {
            Some(e) => {
                out.push_str(&clip(&body[..e]));
                out.push(q);
                rest = &body[e + 1..];
            }
            None => {
                out.push_str(&clip(body));
                rest = "";
            }
        }
    }
    out.push_str(rest);
    clip_total(&out)
}

/// A whole message is never more than a few echoes long.
fn clip_total(s: &str) -> String {
    let max = 6 * ECHO_MAX;
    if s.chars().count() <= max {
        s.to_string()
    } else {
        let head: String = s.chars().take(max).collect();
        format!("{head}...")
    }
}

/// A TOML syntax error as one line: the position and the parser's message, without its
/// source excerpt.
pub fn toml_syntax(path: &Path, text: &str, e: &toml::de::Error) -> InputError {
    let at = e.span().map(|sp| {
        let mut start = sp.start.min(text.len());
        while !text.is_char_boundary(start) {
            start -= 1;
        }
        let before = &text[..start];
        let line = before.matches('\n').count() + 1;
        let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        format!(" at line {line}, column {col}")
    });
    let mut reason = clip_quoted(e.message());
    if reason.is_empty() {
        reason = "the parser gave no reason".into();
    }
    if reason.contains("too large") {
        reason.push_str(
            " (TOML integers are at most 2^63 - 1; write a larger seed as a string, \
             seed = \"18446744073709551615\")",
        );
    }
    InputError(format!(
        "{}: not valid TOML{}: {reason}",
        path.display(),
        at.unwrap_or_default(),
    ))
}

/// A serde error met while reading the tables into the schema, naming the key path.
pub fn schema_error(path: &Path, e: serde_path_to_error::Error<toml::de::Error>) -> InputError {
    let key = e.path().to_string();
    let msg = e.into_inner().to_string();
    // toml appends its own "in `key`" line: the key is already named.
    let msg = msg.lines().next().unwrap_or("").trim().to_string();
    // A required table missing from the top level: say which, not "`.`: missing field".
    if key == "." {
        if let Some(t) = msg
            .strip_prefix("missing field `")
            .and_then(|m| m.strip_suffix('`'))
        {
            return InputError::at(path, t, format!("the required [{t}] table is missing"));
        }
    }
    InputError::at(path, &clip(&key), clip_quoted(&plain_types(&msg)))
}

/// serde's Rust type names as a user reads them: `expected u64` -> `expected a whole
/// number >= 0`, `expected f64` -> `expected a number`.
pub fn plain_types(msg: &str) -> String {
    let mut m = msg.to_string();
    for (rust, plain) in [
        ("expected u64", "expected a whole number >= 0"),
        ("expected u32", "expected a whole number >= 0"),
        ("expected u16", "expected a whole number >= 0"),
        ("expected u8", "expected a whole number >= 0"),
        ("expected usize", "expected a whole number >= 0"),
        ("expected i64", "expected a whole number"),
        ("expected i32", "expected a whole number"),
        ("expected f64", "expected a number"),
        ("expected f32", "expected a number"),
    ] {
        if let Some(rest) = m.strip_suffix(rust) {
            m = format!("{rest}{plain}");
        }
    }
    m
}

/// An integral float (`1e3`, `20.0`) where the schema wants a whole number: made an
/// integer before the tables are read, so `sweeps = 1e3` means 1000. Floats stay floats
/// for float keys (an integer reads as a float there), so converting every integral one
/// of magnitude below 2^53 (exact) changes no value.
pub fn integral_floats_to_integers(v: &mut toml::Value) {
    match v {
        // -0.0 stays a float (its sign is kept for float keys).
        toml::Value::Float(x)
            if x.is_finite()
                && x.fract() == 0.0
                && x.abs() < 9.007e15
                && (*x != 0.0 || x.is_sign_positive()) =>
        {
            *v = toml::Value::Integer(*x as i64);
        }
        toml::Value::Array(a) => a.iter_mut().for_each(integral_floats_to_integers),
        toml::Value::Table(t) => t
            .iter_mut()
            .for_each(|(_, x)| integral_floats_to_integers(x)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_compactly() {
        assert_eq!(Num(1e300).to_string(), "1e300");
        assert_eq!(Num(-1e-300).to_string(), "-1e-300");
        assert_eq!(Num(2.5).to_string(), "2.5");
        assert_eq!(Num(0.001).to_string(), "0.001");
        assert_eq!(Num(f64::INFINITY).to_string(), "inf");
        assert_eq!(Num(f64::NAN).to_string(), "NaN");
        assert_eq!(Num(4294967296.0).to_string(), "4294967296");
    }

    #[test]
    fn long_quoted_values_are_cut() {
        let long = "x".repeat(10_000);
        let m = clip_quoted(&format!("invalid type: string \"{long}\", expected f64"));
        assert!(m.len() < 200, "{m}");
        assert!(m.ends_with(", expected f64"), "{m}");
        assert!(m.contains("9900 more characters"), "{m}");
        let m = clip_quoted(&format!("unknown field `{long}`, expected one of `a`, `b`"));
        assert!(m.ends_with("expected one of `a`, `b`"), "{m}");
        // Short ones are left alone, escapes included.
        let s = r#"invalid value: string "a\"b", expected x"#;
        assert_eq!(clip_quoted(s), s);
        assert_eq!(clip_quoted("two\nlines"), "two lines");
    }
}
