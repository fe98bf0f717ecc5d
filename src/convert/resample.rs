//! `pdd convert --resample HZ`: a route logged at a multiple k of HZ (DMW's metric log ticks at
//! 20 Hz; PDD's dataset rate is 5 Hz) keeps the steps whose number is a multiple of k, each
//! renumbered step / k, so that the result is the log the same logger would have written at
//! HZ (and timestamps, step / fps, are unchanged). Every field is sampled at the kept step,
//! none aggregated: the frame fields are instantaneous states (pose, speed, accelerations,
//! controls, targets, the front vehicle) or running counts (`lane_change_count`), and a kept
//! step's actors, signals and image are those logged at that step. Boxes or images saved on
//! steps that are not kept (a release's boxes every 5th tick against 5 Hz's every 4th) are
//! left out; the diagnostic says how many kept frames have actors. A rate that is not a
//! multiple of HZ rejects the route, naming both.

use super::diagnostics::{Action, Diagnostic};
use super::read::RouteData;

/// Resamples `data` (read at `data.meta`'s fps) to `hz`; returns the source rate where it
/// changed anything.
pub fn apply(data: &mut RouteData, hz: f64) -> Option<f64> {
    let fps = data.meta.as_ref()?.fps;
    let run = if data.rel_dir.is_empty() { ".".to_string() } else { data.rel_dir.clone() };
    let ratio = fps / hz;
    let k = ratio.round() as i64;
    if (ratio - k as f64).abs() > 1e-6 || k < 1 {
        let reason = format!("--resample {hz}: the route is logged at {fps} Hz, not a multiple of {hz} Hz");
        data.diagnostics.push(Diagnostic::new(&run, None, Some("fps"), reason, Action::RouteRejected));
        data.frames.clear();
        return None;
    }
    if k == 1 {
        return None;
    }
    let keep = |f: &mut i64| {
        let kept = f.rem_euclid(k) == 0;
        *f = f.div_euclid(k);
        kept
    };
    data.frames.retain_mut(|r| keep(&mut r.frame));
    data.actors.retain_mut(|a| keep(&mut a.frame));
    data.signals.retain_mut(|s| keep(&mut s.frame));
    data.images.retain_mut(|i| keep(&mut i.frame));
    let with_actors: std::collections::BTreeSet<i64> = data.actors.iter().map(|a| a.frame).collect();
    let reason = format!(
        "--resample {hz}: every {k}th step of the {fps} Hz log kept ({} frames, {} of them with actors), renumbered step / {k}",
        data.frames.len(),
        with_actors.len()
    );
    data.diagnostics.push(Diagnostic::new(&run, None, Some("frame"), reason, Action::Info));
    if let Some(m) = data.meta.as_mut() {
        m.fps = hz;
    }
    Some(fps)
}
