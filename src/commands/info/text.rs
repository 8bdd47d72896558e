//! The human summary of `vesica info`: one labelled line per subject.

use std::fmt::Write as _;

use super::Info;

/// At most 6 decimals, trailing zeros dropped (`2000`, `88.881284`).
fn short(x: f64) -> String {
    let s = format!("{x:.6}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Per-vertex energies as `run` prints them (8 decimals).
fn e(x: f64) -> String {
    format!("{x:.8}")
}

impl std::fmt::Display for Info {
    fn fmt(&self, out: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut s = String::new();
        let status = match (&self.writer, self.status.as_str()) {
            (Some(_), _) => "running".to_string(),
            (None, "running") => {
                "running, but no process writes it (killed or crashed)".to_string()
            }
            (None, "failed") => format!(
                "failed: {}",
                self.failure.as_deref().unwrap_or("(no reason recorded)")
            ),
            (None, other) => other.to_string(),
        };
        writeln!(s, "{}: {status}", self.file.display())?;
        if let Some(w) = &self.writer {
            let h = crate::os::lock::Holder {
                pid: w.pid,
                host: w.host.clone(),
                since: w.since.clone(),
            };
            writeln!(s, "  writer     {h}")?;
        }
        if let Some(sc) = &self.scene {
            let mut line = format!(
                "({},{}) icosadeltahedron, N = {}; gamma = {}; bend {}",
                sc.mesh[0],
                sc.mesh[1],
                sc.n_vertices,
                short(sc.gamma),
                sc.bend
            );
            if let Some(t) = sc.theta_c_deg {
                write!(line, " (theta_c = {t} deg)")?;
            }
            if sc.terms.iter().any(|t| t == "line_tension") {
                write!(
                    line,
                    "; line tension {}",
                    crate::scene::message::Num(sc.line_tension)
                )?;
            }
            if sc.terms.iter().any(|t| t == "pressure") {
                write!(
                    line,
                    "; pressure {}",
                    crate::scene::message::Num(sc.pressure)
                )?;
            }
            if let Some(seed) = sc.seed {
                write!(line, "; seed {seed}")?;
            }
            writeln!(s, "  scene      {line}")?;
            let types: Vec<String> = sc
                .types
                .0
                .iter()
                .map(|(n, c)| format!("{n} x {c}"))
                .collect();
            writeln!(
                s,
                "  terms      {}; types {}",
                sc.terms.join(", "),
                types.join(", ")
            )?;
            let mut line = format!(
                "{}, {} slot{}",
                sc.sampler,
                sc.slots,
                if sc.slots == 1 { "" } else { "s" }
            );
            if let Some(w) = sc.sweeps {
                write!(line, ", {w} sweeps")?;
            }
            if let Some(k) = &sc.parameter_ladder {
                write!(line, ", parameter ladder over {k}")?;
            }
            if sc.hmc == Some(true) {
                line.push_str(", HMC");
            }
            if sc.quench == Some(true) {
                line.push_str(", final quench");
            }
            writeln!(s, "  sampler    {line}")?;
        }
        let p = &self.progress;
        let mut line = match (p.sweeps_done, p.sweeps_total) {
            (Some(d), Some(t)) if t > 0 => {
                format!("{d}/{t} sweeps ({:.0}%)", 100.0 * d as f64 / t as f64)
            }
            (Some(d), _) => format!("{d} sweeps"),
            (None, _) => "sweeps done unknown".to_string(),
        };
        match (p.samples, p.frames) {
            (Some(a), Some(b)) => write!(line, "; {a} samples, {b} frames stored")?,
            _ if p.sweeps_done.is_some() => line.push_str(" at the last checkpoint"),
            _ => {}
        }
        if let Some(w) = self.wall_seconds {
            write!(line, "; {w:.1} s of wall time")?;
        }
        writeln!(s, "  progress   {line}")?;
        if let Some(c) = &p.checkpoint {
            let mut line = c.path.display().to_string();
            if let Some(d) = c.sweeps_done {
                write!(line, " at sweep {d}")?;
            }
            if let Some(t) = &c.written {
                write!(line, ", written {t}")?;
            }
            if let Some(e) = &c.error {
                write!(line, " (cannot be resumed from: {e})")?;
            }
            writeln!(s, "  checkpoint {line}")?;
        }
        for k in &self.slots {
            let mut line = match k.temperature {
                Some(t) => format!("T = {t:.3e}  E/N = {}", e(k.energy_per_vertex)),
                None => format!("E/N = {}", e(k.energy_per_vertex)),
            };
            let parts: Vec<String> = k
                .terms_per_vertex
                .0
                .iter()
                .map(|(t, v)| format!("{t} {v:.6}"))
                .collect();
            write!(line, " ({})", parts.join(", "))?;
            if k.from != "final" {
                write!(line, ", {}", k.from)?;
            }
            if let Some(b) = k.before_quench_per_vertex {
                write!(line, "; quenched from {}", e(b))?;
                match (&k.quench_criterion, k.quench_max_subgradient) {
                    (Some(c), _) if c == "cap" => {
                        line.push_str(" (stopped at the cap: not at a minimum)")
                    }
                    (Some(c), Some(m)) => write!(line, " (stopped by {c}, {m:.1e})")?,
                    (Some(c), None) => write!(line, " (stopped by {c})")?,
                    (None, _) if k.quench_converged == Some(false) => {
                        line.push_str(" (not converged)")
                    }
                    (None, _) => {}
                }
            }
            if let Some(c) = &k.shape_class {
                write!(line, "; {c}")?;
                if let Some(a) = k.asphericity {
                    write!(line, " (asphericity {a:.2e})")?;
                }
            }
            writeln!(s, "  slot {:<5} {line}", k.slot)?;
        }
        if let Some(b) = &self.best {
            let mut line = format!("lowest E/N = {}", e(b.lowest_per_vertex));
            if let (Some(step), Some(slot)) = (b.seen_at_sweep, b.slot) {
                write!(
                    line,
                    " (best configuration seen at sweep {step} in slot {slot})"
                )?;
            }
            writeln!(s, "  best       {line}")?;
        }
        if let Some(acc) = &self.exchange_acceptance {
            let list: Vec<String> = acc
                .iter()
                .map(|a| {
                    if a.is_nan() {
                        "-".into()
                    } else {
                        format!("{a:.2}")
                    }
                })
                .collect();
            writeln!(s, "  exchange   acceptance per pair {}", list.join(" "))?;
        }
        if let Some(pv) = &self.provenance {
            let mut line = pv
                .command_line
                .clone()
                .unwrap_or_else(|| "(command not recorded)".into());
            if let Some(h) = &pv.host {
                write!(line, "  on {h}")?;
            }
            writeln!(s, "  made by    {line}")?;
            let mut line = pv.start_time.clone().unwrap_or_else(|| "?".into());
            match &pv.end_time {
                Some(t) => write!(line, " -> {t}")?,
                None => line.push_str(" -> (not ended)"),
            }
            if let Some(first) = pv.sessions.first() {
                write!(line, "; {} threads", first.threads)?;
            }
            if let Some(r) = &pv.source_revision {
                write!(line, "; source {r}")?;
            }
            if let Some(v) = &self.program_version {
                write!(line, " (vesica {v})")?;
            }
            writeln!(s, "  when       {line}")?;
            for (i, ses) in pv.sessions.iter().enumerate().skip(1) {
                writeln!(
                    s,
                    "  resume {i:<3} {} -> {} on {}, {} threads: {}",
                    ses.start_time,
                    ses.end_time.as_deref().unwrap_or("(not ended)"),
                    ses.host,
                    ses.threads,
                    ses.outcome.as_deref().unwrap_or("killed or still running")
                )?;
            }
        }
        writeln!(s, "  next       {}", self.next)?;
        out.write_str(&s)
    }
}
