//! The pipeline's HTML report renders in headless Chromium (Debian's `chromium`), and the
//! rendered page shows the run's key numbers. `.ci/run` installs Chromium and sets
//! PDD_REQUIRE_CHROMIUM=1, so there a missing browser fails the test; elsewhere the test
//! says it was skipped.

use pdd::align::AlignReport;
use pdd::pipeline::{self, Selection};
use std::process::Command;

mod common;
use common::{hidden, tiny_pipeline_config};

const FLAGS: [&str; 8] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
];

fn chromium() -> Option<String> {
    let candidates = [std::env::var("PDD_CHROMIUM").unwrap_or_default(), "/usr/bin/chromium".into(), "/usr/bin/chromium-browser".into()];
    candidates.into_iter().find(|c| !c.is_empty() && std::path::Path::new(c).exists())
}

#[test]
fn the_report_renders_in_headless_chromium_with_its_numbers() {
    let Some(browser) = chromium() else {
        assert!(std::env::var("PDD_REQUIRE_CHROMIUM").is_err(), "PDD_REQUIRE_CHROMIUM is set but no chromium was found");
        eprintln!("skipped: no chromium (install Debian's chromium package to run this test)");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let cfg = tiny_pipeline_config(&run);
    pipeline::run(&cfg, &Selection::default(), &hidden()).unwrap();
    let url = format!("file://{}", run.join("report/report.html").display());

    let dom = Command::new(&browser)
        .args(FLAGS)
        .arg(format!("--user-data-dir={}", tmp.path().join("profile-dom").display()))
        .arg("--dump-dom")
        .arg(&url)
        .output()
        .unwrap();
    assert!(dom.status.success(), "{}", String::from_utf8_lossy(&dom.stderr));
    let text = String::from_utf8_lossy(&dom.stdout);
    let align: AlignReport = serde_json::from_slice(&std::fs::read(run.join("align/align_score.json")).unwrap()).unwrap();
    for needle in ["pdd run report", "4 drivers, 80 routes", "k = 2", "human logs", "mean OOD"] {
        assert!(text.contains(needle), "rendered page lacks {needle:?}");
    }
    assert!(text.contains(&format!("{:.2}", align.sources[0].id.score.unwrap())));
    // The encoders' retrieval against chance and the augmentation summary.
    let history: Vec<pdd::encoders::EpochMetrics> = serde_json::from_slice(&std::fs::read(run.join("encoders/metrics.json")).unwrap()).unwrap();
    let held = history.last().unwrap().heldout.clone().unwrap();
    assert!(text.contains(&format!("top-1 {:.3} (chance {:.3})", held.top1, held.chance_top1)), "retrieval in the rendered page");
    assert!(text.contains("Counter-drivers"));
    assert!(text.contains("Personalized policy") && text.contains("Instruction → style classifier"), "policy section in the rendered page");
    assert!(text.matches("<svg").count() >= 7, "the plots (the loss and policy curves too) are inline");

    let png = tmp.path().join("report.png");
    let shot = Command::new(&browser)
        .args(FLAGS)
        .arg(format!("--user-data-dir={}", tmp.path().join("profile-shot").display()))
        .arg("--window-size=1200,2000")
        .arg(format!("--screenshot={}", png.display()))
        .arg(&url)
        .output()
        .unwrap();
    assert!(shot.status.success(), "{}", String::from_utf8_lossy(&shot.stderr));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    // A blank page compresses to a few kB; the tables and plots do not.
    assert!(bytes.len() > 30_000, "screenshot only {} bytes", bytes.len());
}
