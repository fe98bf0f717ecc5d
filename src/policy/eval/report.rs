//! The evaluation written out: `eval.json` (everything), `episodes.jsonl`, `eval.md` and a
//! self-contained `eval.html` with the three tables, and the plots: speed profiles of one
//! route under each style (the paper's Fig. 5 kind) and the Alignment Score per driver.

use super::episodes::EpisodeSummary;
use super::tables::{method_name, Summary};
use super::{EvalError, EvalReport};
use crate::error::io_at;
use crate::stats::metrics::{in_order, TABLE1_ORDER, TABLE2_ORDER};
use crate::stats::plots::{esc, header, line_panel};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// A table as header and rows (`true`: a row of means, shown in bold).
pub struct Grid {
    pub title: String,
    pub note: String,
    pub header: Vec<String>,
    pub rows: Vec<(bool, Vec<String>)>,
}

impl Grid {
    pub fn markdown(&self, out: &mut String) {
        let _ = writeln!(out, "## {}\n", self.title);
        if !self.note.is_empty() {
            let _ = writeln!(out, "{}\n", self.note);
        }
        let _ = writeln!(out, "| {} |", self.header.join(" | "));
        let _ = writeln!(out, "|{}", "---|".repeat(self.header.len()));
        for (mean, r) in &self.rows {
            let cells: Vec<String> =
                if *mean { r.iter().map(|c| if c.is_empty() { c.clone() } else { format!("**{c}**") }).collect() } else { r.clone() };
            let _ = writeln!(out, "| {} |", cells.join(" | "));
        }
        out.push('\n');
    }

    pub fn html(&self, out: &mut String) {
        let _ = writeln!(out, "<h3>{}</h3>", esc(&self.title));
        if !self.note.is_empty() {
            let _ = writeln!(out, "<p>{}</p>", esc(&self.note));
        }
        let _ = writeln!(out, "<table><tr>{}</tr>", self.header.iter().map(|h| format!("<th>{}</th>", esc(h))).collect::<String>());
        for (mean, r) in &self.rows {
            let class = if *mean { " class=\"mean\"" } else { "" };
            let _ = writeln!(out, "<tr{class}>{}</tr>", r.iter().map(|c| format!("<td>{}</td>", esc(c))).collect::<String>());
        }
        out.push_str("</table>\n");
    }
}

fn f(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "–".into(), |v| format!("{v:.digits$}"))
}

/// The Ratings cell of a row: the mean of the studies' ratings and their count.
fn rating_cell(r: &EvalReport, source: &str, driver: Option<&str>) -> String {
    crate::dataset::ratings::rating_of(&r.ratings, source, driver).map_or_else(|| "–".into(), |(g, _)| format!("{:.1} (n {})", g.mean, g.n))
}

/// The Ratings column's header, and the sentence the tables' notes add about it.
fn ratings_header(r: &EvalReport) -> (String, String) {
    let simulated = r.ratings.iter().any(|s| s.ratings.simulated > 0);
    let studies: Vec<&str> = r.ratings.iter().map(|s| s.study.as_str()).collect();
    let header = if simulated { "Ratings (SIMULATED)" } else { "Ratings" };
    let who = if simulated { "SIMULATED by `pdd study simulate` (a panel that judges by the driving metrics), not people's" } else { "evaluators'" };
    (header.into(), format!(" Ratings: {who} 0–10 ratings from {} (`pdd study score`): drives like the driver (no instruction), follows the instruction (a style), mean and count.", studies.join(", ")))
}

fn summary_cells(s: &Summary) -> Vec<String> {
    let mut c = vec![s.episodes.to_string(), f(s.driving_score, 1), f(s.success_rate_pct, 1)];
    c.extend(in_order(&TABLE2_ORDER).iter().map(|m| f(s.metrics.get(m.key).copied().flatten(), 2)));
    c.push(f(s.aligned_share, 2));
    c
}

/// Table 2: per method and style.
pub fn table2(r: &EvalReport) -> Grid {
    let mut header = vec!["Method".to_string(), "Style".into(), "Episodes".into(), "DS".into(), "SR (%)".into()];
    header.extend(in_order(&TABLE2_ORDER).iter().map(|m| m.short_label.to_string()));
    header.push("In own cluster".into());
    let (rating_header, rating_note) = ratings_header(r);
    let rated = !r.ratings.is_empty();
    if rated {
        header.push(rating_header);
    }
    let rows = r
        .tables
        .table2
        .iter()
        .map(|t| {
            let mut c = vec![t.method.clone(), t.style.clone()];
            c.extend(summary_cells(&t.summary));
            if rated {
                c.push(rating_cell(r, &t.source, None));
            }
            (false, c)
        })
        .collect();
    let mut note = "Means over every conditioning driver and test route. DS: Bench2Drive Driving Score (0–100); SR: routes completed without infraction. Efficiency, Comfort, Speed, Acceleration (mean |a_lon|), LC (lane changes per route), Headway (mean distance to the front vehicle) and TT (travel time, over the completed routes only) are pdd stats' route statistics of the converted roll-outs.".to_string();
    if rated {
        note.push_str(&rating_note);
    }
    Grid { title: "Table 2 — closed-loop driving per method and instruction style".into(), note, header, rows }
}

/// Table 1: per conditioning driver and scenario type, no instruction -> each style.
pub fn table1(r: &EvalReport) -> Grid {
    let styles = ["none", "conservative", "neutral", "aggressive"];
    let mut header = vec!["Driver".to_string(), "Split".into(), "Scenario type".into(), "DS".into()];
    header.extend(in_order(&TABLE1_ORDER).iter().map(|m| m.short_label.to_string()));
    header.push("AS".into());
    let (rating_header, rating_note) = ratings_header(r);
    let rated = !r.ratings.is_empty();
    if rated {
        header.push(rating_header);
    }
    let arrow = |by: &BTreeMap<String, Summary>, get: &dyn Fn(&Summary) -> Option<f64>, digits: usize| {
        let vals: Vec<String> = styles.iter().filter_map(|s| by.get(*s)).map(|s| f(get(s), digits)).collect();
        match vals.split_first() {
            Some((first, rest)) if !rest.is_empty() => format!("{first} → {}", rest.join(" / ")),
            Some((first, _)) => first.clone(),
            None => "–".into(),
        }
    };
    let rows = r
        .tables
        .table1
        .iter()
        .map(|t| {
            let mut c = vec![t.driver_id.clone(), t.split.to_uppercase(), t.scenario_type.clone(), arrow(&t.by_style, &|s| s.driving_score, 1)];
            for k in TABLE1_ORDER {
                c.push(arrow(&t.by_style, &|s| s.metrics.get(k).copied().flatten(), 2));
            }
            c.push(arrow(&t.by_style, &|s| s.aligned_share, 2));
            if rated {
                c.push(r.tables.table1_variant.as_deref().map_or_else(|| "–".into(), |v| rating_cell(r, v, Some(&t.driver_id))));
            }
            (false, c)
        })
        .collect();
    let mut note = "Means over the driver's test routes of the type. AS: the share of those roll-outs whose behaviour features land in the driver's own cluster.".to_string();
    if rated {
        note.push_str(&rating_note);
        note.push_str(" Here: the driver's ratings without instruction, over every scenario type.");
    }
    Grid {
        title: format!(
            "Table 1 — {} per driver and scenario type: without instruction → conservative / neutral / aggressive",
            r.tables.table1_variant.as_deref().map_or("the policy".into(), method_name)
        ),
        note,
        header,
        rows,
    }
}

/// Table 3: AS per driver, ID then OOD, with the means and the chance level.
pub fn table3(r: &EvalReport) -> Option<Grid> {
    let t = r.tables.table3.as_ref()?;
    let mut header = vec!["Driver".to_string(), "Split".into()];
    header.extend(t.columns.iter().map(|c| method_name(c)));
    let mut rows: Vec<(bool, Vec<String>)> = Vec::new();
    for split in ["id", "ood"] {
        for row in t.rows.iter().filter(|x| x.split == split) {
            let mut c = vec![row.driver_id.clone(), split.to_uppercase()];
            c.extend(t.columns.iter().map(|col| f(row.scores.get(col).copied().flatten(), 2)));
            rows.push((false, c));
        }
        let means = if split == "id" { &t.id_mean } else { &t.ood_mean };
        let mut c = vec![format!("mean {}", split.to_uppercase()), String::new()];
        c.extend(t.columns.iter().map(|col| f(means.get(col).copied().flatten(), 2)));
        rows.push((true, c));
    }
    let (rating_header, rating_note) = ratings_header(r);
    if !r.ratings.is_empty() {
        let mut c = vec![rating_header, String::new()];
        c.extend(t.columns.iter().map(|col| rating_cell(r, col, None)));
        rows.push((true, c));
    }
    Some(Grid {
        title: "Table 3 — Alignment Score per driver (no instruction)".into(),
        note: format!(
            "AS(m): the share of driver m's test-route roll-outs whose behaviour features land in m's cluster. Means weigh drivers equally. The human replay (the logged controls driven again in the simulator, which reacts otherwise than the logged world: not align-score's human logs) and, in the synthetic world, each driver's own style model are the ceiling the features allow; chance level (clusters drawn by size): {}.",
            f(r.chance, 2)
        ) + if r.ratings.is_empty() { "" } else { &rating_note },
        header,
        rows,
    })
}

fn speed_plot(profiles: &BTreeMap<String, Vec<f64>>, title: &str) -> String {
    let mut s = header(&format!("Speed profiles (m/s), {title}"), 420.0, 390.0);
    let order = [
        (super::HUMAN, "human (logged controls)"),
        (super::EXPERT, "expert"),
        (super::OWN_MODEL, "driver's own model"),
        ("none", "no instruction"),
        ("conservative", "conservative"),
        ("neutral", "neutral"),
        ("aggressive", "aggressive"),
    ];
    let series: Vec<(&str, Vec<Option<f64>>)> =
        order.iter().filter_map(|(k, label)| profiles.get(*k).map(|v| (*label, v.iter().map(|x| Some(*x)).collect()))).collect();
    line_panel(&mut s, 60.0, "speed by instruction style", "frame at 5 Hz", &series, &[]);
    s.push_str("</svg>\n");
    s
}

/// AS per driver as dots, one column per driver (ID, then OOD after the dashed line), one
/// color per source, the chance level as a dashed line.
fn alignment_plot(r: &EvalReport) -> Option<String> {
    let t = r.tables.table3.as_ref()?;
    let mut rows: Vec<_> = t.rows.iter().collect();
    rows.sort_by_key(|x| (x.split != "id", x.driver_id.clone()));
    let (x0, top, ph) = (60.0, 50.0, 250.0);
    let col_w = 22.0;
    let w = x0 + col_w * rows.len() as f64 + 30.0;
    let mut s = header("Alignment Score per driver (ID, then OOD; no instruction)", w.max(480.0), 420.0 + 14.0 * t.columns.len() as f64);
    let py = |v: f64| top + ph - ph * v.clamp(0.0, 1.0);
    let _ = writeln!(s, "<rect x=\"{x0}\" y=\"{top}\" width=\"{}\" height=\"{ph}\" fill=\"none\" stroke=\"#999\"/>", col_w * rows.len() as f64);
    for k in 0..=4 {
        let v = k as f64 / 4.0;
        let _ = writeln!(s, "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{v:.2}</text>", x0 - 4.0, py(v) + 4.0);
    }
    let n = t.columns.len();
    for (ci, c) in t.columns.iter().enumerate() {
        let color = crate::stats::plots::color(ci, n + 1);
        for (i, row) in rows.iter().enumerate() {
            if let Some(v) = row.scores.get(c).copied().flatten() {
                let cx = x0 + col_w * (i as f64 + 0.2 + 0.6 * ci as f64 / n.max(1) as f64);
                let _ = writeln!(s, "<circle cx=\"{cx:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{color}\"/>", py(v));
            }
        }
        let _ =
            writeln!(s, "<text x=\"{}\" y=\"{}\" fill=\"{color}\">● {}</text>", x0 + 6.0, top + ph + 50.0 + 14.0 * ci as f64, esc(&method_name(c)));
    }
    for (i, row) in rows.iter().enumerate() {
        let cx = x0 + col_w * (i as f64 + 0.5);
        let _ = writeln!(
            s,
            "<text x=\"{cx:.1}\" y=\"{}\" text-anchor=\"end\" transform=\"rotate(-60 {cx:.1} {})\" font-size=\"9\">{}</text>",
            top + ph + 12.0,
            top + ph + 12.0,
            esc(&row.driver_id)
        );
        if i > 0 && row.split != rows[i - 1].split {
            let x = x0 + col_w * i as f64;
            let _ = writeln!(s, "<line x1=\"{x:.1}\" x2=\"{x:.1}\" y1=\"{top}\" y2=\"{}\" stroke=\"#555\" stroke-dasharray=\"4 3\"/>", top + ph);
        }
    }
    if let Some(c) = r.chance {
        let _ = writeln!(s, "<line x1=\"{x0}\" x2=\"{}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#777\" stroke-dasharray=\"4 3\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\" fill=\"#777\">chance {c:.2}</text>", x0 + col_w * rows.len() as f64, py(c), py(c), x0 + col_w * rows.len() as f64 - 4.0, py(c) - 3.0);
    }
    s.push_str("</svg>\n");
    Some(s)
}

/// The Markdown report (also the HTML body's content).
pub fn markdown(r: &EvalReport) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Policy evaluation\n\n{}\n", intro(r));
    for g in grids(r) {
        g.markdown(&mut out);
    }
    if !r.tables.alignment.is_empty() {
        let _ = writeln!(out, "## Alignment Score beside its references\n\n{SUMMARY_NOTE}\n");
        out.push_str(&crate::align::report::summaries_markdown(&r.tables.alignment));
    }
    out
}

const SUMMARY_NOTE: &str = "The paper's AS (drivers weighed equally), the cluster-balanced AS (the mean over clusters of their drivers' AS: a policy that drives the same for everyone scores 1/k on it), both again without the roll-outs that ended in a collision, and the references made from the logged test routes: the best constant (one driver's drives given as everyone's) and the profile bound (the drives of the most central driver of the cluster the questionnaire predicts, leave-one-driver-out).";

fn intro(r: &EvalReport) -> String {
    format!(
        "Policy `{}` on `{}`: {} conditioning drivers ({} out of distribution) × {} test routes, {}, instructions of directness {}; {:.0} simulated seconds in all.{}",
        r.policy,
        r.dataset,
        r.drivers.len(),
        r.ood_drivers.len(),
        r.test_routes.len(),
        match (r.world, r.reactive) {
            (crate::sim::WorldKind::Synthetic, _) => "in the synthetic world (each route's scene simulated again around the ego, the expert planning at the ego's state)",
            (_, true) => "each on the driver's own log, reactive (IDM) log replay",
            (_, false) => "each on the driver's own log, non-reactive log replay",
        },
        r.directness,
        r.sim_time_s,
        if r.missing.is_empty() { String::new() } else { format!(" Missing from the dataset: {}.", r.missing.join(", ")) }
    )
}

fn grids(r: &EvalReport) -> Vec<Grid> {
    let mut g = vec![table2(r), table1(r)];
    g.extend(table3(r));
    g
}

/// The HTML body (intro, tables and plots), for the pipeline report.
pub fn html_body(r: &EvalReport, plots: &[String]) -> String {
    let mut out = format!("<p>{}</p>\n", esc(&intro(r)));
    for g in grids(r) {
        g.html(&mut out);
    }
    if !r.tables.alignment.is_empty() {
        let _ = writeln!(out, "<h3>Alignment Score beside its references</h3>\n<p>{}</p>", esc(SUMMARY_NOTE));
        out.push_str(&crate::align::report::summaries_html(&r.tables.alignment));
    }
    for p in plots {
        out.push_str(p);
    }
    out
}

/// Writes every file into `dir` and records them in `r.files`; eval.json last.
pub fn write(
    dir: &Path,
    r: &mut EvalReport,
    episodes: &[EpisodeSummary],
    profiles: &BTreeMap<String, Vec<f64>>,
    profile_title: Option<&str>,
) -> Result<(), EvalError> {
    let put = |name: &str, bytes: &[u8]| -> Result<(), EvalError> {
        let path = dir.join(name);
        std::fs::write(&path, bytes).map_err(io_at(&path))?;
        Ok(())
    };
    std::fs::create_dir_all(dir.join("plots")).map_err(io_at(dir))?;
    let mut files = Vec::new();
    let mut lines = String::new();
    for e in episodes {
        lines.push_str(&serde_json::to_string(e).expect("episode summaries serialize"));
        lines.push('\n');
    }
    put("episodes.jsonl", lines.as_bytes())?;
    files.push("episodes.jsonl".to_string());
    let mut plots = Vec::new();
    if let Some(t) = profile_title.filter(|_| !profiles.is_empty()) {
        let svg = speed_plot(profiles, t);
        put("plots/speed_profiles.svg", svg.as_bytes())?;
        files.push("plots/speed_profiles.svg".into());
        plots.push(svg);
    }
    if let Some(svg) = alignment_plot(r) {
        put("plots/alignment_by_driver.svg", svg.as_bytes())?;
        files.push("plots/alignment_by_driver.svg".into());
        plots.push(svg);
    }
    put("timing.json", &serde_json::to_vec_pretty(&r.timing).expect("timing serializes"))?;
    files.push("timing.json".into());
    files.extend(["eval.md".to_string(), "eval.html".into(), "eval.json".into()]);
    r.files = files;
    put("eval.md", markdown(r).as_bytes())?;
    let page = format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>Policy evaluation</title>\n<style>{}</style></head><body>\n<h1>Policy evaluation</h1>\n{}</body></html>\n",
        crate::align::report::CSS,
        html_body(r, &plots)
    );
    put("eval.html", page.as_bytes())?;
    put("eval.json", &serde_json::to_vec_pretty(r).expect("the report serializes"))?;
    Ok(())
}
