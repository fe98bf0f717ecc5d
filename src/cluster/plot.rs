//! The 2-D PCA plot of the drivers, colored by cluster, labeled by driver; out-of-
//! distribution drivers drawn hollow.

use crate::stats::plots::{color, esc, header};
use std::fmt::Write as _;

pub struct Point<'a> {
    pub label: &'a str,
    pub xy: [f64; 2],
    pub cluster: usize,
    pub ood: bool,
}

/// The plot, with `caption` lines under it (the features' weights and reliabilities).
pub fn pca_svg(points: &[Point<'_>], k: usize, ratio: [f64; 2], caption: &[String]) -> String {
    let (w, plot_h, m) = (720.0, 480.0, 50.0);
    let h = plot_h + 18.0 * caption.len() as f64;
    let span = |i: usize| {
        let (lo, hi) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.xy[i]), hi.max(p.xy[i])));
        if !lo.is_finite() || hi - lo < 1e-9 {
            (lo.min(0.0) - 1.0, hi.max(0.0) + 1.0)
        } else {
            (lo - 0.08 * (hi - lo), hi + 0.08 * (hi - lo))
        }
    };
    let ((x0, x1), (y0, y1)) = (span(0), span(1));
    let mut out = header(&format!("drivers in PCA space of the standardized features, {k} clusters"), w, h);
    let _ = writeln!(out, "<rect x=\"{m}\" y=\"{m}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#999\"/>", w - 2.0 * m, plot_h - 2.0 * m);
    let _ = writeln!(out, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">PC1 ({:.0}% of variance)</text>", w / 2.0, plot_h - 15.0, 100.0 * ratio[0]);
    let _ = writeln!(
        out,
        "<text transform=\"translate(18,{}) rotate(-90)\" text-anchor=\"middle\">PC2 ({:.0}% of variance)</text>",
        plot_h / 2.0,
        100.0 * ratio[1]
    );
    for p in points {
        let x = m + (w - 2.0 * m) * (p.xy[0] - x0) / (x1 - x0);
        let y = plot_h - m - (plot_h - 2.0 * m) * (p.xy[1] - y0) / (y1 - y0);
        let c = color(p.cluster, k);
        let fill = if p.ood { "white".to_string() } else { c.clone() };
        let _ = writeln!(out, "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"6\" fill=\"{fill}\" stroke=\"{c}\" stroke-width=\"2\"><title>{} cluster {}</title></circle><text x=\"{:.1}\" y=\"{:.1}\">{}</text>", esc(p.label), p.cluster, x + 8.0, y + 4.0, esc(p.label));
    }
    for c in 0..k {
        let _ = writeln!(
            out,
            "<circle cx=\"{}\" cy=\"{}\" r=\"5\" fill=\"{}\"/><text x=\"{}\" y=\"{}\">cluster {c}</text>",
            w - m - 70.0,
            m + 14.0 + 16.0 * c as f64,
            color(c, k),
            w - m - 60.0,
            m + 18.0 + 16.0 * c as f64
        );
    }
    let _ = writeln!(out, "<text x=\"{m}\" y=\"{}\">filled: in-distribution, hollow: out-of-distribution</text>", m - 8.0);
    for (i, line) in caption.iter().enumerate() {
        let _ = writeln!(out, "<text x=\"10\" y=\"{}\" font-size=\"11\">{}</text>", plot_h + 4.0 + 18.0 * i as f64, esc(line));
    }
    out.push_str("</svg>\n");
    out
}
