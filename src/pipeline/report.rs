//! `pdd report RUN_DIR`: one self-contained HTML page (styles and SVG plots inline) and a
//! Markdown twin, from the outputs of a pipeline run: the dataset summary, the driving
//! statistics and their plots, the split, the user embeddings' retrieval and loss curves,
//! the augmentation, the personalized policy and its closed-loop evaluation, the clusters, the Alignment Score tables and the export. Stages that did not run (or do not exist yet) are said to be missing, never
//! filled in.

use super::PipelineError;
use crate::align::{report as align_report, AlignReport};
use crate::cluster::Clusters;
use crate::convert::Manifest;
use crate::dataset::Splits;
use crate::error::io_at;
use crate::stats::metrics::METRICS;
use crate::stats::plots::esc;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A stage's JSON output, or None when the stage did not run.
fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Option<T> {
    crate::files::read_json(path).ok()
}

/// Rows of driving_metrics.parquet with scenario_type "all": (driver, values).
fn driver_metrics(run_dir: &Path) -> Option<Vec<(String, Vec<Option<f64>>)>> {
    let keys: Vec<&str> = METRICS.iter().map(|m| m.key).collect();
    crate::dataset::stats_tables::driving_metrics(&run_dir.join("stats"), "all", &keys).ok()
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "–".into(), |v| format!("{v:.digits$}"))
}

fn svg(path: &Path) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

/// Writes `report/report.html` and `report/report.md`; returns the HTML's path.
pub fn write(run_dir: &Path) -> Result<PathBuf, PipelineError> {
    write_with_ratings(run_dir, &[])
}

/// [`write`], the evaluation's tables with the Ratings columns of the studies `ratings`
/// (folders scored by `pdd study score`) besides any the evaluation holds.
pub fn write_with_ratings(run_dir: &Path, ratings: &[PathBuf]) -> Result<PathBuf, PipelineError> {
    let mut studies = ratings.iter().map(|s| crate::dataset::ratings::StudyRatings::read(s)).collect::<Result<Vec<_>, _>>()?;
    // The run's own studies (stage `study`, the simulated panel), after the ones given.
    for design in ["alignment", "instruction"] {
        let dir = run_dir.join("study").join(design);
        if dir.join(crate::dataset::ratings::RATINGS_FILE).is_file() {
            studies.push(crate::dataset::ratings::StudyRatings::read(&dir)?);
        }
    }
    crate::files::expect_dir(run_dir, crate::files::RUN_DIR_MARKER, "a pipeline run directory (the `run_dir` of `pdd pipeline run` or `pdd demo`)")?;
    let (mut h, mut md) = (String::new(), String::new());
    let _ = writeln!(
        h,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>pdd run report</title>\n<style>{}</style></head><body>\n<h1>pdd run report</h1>",
        align_report::CSS
    );
    let _ = writeln!(md, "# pdd run report\n");

    dataset(&mut h, &mut md, run_dir);
    driving_statistics(&mut h, &mut md, run_dir);
    split(&mut h, &mut md, run_dir);
    embeddings_and_augmentation(&mut h, &mut md, run_dir);
    policy(&mut h, &mut md, run_dir);
    policy_eval(&mut h, &mut md, run_dir, &studies);
    clusters(&mut h, &mut md, run_dir);
    alignment(&mut h, &mut md, run_dir);
    export(&mut h, &mut md, run_dir);
    h.push_str("</body></html>\n");

    let dir = run_dir.join("report");
    std::fs::create_dir_all(&dir).map_err(io_at(&dir))?;
    let html = dir.join("report.html");
    std::fs::write(&html, h).map_err(io_at(&html))?;
    let mdp = dir.join("report.md");
    std::fs::write(&mdp, md).map_err(io_at(&mdp))?;
    Ok(html)
}

/// The line that says a stage did not run.
fn missing(h: &mut String, md: &mut String, what: &str) {
    let _ = writeln!(h, "<p><i>{} did not run.</i></p>", esc(what));
    let _ = writeln!(md, "_{what} did not run._\n");
}

/// Dataset.
fn dataset(h: &mut String, md: &mut String, run_dir: &Path) {
    let _ = writeln!(h, "<h2>Dataset</h2>");
    let _ = writeln!(md, "## Dataset\n");
    match read_json::<Manifest>(&run_dir.join("dataset/manifest.json")) {
        Some(m) => {
            let c = &m.counts;
            let problems =
                read_json::<serde_json::Value>(&run_dir.join("validate/report.json")).and_then(|v| v["diagnostics"].as_array().map(Vec::len));
            let line = format!(
                "{} drivers, {} routes, {} frames, {} actor rows, {} signal rows; {} diagnostics ({} frames and {} routes rejected); validation: {} problems. Source: {} ({}).",
                c.drivers, c.routes, c.frames, c.actors, c.signals, c.diagnostics, c.rejected_frames, c.rejected_routes,
                problems.map_or("not run".to_string(), |p| p.to_string()), m.source_root, m.source_kind
            );
            let _ = writeln!(h, "<p id=\"dataset\">{}</p>", esc(&line));
            let _ = writeln!(md, "{line}\n");
        }
        None => missing(h, md, "convert"),
    }
}

/// Driving statistics.
fn driving_statistics(h: &mut String, md: &mut String, run_dir: &Path) {
    let _ = writeln!(h, "<h2>Driving statistics</h2>");
    let _ = writeln!(md, "## Driving statistics\n");
    match driver_metrics(run_dir) {
        Some(rows) => {
            let _ = writeln!(
                h,
                "<table id=\"driving-metrics\"><tr><th>Driver</th>{}</tr>",
                METRICS.iter().map(|m| format!("<th>{}</th>", esc(m.label))).collect::<String>()
            );
            let _ = writeln!(
                md,
                "| Driver | {} |\n|---|{}",
                METRICS.iter().map(|m| m.label).collect::<Vec<_>>().join(" | "),
                "---:|".repeat(METRICS.len())
            );
            for (d, vals) in &rows {
                let cells: Vec<String> = vals.iter().zip(&METRICS).map(|(v, m)| fmt(*v, m.decimals)).collect();
                let _ = writeln!(h, "<tr><td>{}</td>{}</tr>", esc(d), cells.iter().map(|c| format!("<td>{c}</td>")).collect::<String>());
                let _ = writeln!(md, "| {d} | {} |", cells.join(" | "));
            }
            h.push_str("</table>\n");
            md.push('\n');
            for name in ["speed_by_driver", "accel_lon_by_driver", "speed_vs_expert_heatmap", "headway_vs_speed"] {
                if let Some(s) = svg(&run_dir.join(format!("stats/plots/{name}.svg"))) {
                    let _ = writeln!(h, "<figure>{s}</figure>");
                    let _ = writeln!(md, "![{name}](../stats/plots/{name}.svg)\n");
                }
            }
        }
        None => missing(h, md, "stats"),
    }
}

/// Split.
fn split(h: &mut String, md: &mut String, run_dir: &Path) {
    let _ = writeln!(h, "<h2>Split</h2>");
    let _ = writeln!(md, "## Split\n");
    match read_json::<Splits>(&run_dir.join("split/splits.json")) {
        Some(s) => {
            let line = format!(
                "{} in-distribution drivers, {} out-of-distribution ({}); {} training routes, {} test routes ({}).",
                s.id_drivers.len(),
                s.ood_drivers.len(),
                s.ood_drivers.join(", "),
                s.train_routes.len(),
                s.test_routes.len(),
                s.test_routes_by_type.iter().map(|(t, r)| format!("{t}: {}", r.join(" "))).collect::<Vec<_>>().join("; ")
            );
            let _ = writeln!(h, "<p>{}</p>", esc(&line));
            let _ = writeln!(md, "{line}\n");
        }
        None => missing(h, md, "split"),
    }
}

/// User embeddings and augmentation.
fn embeddings_and_augmentation(h: &mut String, md: &mut String, run_dir: &Path) {
    let _ = writeln!(h, "<h2>User embeddings</h2>");
    let _ = writeln!(md, "## User embeddings\n");
    match read_json::<Vec<crate::encoders::EpochMetrics>>(&run_dir.join("encoders/metrics.json")) {
        Some(history) if !history.is_empty() => {
            let last = &history[history.len() - 1];
            let line = |what: &str, r: &Option<crate::encoders::Retrieval>| match r {
                Some(r) => format!("{what}: {}.", r.line()),
                None => format!("{what}: no windows."),
            };
            let lines = [
                format!(
                    "{} epochs, final training InfoNCE {:.3}, τ {:.3}, {:.1} steps/s.",
                    history.len(),
                    last.train_info_nce,
                    last.temperature,
                    last.steps_per_s
                ),
                line("Held-out routes of the training drivers", &last.heldout),
                line("Zero-shot retrieval of the out-of-distribution drivers", &last.ood),
            ];
            let _ = writeln!(h, "<ul id=\"encoders\">{}</ul>", lines.iter().map(|l| format!("<li>{}</li>", esc(l))).collect::<String>());
            let _ = writeln!(md, "{}\n\n![loss](../encoders/loss.svg)\n", lines.iter().map(|l| format!("- {l}")).collect::<Vec<_>>().join("\n"));
            if let Some(s) = svg(&run_dir.join("encoders/loss.svg")) {
                let _ = writeln!(h, "<figure>{s}</figure>");
            }
        }
        _ => missing(h, md, "encoders"),
    }
    let _ = writeln!(h, "<h2>Counter-driver augmentation</h2>");
    let _ = writeln!(md, "## Counter-driver augmentation\n");
    match read_json::<serde_json::Value>(&run_dir.join("augment/summary.json")) {
        Some(v) => {
            let pairs: Vec<String> = v["counter_drivers"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .map(|c| format!("{} → {}", c["driver_id"].as_str().unwrap_or("?"), c["counter_driver_id"].as_str().unwrap_or("?")))
                        .collect()
                })
                .unwrap_or_default();
            let line = format!(
                "Ratio {}; {} frames of {} routes augmented; {} guarded scales, {} clipped values. Counter-drivers: {}.",
                v["ratio"].as_str().unwrap_or("?"),
                v["frames"],
                v["routes"],
                v["guarded_scales"],
                v["clipped_values"],
                pairs.join(", ")
            );
            let _ = writeln!(h, "<p id=\"augment\">{}</p>", esc(&line));
            let _ = writeln!(md, "{line}\n");
        }
        None => missing(h, md, "augment"),
    }
}

/// The downstream policy.
fn policy(h: &mut String, md: &mut String, run_dir: &Path) {
    let _ = writeln!(h, "<h2>Personalized policy</h2>");
    let _ = writeln!(md, "## Personalized policy\n");
    match read_json::<serde_json::Value>(&run_dir.join("policy/report.json")) {
        Some(r) => {
            let c = &r["classifier"];
            let line = format!(
                "Instruction → style classifier: held-out accuracy {:.3} (chance {:.3}, {}). {} training frames, {} held-out frames.",
                c["accuracy"].as_f64().unwrap_or(f64::NAN),
                c["chance"].as_f64().unwrap_or(f64::NAN),
                c["protocol"].as_str().unwrap_or(""),
                r["train_frames"],
                r["heldout_frames"]
            );
            let _ = writeln!(h, "<p id=\"policy-classifier\">{}</p>", esc(&line));
            let _ = writeln!(md, "{line}\n");
            let header = [
                "variant",
                "speed RMSE m/s (constant)",
                "steer RMSE (constant)",
                "residual accuracy",
                "distance to driver's action",
                "style reward after BC → end (cons / neutral / aggr)",
                "speed scale at the end (cons / neutral / aggr)",
            ];
            let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
            let styles = |x: &serde_json::Value, k: &str| {
                ["conservative", "neutral", "aggressive"].map(|s| format!("{:.3}", f(&x["style"][s][k]))).join(" / ")
            };
            let rows: Vec<Vec<String>> = r["variants"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .map(|v| {
                            let (b, l) = (&v["after_bc"], &v["last"]);
                            vec![
                                v["variant"].as_str().unwrap_or("?").to_string(),
                                format!("{:.2} ({:.2})", f(&b["speed_rmse_mps"]), f(&b["baseline_speed_rmse_mps"])),
                                format!("{:.3} ({:.3})", f(&b["steer_rmse"]), f(&b["baseline_steer_rmse"])),
                                format!("{:.3} → {:.3}", f(&b["residual_accuracy"]), f(&l["residual_accuracy"])),
                                format!(
                                    "{:.3} → {:.3} (base alone {:.3})",
                                    f(&b["own_action_distance"]),
                                    f(&l["own_action_distance"]),
                                    f(&l["base_action_distance"])
                                ),
                                format!("{} → {}", styles(b, "reward"), styles(l, "reward")),
                                styles(l, "speed_scale"),
                            ]
                        })
                        .collect()
                })
                .unwrap_or_default();
            let _ = writeln!(h, "<table id=\"policy\"><tr>{}</tr>", header.iter().map(|c| format!("<th>{}</th>", esc(c))).collect::<String>());
            for row in &rows {
                let _ = writeln!(h, "<tr>{}</tr>", row.iter().map(|c| format!("<td>{}</td>", esc(c))).collect::<String>());
            }
            let _ = writeln!(h, "</table>");
            let _ = writeln!(md, "| {} |\n|{}|", header.join(" | "), vec!["---"; header.len()].join("|"));
            for row in &rows {
                let _ = writeln!(md, "| {} |", row.join(" | "));
            }
            let _ = writeln!(md, "\n![dmw curves](../policy/dmw/curves.svg)\n");
            if let Some(s) = svg(&run_dir.join("policy/dmw/curves.svg")) {
                let _ = writeln!(h, "<figure>{s}</figure>");
            }
        }
        None => missing(h, md, "policy-train"),
    }
}

/// Policy evaluation.
fn policy_eval(h: &mut String, md: &mut String, run_dir: &Path, studies: &[crate::dataset::ratings::StudyRatings]) {
    let _ = writeln!(h, "<h2>Policy evaluation</h2>");
    let _ = writeln!(md, "## Policy evaluation\n");
    match read_json::<crate::policy::eval::EvalReport>(&run_dir.join("policy-eval/eval.json")) {
        Some(mut r) => {
            r.ratings.extend(studies.iter().cloned());
            let names = ["speed_profiles", "alignment_by_driver"];
            let plots: Vec<String> = names
                .iter()
                .filter_map(|n| svg(&run_dir.join(format!("policy-eval/plots/{n}.svg"))))
                .map(|s| format!("<figure>{s}</figure>"))
                .collect();
            let _ = writeln!(h, "<div id=\"policy-eval\">{}</div>", crate::policy::eval::report::html_body(&r, &plots));
            let body = crate::policy::eval::report::markdown(&r);
            md.push_str(body.trim_start_matches("# Policy evaluation\n").trim_start().replace("\n## ", "\n### ").as_str());
            for n in names.iter().filter(|n| run_dir.join(format!("policy-eval/plots/{n}.svg")).is_file()) {
                let _ = writeln!(md, "![{n}](../policy-eval/plots/{n}.svg)\n");
            }
        }
        None => missing(h, md, "policy-eval"),
    }
}

/// Clusters.
fn clusters(h: &mut String, md: &mut String, run_dir: &Path) {
    let _ = writeln!(h, "<h2>Driver clusters</h2>");
    let _ = writeln!(md, "## Driver clusters\n");
    match read_json::<Clusters>(&run_dir.join("clusters/clusters.json")) {
        Some(c) => {
            let line = format!(
                "k = {} ({}{}), cluster sizes {:?}, features: {}.",
                c.k,
                c.k_selection.method,
                c.silhouette.map(|s| format!(", silhouette {s:.3}")).unwrap_or_default(),
                c.cluster_sizes,
                c.features.join(", ")
            );
            let _ = writeln!(h, "<p id=\"clusters\">{}</p>", esc(&line));
            let notes = c.fit_notes();
            if !notes.is_empty() {
                let _ = writeln!(h, "<ul>{}</ul>", notes.iter().map(|n| format!("<li>{}</li>", esc(n))).collect::<String>());
            }
            let _ = writeln!(md, "{line}\n");
            for n in &notes {
                let _ = writeln!(md, "- {n}");
            }
            let _ = writeln!(md, "\n![clusters](../clusters/pca.svg)\n");
            if let Some(s) = svg(&run_dir.join("clusters/pca.svg")) {
                let _ = writeln!(h, "<figure>{s}</figure>");
            }
        }
        None => missing(h, md, "cluster"),
    }
}

/// Alignment Score.
fn alignment(h: &mut String, md: &mut String, run_dir: &Path) {
    let _ = writeln!(h, "<h2>Alignment Score</h2>");
    let _ = writeln!(md, "## Alignment Score\n");
    match read_json::<AlignReport>(&run_dir.join("align/align_score.json")) {
        Some(a) => {
            h.push_str(&align_report::html_body(&a));
            let body = align_report::markdown(&a);
            md.push_str(body.trim_start_matches("# Alignment Score\n").trim_start());
            md.push('\n');
        }
        None => missing(h, md, "align-score"),
    }
}

/// Export.
fn export(h: &mut String, md: &mut String, run_dir: &Path) {
    let _ = writeln!(h, "<h2>Training shards</h2>");
    let _ = writeln!(md, "## Training shards\n");
    match read_json::<serde_json::Value>(&run_dir.join("export/index.json")) {
        Some(i) => {
            let line = format!(
                "{} shards ({}), samples: {}.",
                i["shards"].as_array().map_or(0, Vec::len),
                i["shard_format"].as_str().unwrap_or(""),
                i["samples"]
            );
            let _ = writeln!(h, "<p>{}</p>", esc(&line));
            let _ = writeln!(md, "{line}\n");
        }
        None => missing(h, md, "export"),
    }
}
