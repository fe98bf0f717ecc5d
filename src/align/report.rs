//! The Alignment Score report as Markdown and as a self-contained HTML page, laid out like
//! the paper's tables: one row per driver, a column per scenario type, then the means over
//! in- and out-of-distribution drivers, for the human replay and each set of roll-outs.

use super::score::{GroupScore, SourceScore};
use super::AlignReport;
use crate::stats::plots::esc;
use std::collections::BTreeSet;
use std::fmt::Write as _;

fn types(s: &SourceScore) -> Vec<String> {
    let set: BTreeSet<&String> = s.drivers.iter().flat_map(|d| d.by_type.keys()).collect();
    set.into_iter().cloned().collect()
}

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "–".into(), |v| format!("{:.2}", v))
}

/// Rows of one source: (label cells, values), drivers then the two means.
fn rows(s: &SourceScore, types: &[String]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for d in &s.drivers {
        let mut r = vec![d.driver_id.clone(), d.split.to_uppercase(), d.cluster.to_string()];
        r.extend(types.iter().map(|t| pct(d.by_type.get(t).copied())));
        r.push(format!("{:.2} ({}/{})", d.score, d.aligned, d.rollouts));
        out.push(r);
    }
    let mean = |label: &str, g: &GroupScore| {
        let mut r = vec![format!("mean {label}"), format!("{} drivers", g.drivers), String::new()];
        r.extend(types.iter().map(|t| pct(g.by_type.get(t).copied())));
        r.push(pct(g.score));
        r
    };
    out.push(mean("ID", &s.id));
    out.push(mean("OOD", &s.ood));
    out
}

fn header(types: &[String]) -> Vec<String> {
    let mut h = vec!["Driver".to_string(), "Split".into(), "Cluster".into()];
    h.extend(types.iter().cloned());
    h.push("AS".into());
    h
}

pub fn markdown(r: &AlignReport) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Alignment Score\n");
    let _ = writeln!(
        out,
        "{} clusters over the features {}. Chance level: {:.2} (clusters drawn by size), {:.2} (uniform).\n",
        r.k,
        r.features.join(", "),
        r.chance_by_size,
        r.chance_uniform
    );
    for s in &r.sources {
        let t = types(s);
        let _ = writeln!(out, "## {}\n", s.source);
        let h = header(&t);
        let _ = writeln!(out, "| {} |", h.join(" | "));
        let _ = writeln!(out, "|{}", "---|".repeat(h.len()));
        for row in rows(s, &t) {
            let _ = writeln!(out, "| {} |", row.join(" | "));
        }
        if !s.excluded.is_empty() {
            let _ = writeln!(out, "\n{} roll-outs left out: {}", s.excluded.len(), s.excluded.join("; "));
        }
        out.push('\n');
    }
    out
}

/// The report's body (summary line and one table per source), for embedding in a page.
pub fn html_body(r: &AlignReport) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "<p>{} clusters over the features {}. Chance level: <b>{:.2}</b> (clusters drawn by size), {:.2} (uniform).</p>",
        r.k,
        esc(&r.features.join(", ")),
        r.chance_by_size,
        r.chance_uniform
    );
    for s in &r.sources {
        let t = types(s);
        let _ = writeln!(
            out,
            "<h3>{}</h3>\n<table><tr>{}</tr>",
            esc(&s.source),
            header(&t).iter().map(|h| format!("<th>{}</th>", esc(h))).collect::<String>()
        );
        for row in rows(s, &t) {
            let class = if row[0].starts_with("mean") { " class=\"mean\"" } else { "" };
            let _ = writeln!(out, "<tr{class}>{}</tr>", row.iter().map(|c| format!("<td>{}</td>", esc(c))).collect::<String>());
        }
        out.push_str("</table>\n");
        if !s.excluded.is_empty() {
            let _ = writeln!(out, "<p>{} roll-outs left out: {}</p>", s.excluded.len(), esc(&s.excluded.join("; ")));
        }
    }
    out
}

/// Page style shared with the pipeline report.
pub const CSS: &str = "body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:collapse;margin-bottom:1.5em}td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}td:first-child,th:first-child{text-align:left}tr.mean{font-weight:bold;background:#f4f4f4}svg{max-width:100%;height:auto}";

pub fn html(r: &AlignReport) -> String {
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>Alignment Score</title>\n<style>{CSS}</style></head><body>\n<h1>Alignment Score</h1>\n{}</body></html>\n",
        html_body(r)
    )
}
