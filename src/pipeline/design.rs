//! `webtraction design`: the proposal in words and as JSON (the computation is
//! `crate::diagnose::design`).

use std::path::Path;

use serde_json::json;

use crate::diagnose::design::{at_scope, Proposal};
use crate::report::svg::fmt_num;

fn ids(p: &Proposal) -> Vec<&'static str> {
    p.hypotheses.iter().map(|h| h.id()).collect()
}

/// One JSON object: the hypotheses, the feasible range, the points and each pair's λ.
pub fn json(p: &Proposal, csv: &Path) -> serde_json::Value {
    let f = &p.feasible;
    json!({
        "dataset_cause": p.dataset_cause,
        "hypotheses": ids(p),
        "basis": p.basis,
        "feasible": {
            "exit_tension_N_per_m": f.exit_tension_n_per_m,
            "exit_tension_source": f.tension_source,
            "speed_m_per_s": f.speed_m_per_s,
            "speed_source": f.speed_source,
            "web_width_m": f.web_widths_m,
            "tested_exit_tension_N_per_m": f.tested_exit_tension_n_per_m,
            "tested_speed_m_per_s": f.tested_speed_m_per_s,
        },
        "grid_points": p.grid_points,
        "dropped_grid_points": p.dropped_grid_points,
        "level": p.level,
        "points": p.points.iter().map(|q| json!({
            "order": q.order, "web_id": q.web_id, "speed_m_per_s": q.speed_m_per_s,
            "exit_tension_N_per_m": q.exit_tension_n_per_m, "web_width_m": q.web_width_m,
            "separates": [q.target_truth.id(), q.target_rival.id()], "separates_at": q.target_scope,
            "min_lambda_after": q.min_lambda_after,
            "replicate": q.replicate, "tested_points": q.tested_points,
            "beyond_tested": q.beyond_tested,
        })).collect::<Vec<_>>(),
        "pairs": p.pairs.iter().map(|s| json!({
            "truth": s.truth.id(), "rival": s.rival.id(), "scope": s.scope,
            "lambda_now": s.lambda_now, "lambda_after": s.lambda_after,
            "power_now": p.power(s.lambda_now), "power_after": p.power(s.lambda_after),
        })).collect::<Vec<_>>(),
        "same_model": p.same.iter().map(|m| json!({
            "first": m.first.id(), "second": m.second.id(), "scope": m.scope,
        })).collect::<Vec<_>>(),
        "csv": csv.display().to_string(),
        "solves": p.solves,
        "failed_solves": p.failed_solves,
    })
}

/// What a proposed point repeats (the proposal's own earlier points at the same condition
/// and the dataset's), and what lies beyond the tested range.
fn repeats(replicate: usize, tested: usize, beyond: String) -> String {
    let mut parts = Vec::new();
    if replicate > 1 {
        parts.push(format!("repeat {replicate} of this condition"));
    }
    if tested > 0 {
        parts.push(format!(
            "{tested} test point{} here already",
            if tested == 1 { "" } else { "s" }
        ));
    }
    if !beyond.is_empty() {
        parts.push(format!("{beyond}: check the tester holds it"));
    }
    if parts.is_empty() {
        String::new()
    } else {
        format!("  [{}]", parts.join("; "))
    }
}

/// The proposal as a few lines of text.
pub fn readable(p: &Proposal, dataset: &Path, csv: &Path) -> String {
    let f = &p.feasible;
    let mut s = format!(
        "design for {}: the diagnosis says {}\n  hypotheses  {} ({})\n",
        dataset.display(),
        p.dataset_cause,
        ids(p).join(", "),
        p.basis
    );
    s += &format!(
        "  feasible    exit tension {:.1}–{:.1} N/m ({}); speed {:.3}–{:.3} m/s ({}); slit widths {} m; {} grid points ({} dropped where a solve failed)\n",
        f.exit_tension_n_per_m[0],
        f.exit_tension_n_per_m[1],
        f.tension_source,
        f.speed_m_per_s[0],
        f.speed_m_per_s[1],
        f.speed_source,
        f.web_widths_m
            .iter()
            .map(|w| format!("{w}"))
            .collect::<Vec<_>>()
            .join(", "),
        p.grid_points,
        p.dropped_grid_points
    );
    s += &format!("  proposed    ({})\n", csv.display());
    for q in &p.points {
        s += &format!(
            "    {:>2}  {:<10} speed {:>7} m/s  exit tension {:>6} N/m  width {} m  separates {} from {}{}  (smallest λ after: {:.1}){}\n",
            q.order,
            q.web_id,
            fmt_num(q.speed_m_per_s),
            fmt_num(q.exit_tension_n_per_m),
            q.web_width_m,
            q.target_truth.id(),
            q.target_rival.id(),
            at_scope(&q.target_scope),
            q.min_lambda_after,
            repeats(q.replicate, q.tested_points, q.beyond(f))
        );
    }
    if p.points.iter().any(|q| q.beyond_tension(f)) && f.tension_source != "given" {
        s += "  note        tensions beyond the tested ones come from the default range, an assumption about the tester: where it cannot hold them, give its range with --tension LO,HI\n";
    }
    s += &format!(
        "  separation  λ of each pair (truth, rival refitted) and the most powerful test's power at {}:\n",
        p.level
    );
    for r in &p.pairs {
        s += &format!(
            "    {:<16} vs {:<16} {:<10} now λ {:>7.2} (power {:.2})   with the proposal λ {:>7.2} (power {:.2})\n",
            r.truth.id(),
            r.rival.id(),
            r.scope,
            r.lambda_now,
            p.power(r.lambda_now),
            r.lambda_after,
            p.power(r.lambda_after)
        );
    }
    for m in &p.same {
        s += &format!(
            "    {} and {} are one model over the tester's range at their fits{}: no feasible test separates them\n",
            m.first.id(),
            m.second.id(),
            at_scope(&m.scope)
        );
    }
    s
}
