//! `[material]`: one type (eps with kappa or fvk) or several `[[material.types]]`, and
//! the line tension between unlike types.

use super::{Check, Checked};
use crate::model::material::MAX_TYPES;
use crate::scene::message::{clip, Num};
use crate::scene::{MaterialSpec, TypeSpec};

pub(super) fn check(c: &Check, m: &MaterialSpec) -> Checked {
    c.non_negative("material.line_tension", m.line_tension)?;
    match &m.types {
        None => one_type(c, m),
        Some(types) => several_types(c, m, types),
    }
}

fn one_type(c: &Check, m: &MaterialSpec) -> Checked {
    let eps = m
        .eps
        .ok_or_else(|| c.fail("material.eps", "missing (or give [[material.types]])"))?;
    c.positive("material.eps", eps)?;
    match (m.kappa, m.fvk) {
        (Some(_), Some(_)) => {
            return Err(c.fail("material.fvk", "give either kappa or fvk, not both"));
        }
        (None, None) => return Err(c.fail("material.kappa", "missing (or give fvk)")),
        (Some(k), None) => c.non_negative("material.kappa", k)?,
        (None, Some(g)) => c.positive("material.fvk", g)?,
    }
    if m.line_tension != 0.0 {
        return Err(c.fail(
            "material.line_tension",
            "needs two or more [[material.types]] (a one-type shell has no unlike edges)",
        ));
    }
    Ok(())
}

fn several_types(c: &Check, m: &MaterialSpec, types: &[TypeSpec]) -> Checked {
    for (key, v) in [
        ("material.eps", m.eps),
        ("material.kappa", m.kappa),
        ("material.fvk", m.fvk),
    ] {
        if v.is_some() {
            return Err(c.fail(
                key,
                "not allowed with [[material.types]]: give eps and kappa per type",
            ));
        }
    }
    if types.is_empty() || types.len() > MAX_TYPES {
        return c.out_of_range(
            "material.types",
            types.len(),
            &format!("between 1 and {MAX_TYPES} types"),
        );
    }
    if types.len() == 1 && m.line_tension != 0.0 {
        return Err(c.fail(
            "material.line_tension",
            "needs two or more [[material.types]] (one type has no unlike edges)",
        ));
    }
    let mut sum = 0.0;
    for (i, t) in types.iter().enumerate() {
        name(c, i, &t.name)?;
        c.positive(&format!("material.types[{i}].eps"), t.eps)?;
        c.non_negative(&format!("material.types[{i}].kappa"), t.kappa)?;
        if !(0.0..=1.0).contains(&t.fraction) {
            return c.out_of_range(
                &format!("material.types[{i}].fraction"),
                Num(t.fraction),
                "must be in [0, 1]",
            );
        }
        if types[..i].iter().any(|o| o.name == t.name) {
            return Err(c.fail(
                &format!("material.types[{i}].name"),
                format!("`{}` is used twice", clip(&t.name)),
            ));
        }
        sum += t.fraction;
    }
    if (sum - 1.0).abs() > 1e-6 {
        return c.out_of_range("material.types", Num(sum), "fractions must sum to 1");
    }
    Ok(())
}

/// Longest type name (names are stored comma-joined in the output file).
const MAX_TYPE_NAME: usize = 64;

fn name(c: &Check, i: usize, n: &str) -> Checked {
    let key = format!("material.types[{i}].name");
    let long = format!("is longer than {MAX_TYPE_NAME} characters");
    let why = if n.is_empty() {
        "is empty"
    } else if n.chars().count() > MAX_TYPE_NAME {
        &long
    } else if n.contains('\0') {
        "contains a NUL character"
    } else if n.chars().any(char::is_control) {
        "contains a control character (names must be printable)"
    } else if n.contains(',') {
        "contains a comma (the output file stores the names comma-separated)"
    } else if n.trim() != n {
        "starts or ends with white space"
    } else {
        return Ok(());
    };
    Err(c.fail(&key, format!("{:?} {why}", clip(n))))
}
