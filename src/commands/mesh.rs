//! `vesica mesh P Q`: the counts, radius, edge-length spread and defects of a triangulation.

use std::process::ExitCode;

use crate::error::{InputError, RunError};
use crate::mesh::{Mesh, MAX_P_PLUS_Q};

pub fn describe_mesh(p: u32, q: u32) -> Result<ExitCode, RunError> {
    if p == 0 && q == 0 {
        return Err(InputError("vesica mesh: p and q must not both be 0".into()).into());
    }
    if p as u64 + q as u64 > MAX_P_PLUS_Q as u64 {
        return Err(
            InputError(format!("vesica mesh: p + q must be at most {MAX_P_PLUS_Q}")).into(),
        );
    }
    let m = Mesh::icosadeltahedron(p, q);
    let l: Vec<f64> = m
        .edges
        .iter()
        .map(|e| (m.positions[e[0] as usize] - m.positions[e[1] as usize]).norm())
        .collect();
    let mean = l.iter().sum::<f64>() / l.len() as f64;
    let sd = (l.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / l.len() as f64).sqrt();
    let (lo, hi) = l
        .iter()
        .fold((f64::INFINITY, 0.0f64), |a, &x| (a.0.min(x), a.1.max(x)));
    let t = p * p + p * q + q * q;
    let chiral = if p != q && p > 0 && q > 0 {
        " (chiral)"
    } else {
        ""
    };
    println!("({p},{q}) icosadeltahedron, T = {t}{chiral}");
    println!(
        "N = {}  F = {}  E = {}",
        m.n_vertices(),
        m.triangles.len(),
        m.edges.len()
    );
    println!(
        "R = {:.6} (mean vertex radius, mean edge length 1)",
        m.radius
    );
    println!(
        "edge length: min {lo:.6}  max {hi:.6}  sd {sd:.6}  max/min {:.4}",
        hi / lo
    );
    let defects: Vec<String> = m.defects.iter().map(|d| d.to_string()).collect();
    println!("five-fold defects: {}", defects.join(" "));
    Ok(ExitCode::SUCCESS)
}
