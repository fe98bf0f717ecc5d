//! SVG plots of the statistics, written by hand (no plotting dependency, byte-stable):
//! per-driver speed and acceleration distributions (p5–p95 bars with the median), a driver
//! × scenario-type heatmap of speed relative to the expert target, and headway against
//! speed per route, colored by driver.

use super::error::StatsError;
use crate::dataset::columns::{f64_col, str_col};
use polars::prelude::DataFrame;
use std::fmt::Write as _;

const W: f64 = 760.0;
const H: f64 = 420.0;
const M: (f64, f64, f64, f64) = (60.0, 20.0, 30.0, 70.0); // left, right, top, bottom

pub fn header(title: &str, w: f64, h: f64) -> String {
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{}\" y=\"18\" text-anchor=\"middle\" font-size=\"14\">{}</text>\n",
        w / 2.0,
        esc(title)
    )
}

/// One line-chart panel (320 x 250 at x0, 50): one polyline per series over the index
/// 0..n-1 (missing or non-finite points skipped), dashed horizontal reference lines.
pub fn line_panel(s: &mut String, x0: f64, title: &str, x_label: &str, series: &[(&str, Vec<Option<f64>>)], refs: &[(&str, Option<f64>)]) {
    let (pw, ph, top) = (320.0, 250.0, 50.0);
    let len = series.iter().map(|(_, v)| v.len()).max().unwrap_or(0);
    let n = len.max(2) as f64;
    let all: Vec<f64> =
        series.iter().flat_map(|(_, v)| v.iter().flatten().copied()).chain(refs.iter().filter_map(|c| c.1)).filter(|v| v.is_finite()).collect();
    let lo = all.iter().cloned().fold(f64::INFINITY, f64::min).min(0.0);
    let hi = all.iter().cloned().fold(f64::NEG_INFINITY, f64::max).max(lo + 1e-9);
    let px = |i: usize| x0 + pw * i as f64 / (n - 1.0);
    let py = |v: f64| top + ph - ph * (v - lo) / (hi - lo);
    let _ = writeln!(s, "<text x=\"{}\" y=\"40\" text-anchor=\"middle\">{}</text>", x0 + pw / 2.0, esc(title));
    let _ = writeln!(s, "<rect x=\"{x0}\" y=\"{top}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"#999\"/>");
    for k in 0..=4 {
        let v = lo + (hi - lo) * k as f64 / 4.0;
        let _ = writeln!(s, "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{v:.2}</text>", x0 - 4.0, py(v) + 4.0);
    }
    let _ = writeln!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{} (1..{})</text>", x0 + pw / 2.0, top + ph + 20.0, esc(x_label), len);
    for (ci, (name, vals)) in series.iter().enumerate() {
        let pts: Vec<String> =
            vals.iter().enumerate().filter_map(|(i, v)| v.filter(|x| x.is_finite()).map(|v| format!("{:.1},{:.1}", px(i), py(v)))).collect();
        let c = color(ci, series.len() + 1);
        let _ = writeln!(s, "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"2\" points=\"{}\"/>", pts.join(" "));
        let _ = writeln!(s, "<text x=\"{}\" y=\"{}\" fill=\"{c}\">— {}</text>", x0 + 6.0, top + ph + 36.0 + 13.0 * ci as f64, esc(name));
    }
    for (ci, (name, v)) in refs.iter().enumerate() {
        if let Some(v) = v {
            let _ = writeln!(s, "<line x1=\"{x0}\" x2=\"{}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#777\" stroke-dasharray=\"4 3\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\" fill=\"#777\">{}</text>", x0 + pw, py(*v), py(*v), x0 + pw - 4.0, py(*v) - 3.0 - 12.0 * ci as f64, esc(name));
        }
    }
}

pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// `_mps2` -> `m/s²`, for axis labels.
fn unit_label(suffix: &str) -> &'static str {
    match suffix {
        "_mps" => "m/s",
        "_mps2" => "m/s²",
        "_mps3" => "m/s³",
        "_dps" => "deg/s",
        "_m" => "m",
        "_s" => "s",
        _ => "",
    }
}

/// A color per index, spread around the hue circle.
pub fn color(i: usize, n: usize) -> String {
    let h = 360.0 * i as f64 / n.max(1) as f64;
    format!("hsl({h:.0},65%,45%)")
}

fn y_axis(out: &mut String, lo: f64, hi: f64, label: &str) {
    let (l, _, t, b) = M;
    for k in 0..=5 {
        let v = lo + (hi - lo) * k as f64 / 5.0;
        let y = H - b - (H - t - b) * k as f64 / 5.0;
        let _ = writeln!(
            out,
            "<line x1=\"{l}\" x2=\"{}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"#ddd\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{v:.2}</text>",
            W - M.1,
            l - 4.0,
            y + 4.0
        );
    }
    let _ = writeln!(out, "<text transform=\"translate(14,{}) rotate(-90)\" text-anchor=\"middle\">{}</text>", H / 2.0, esc(label));
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// p5–p95 bars with a median tick, one per driver, from `driver_stats`.
pub fn distribution_by_driver(ds: &DataFrame, name: &str, unit: &str, title: &str) -> Result<String, StatsError> {
    let drivers = str_col(ds, "driver_id")?;
    let col = |s: &str| f64_col(ds, &format!("{name}_{s}{unit}"));
    let (p5, p50, p95) = (col("p5")?, col("p50")?, col("p95")?);
    let (lo, hi) = range(p5.iter().chain(&p95).flatten().copied());
    let mut out = header(title, W, H);
    y_axis(&mut out, lo, hi, &format!("{name} ({})", unit_label(unit)));
    let (l, r, t, b) = M;
    let step = (W - l - r) / drivers.len().max(1) as f64;
    let y = |v: f64| H - b - (H - t - b) * (v - lo) / (hi - lo);
    for (i, d) in drivers.iter().enumerate() {
        let x = l + step * (i as f64 + 0.5);
        if let (Some(a), Some(m), Some(z)) = (p5[i], p50[i], p95[i]) {
            let _ = writeln!(out, "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{}\" opacity=\"0.6\"><title>{} p5 {a:.2} p50 {m:.2} p95 {z:.2}</title></rect>", x - step * 0.3, y(z), step * 0.6, (y(a) - y(z)).max(0.5), color(i, drivers.len()), esc(d));
            let _ = writeln!(
                out,
                "<line x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"black\" stroke-width=\"2\"/>",
                x - step * 0.3,
                x + step * 0.3,
                y(m),
                y(m)
            );
        }
        let _ = writeln!(out, "<text transform=\"translate({x:.1},{}) rotate(-60)\" text-anchor=\"end\">{}</text>", H - b + 12.0, esc(d));
    }
    out.push_str("</svg>\n");
    Ok(out)
}

/// Driver × scenario type, colored by speed / expert target (blue below 1, red above).
pub fn expert_ratio_heatmap(ss: &DataFrame) -> Result<String, StatsError> {
    let drivers = str_col(ss, "driver_id")?;
    let types = str_col(ss, "scenario_type")?;
    let ratio = f64_col(ss, "speed_over_expert_ratio")?;
    let mut rows: Vec<&String> = drivers.iter().collect();
    rows.dedup();
    let mut cols: Vec<&String> = types.iter().collect();
    cols.sort();
    cols.dedup();
    let (lo, hi) = range(ratio.iter().flatten().copied());
    let (cw, ch, left, top) = (120.0, 18.0, 60.0, 50.0);
    let (w, h) = (left + cw * cols.len() as f64 + 20.0, top + ch * rows.len() as f64 + 40.0);
    let mut out = header("speed / expert target speed, by driver and scenario type", w, h);
    let _ = writeln!(out, "<text x=\"{left}\" y=\"{:.1}\">light {lo:.2} to dark {hi:.2}; 1.00 = the expert's target speed</text>", h - 10.0);
    for (j, c) in cols.iter().enumerate() {
        let _ = writeln!(out, "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>", left + cw * (j as f64 + 0.5), top - 6.0, esc(c));
    }
    for (i, d) in rows.iter().enumerate() {
        let _ = writeln!(out, "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>", left - 4.0, top + ch * (i as f64 + 0.7), esc(d));
    }
    for k in 0..drivers.len() {
        let (Some(i), Some(j)) = (rows.iter().position(|d| *d == &drivers[k]), cols.iter().position(|c| *c == &types[k])) else { continue };
        let Some(v) = ratio[k] else { continue };
        // Sequential scale over the data's range: light (lowest) to dark blue (highest).
        let t = ((v - lo) / (hi - lo)).clamp(0.0, 1.0);
        let mix = |a: f64, b: f64| a + (b - a) * t;
        let fill = format!("rgb({:.0},{:.0},{:.0})", mix(247.0, 8.0), mix(251.0, 48.0), mix(255.0, 107.0));
        let ink = if t > 0.55 { "white" } else { "black" };
        let (x, y) = (left + cw * j as f64, top + ch * i as f64);
        let _ = writeln!(out, "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{cw}\" height=\"{ch}\" fill=\"{fill}\" stroke=\"white\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"{ink}\">{v:.2}</text>", x + cw / 2.0, y + ch * 0.7);
    }
    out.push_str("</svg>\n");
    Ok(out)
}

/// Mean headway against mean speed, one point per route, colored by driver.
pub fn headway_vs_speed(rs: &DataFrame) -> Result<String, StatsError> {
    let drivers = str_col(rs, "driver_id")?;
    let speed = f64_col(rs, "speed_mean_mps")?;
    let headway = f64_col(rs, "headway_mean_m")?;
    let mut names: Vec<&String> = drivers.iter().collect();
    names.dedup();
    let (xlo, xhi) = range(speed.iter().flatten().copied());
    let (ylo, yhi) = range(headway.iter().flatten().copied());
    let legend_w = 60.0 * names.len().div_ceil(20) as f64 + 20.0;
    let mut out = header("mean headway vs mean speed per route, colored by driver", W + legend_w, H);
    y_axis(&mut out, ylo, yhi, "headway (m)");
    let (l, r, t, b) = M;
    for k in 0..=5 {
        let v = xlo + (xhi - xlo) * k as f64 / 5.0;
        let x = l + (W - l - r) * k as f64 / 5.0;
        let _ = writeln!(out, "<text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{v:.1}</text>", H - b + 14.0);
    }
    let _ = writeln!(out, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">speed (m/s)</text>", W / 2.0, H - b + 32.0);
    for k in 0..drivers.len() {
        let (Some(s), Some(hw)) = (speed[k], headway[k]) else { continue };
        let i = names.iter().position(|d| *d == &drivers[k]).unwrap_or(0);
        let x = l + (W - l - r) * (s - xlo) / (xhi - xlo);
        let y = H - b - (H - t - b) * (hw - ylo) / (yhi - ylo);
        let _ = writeln!(
            out,
            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"3.5\" fill=\"{}\" opacity=\"0.8\"><title>{}</title></circle>",
            color(i, names.len()),
            esc(&drivers[k])
        );
    }
    // Legend: one swatch per driver, in columns along the right edge.
    for (i, d) in names.iter().enumerate() {
        let (x, y) = (W + 10.0 + 60.0 * (i / 20) as f64, t + 14.0 * (i % 20) as f64);
        let _ = writeln!(
            out,
            "<circle cx=\"{:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"{}\"/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
            x + 4.0,
            color(i, names.len()),
            x + 12.0,
            y + 4.0,
            esc(d)
        );
    }
    out.push_str("</svg>\n");
    Ok(out)
}
