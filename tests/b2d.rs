//! Bench2Drive metrics: the leaderboard scores of a real result file (tests/fixtures, see
//! its README) against the values Bench2Drive's tools printed, and Comfort on synthetic
//! trajectories with a known number of uncomfortable chunks in both modes.

use pdd::b2d::comfort::{comfort, ComfortMode, ComfortSignals, CHUNK_FRAMES};
use pdd::b2d::score::score_file;
use std::path::Path;

const FIXTURE: &str = "tests/fixtures/bench2drive/pdm_lite";

#[test]
fn pdm_lite_result_file_gives_bench2drive_numbers() {
    let s = score_file(&Path::new(FIXTURE).join("merged.json"), 220).unwrap();
    assert_eq!((s.records, s.benchmark_routes), (220, 220));
    assert!((s.driving_score - 97.0158).abs() < 5e-5, "DS {}", s.driving_score);
    assert!((s.success_rate - 0.92273).abs() < 5e-6, "SR {}", s.success_rate);
    let eff = s.efficiency_pct.unwrap();
    assert!((eff - 250.0392).abs() < 5e-5, "efficiency {eff}");
    // The file's own summary and Bench2Drive's ability tool agree with us.
    let merged: serde_json::Value = serde_json::from_slice(&std::fs::read(Path::new(FIXTURE).join("merged.json")).unwrap()).unwrap();
    assert!((s.driving_score - merged["driving score"].as_f64().unwrap()).abs() < 1e-9);
    assert!((s.success_rate - merged["success rate"].as_f64().unwrap()).abs() < 1e-12);
    let ability: serde_json::Value = serde_json::from_slice(&std::fs::read(Path::new(FIXTURE).join("merged_ability.json")).unwrap()).unwrap();
    assert!((eff - ability["Driving Efficiency"].as_f64().unwrap()).abs() < 1e-9);
    for a in &s.abilities {
        match a.success_rate {
            Some(r) => assert!((r - ability[&a.ability].as_f64().unwrap()).abs() < 1e-12, "{}: {r}", a.ability),
            None => assert_eq!(a.ability, "Traffic_Signs"),
        }
    }
    assert!(s.unknown_scenarios.is_empty(), "{:?}", s.unknown_scenarios);
}

#[test]
fn missing_routes_count_as_zero_and_bad_files_name_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let full = score_file(&Path::new(FIXTURE).join("merged.json"), 220).unwrap();
    let more = score_file(&Path::new(FIXTURE).join("merged.json"), 440).unwrap();
    assert!((more.driving_score - full.driving_score / 2.0).abs() < 1e-9);
    assert!((more.success_rate - full.success_rate / 2.0).abs() < 1e-12);
    assert!(score_file(&Path::new(FIXTURE).join("merged.json"), 100).is_err());

    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"{"_checkpoint": {"records": [{"route_id": "R", "status": "Completed", "infractions": {}, "scores": {"score_composed": "x", "score_route": 1, "score_penalty": 1}}]}}"#).unwrap();
    let e = score_file(&bad, 220).unwrap_err().to_string();
    assert!(e.contains("bad.json") && e.contains("score_composed"), "{e}");
}

/// A straight 5 Hz episode: five full chunks with known content, then a partial chunk that
/// must be dropped.
struct Episode {
    ax: Vec<f64>,
    ay: Vec<f64>,
    yaw_rate_dps: Vec<f64>,
}

impl Episode {
    fn signals(&self) -> ComfortSignals<'_> {
        // Heading along +x: longitudinal = ax, lateral = ay.
        ComfortSignals {
            ax_mps2: &self.ax,
            ay_mps2: &self.ay,
            accel_lon_mps2: &self.ax,
            accel_lat_mps2: &self.ay,
            yaw_rate_dps: &self.yaw_rate_dps,
            dt_s: 0.2,
        }
    }
}

fn episode() -> Episode {
    let n = 5 * CHUNK_FRAMES + 7;
    let mut e = Episode { ax: vec![0.0; n], ay: vec![0.0; n], yaw_rate_dps: vec![0.0; n] };
    // Chunk 0: cruise. Chunk 1: a -5 m/s² brake (limit -4.05).
    for i in 25..33 {
        e.ax[i] = -5.0;
    }
    // Chunk 2: 5.5 m/s² lateral (limit 4.89).
    for i in 45..52 {
        e.ay[i] = 5.5;
    }
    // Chunk 3: a ramp of 3 m/s³ in real time (0.6 m/s² per 0.2 s frame) from -1.8 to 1.8:
    // under the 4.13 m/s³ limit, but 6 m/s³ when differentiated over 0.1 s as Bench2Drive does.
    for i in 60..80 {
        let k = (i as f64 - 66.0).clamp(0.0, 6.0);
        e.ax[i] = -1.8 + 0.6 * k;
    }
    // Chunk 4: a steady 3 deg/s turn rate = 0.052 rad/s, but "3" against the 0.95 rad/s limit.
    for i in 80..100 {
        e.yaw_rate_dps[i] = 3.0;
    }
    // The partial chunk: violent, and not scored.
    for i in 100..n {
        e.ax[i] = -20.0;
    }
    e
}

#[test]
fn comfort_counts_known_uncomfortable_chunks_in_both_modes() {
    let e = episode();
    let c = comfort(&e.signals(), ComfortMode::Corrected).unwrap();
    assert_eq!((c.chunks, c.comfortable), (5, 3), "{c:?}");
    assert_eq!((c.violations.lon_accel, c.violations.lat_accel, c.violations.yaw_rate, c.violations.yaw_accel), (1, 1, 0, 0), "{c:?}");
    assert!((c.score - 0.6).abs() < 1e-12);

    let b = comfort(&e.signals(), ComfortMode::B2dCompatible).unwrap();
    assert_eq!((b.chunks, b.comfortable), (5, 1), "{b:?}");
    assert_eq!((b.violations.lon_accel, b.violations.lat_accel), (1, 1), "{b:?}");
    // The quirks: the ramp's jerk doubles, and the turn's deg/s rate breaks both yaw limits.
    assert!(b.violations.lon_jerk > c.violations.lon_jerk, "{b:?} vs {c:?}");
    assert_eq!((b.violations.yaw_rate, b.violations.yaw_accel), (1, 1), "{b:?}");
}

#[test]
fn short_episodes_are_one_chunk_and_tiny_ones_unscored() {
    let n = 15;
    let e = Episode { ax: vec![0.5; n], ay: vec![0.0; n], yaw_rate_dps: vec![0.0; n] };
    let c = comfort(&e.signals(), ComfortMode::Corrected).unwrap();
    assert_eq!((c.chunks, c.comfortable, c.score), (1, 1, 1.0));
    let tiny = Episode { ax: vec![0.0; 2], ay: vec![0.0; 2], yaw_rate_dps: vec![0.0; 2] };
    assert!(comfort(&tiny.signals(), ComfortMode::Corrected).is_none());
}

#[test]
fn the_simulators_multipliers_reproduce_the_penalties_of_pdm_lites_records() {
    // Every completed record whose only infractions are outside route lanes and minimum speed: the
    // simulator's multipliers (outside lanes 1 - share, minimum speed none) give the record's
    // score_penalty, from the percentages in its messages (rounded there to 2 decimals).
    use pdd::sim::score::Infraction;
    let merged: serde_json::Value = serde_json::from_slice(&std::fs::read(Path::new(FIXTURE).join("merged.json")).unwrap()).unwrap();
    let pct = |msg: &str| -> f64 {
        let end = msg.find('%').unwrap();
        let start = msg[..end].rfind(|c: char| !(c.is_ascii_digit() || c == '.')).map_or(0, |i| i + 1);
        msg[start..end].parse().unwrap()
    };
    let (mut checked, mut with_lanes) = (0, 0);
    for r in merged["_checkpoint"]["records"].as_array().unwrap() {
        if !matches!(r["status"].as_str(), Some("Completed" | "Perfect")) {
            continue; // a run that failed for the simulator scores 0 whatever it did
        }
        let inf = r["infractions"].as_object().unwrap();
        let listed: Vec<&String> = inf.iter().filter(|(_, v)| !v.as_array().unwrap().is_empty()).map(|(k, _)| k).collect();
        if !listed.iter().all(|k| *k == "outside_route_lanes" || *k == "min_speed_infractions") {
            continue;
        }
        let mut ours: Vec<Infraction> = Vec::new();
        for m in inf["outside_route_lanes"].as_array().unwrap() {
            ours.push(Infraction::outside_lanes(0.0, pct(m.as_str().unwrap())));
            with_lanes += 1;
        }
        for m in inf["min_speed_infractions"].as_array().unwrap() {
            ours.push(Infraction::min_speed(0.0, pct(m.as_str().unwrap()), None));
        }
        let penalty: f64 = ours.iter().map(|i| i.penalty).product();
        let theirs = r["scores"]["score_penalty"].as_f64().unwrap();
        assert!((penalty - theirs).abs() < 6e-5, "{}: {penalty} against {theirs}", r["route_id"]);
        checked += 1;
    }
    assert!(checked > 150 && with_lanes > 0, "{checked} records, {with_lanes} with outside-lanes");
}
