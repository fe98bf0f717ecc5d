//! The Alignment Score report as Markdown and as a self-contained HTML page, laid out like
//! the paper's tables: one row per driver, a column per scenario type, then the means over
//! in- and out-of-distribution drivers, for the human logs and each set of roll-outs.

use super::references::AlignAtK;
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

const SUMMARY_HEADER: [&str; 8] =
    ["Source", "AS ID", "AS OOD", "balanced ID", "balanced OOD", "AS ID, no collisions", "AS OOD, no collisions", "collided"];

/// The summary of one k: a title, its table's rows and the references' notes.
fn summary(a: &AlignAtK) -> (String, Vec<Vec<String>>, String) {
    let title =
        format!("k = {} ({}): chance {:.2} by size, {:.2} uniform (a constant's balanced AS)", a.k, a.k_method, a.chance_by_size, a.chance_uniform);
    let rows = a
        .rows
        .iter()
        .map(|r| {
            vec![
                r.source.clone(),
                pct(r.id),
                pct(r.ood),
                pct(r.balanced_id),
                pct(r.balanced_ood),
                pct(r.id_without_collisions),
                pct(r.ood_without_collisions),
                format!("{}/{}", r.collided, r.rollouts),
            ]
        })
        .collect();
    let refs = &a.references;
    let mut notes = String::new();
    if let Some(d) = &refs.constant_driver {
        let _ = write!(notes, "Best constant: every driver's roll-outs replaced by {d}'s logged drives. ");
    }
    match (refs.profile_accuracy, refs.majority_share) {
        (Some(acc), Some(maj)) => {
            let _ = write!(
                notes,
                "Profile bound: the cluster predicted from the questionnaire ({} answer columns) leave-one-driver-out is right for {:.2} of the drivers (the largest cluster holds {:.2}); each driver is given the drives of its predicted cluster's most central driver.",
                refs.answer_columns, acc, maj
            );
        }
        _ => notes.push_str("No profile bound: the dataset has no questionnaire answers to predict from."),
    }
    (title, rows, notes)
}

/// The summaries at every k as Markdown (also the policy evaluation's).
pub fn summaries_markdown(at_k: &[AlignAtK]) -> String {
    let mut out = String::new();
    for a in at_k {
        let (title, rows, notes) = summary(a);
        let _ = writeln!(
            out,
            "### {title}
"
        );
        let _ = writeln!(out, "| {} |", SUMMARY_HEADER.join(" | "));
        let _ = writeln!(out, "|{}", "---|".repeat(SUMMARY_HEADER.len()));
        for row in rows {
            let _ = writeln!(out, "| {} |", row.join(" | "));
        }
        let _ = writeln!(out, "\n{notes}\n");
    }
    out
}

/// The summaries at every k as HTML (also the policy evaluation's).
pub fn summaries_html(at_k: &[AlignAtK]) -> String {
    let mut out = String::new();
    for a in at_k {
        let (title, rows, notes) = summary(a);
        let _ = writeln!(
            out,
            "<h3>{}</h3>\n<table><tr>{}</tr>",
            esc(&title),
            SUMMARY_HEADER.iter().map(|h| format!("<th>{}</th>", esc(h))).collect::<String>()
        );
        for row in rows {
            let _ = writeln!(out, "<tr>{}</tr>", row.iter().map(|c| format!("<td>{}</td>", esc(c))).collect::<String>());
        }
        let _ = writeln!(out, "</table>\n<p>{}</p>", esc(&notes));
    }
    out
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
    let _ = writeln!(out, "## Summary\n\n{}", summaries_markdown(&r.at_k));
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
    out.push_str(&summaries_html(&r.at_k));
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
