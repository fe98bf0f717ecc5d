//! One (driver, route) episode of `pdd synth`: the human driver model at the wheel of the
//! route's closed loop ([`ClosedLoop`]), perceiving with its reaction delay, every frame
//! logged as a PDD frame annotation with the rendered camera frame.

use super::closed_loop::ClosedLoop;
use super::driver::Driver;
use super::expert::ExpertConfig;
use super::render;
use super::scene::World;
use super::style::Style;
use crate::raw::FrameAnno;
use crate::rng::Rng;

/// Camera settings of an episode.
#[derive(Debug, Clone, Copy)]
pub struct CameraSpec {
    pub width: u32,
    pub height: u32,
    pub fov_deg: f64,
}

/// The random stream of the human driver model of driver `driver_index` on route
/// `route_index` (its pedal and steering noise), as `pdd synth` seeds it.
pub fn driver_rng(seed: u64, driver_index: usize, route_index: usize) -> Rng {
    let mut rng = Rng::stream(seed, &[Rng::label("episode"), driver_index as u64, route_index as u64]);
    Rng::stream(rng.next_u64(), &[1])
}

/// Runs one episode of the driver with style `human` and noise stream `rng`
/// ([`driver_rng`]), calling `sink` with every frame and its RGB pixels.
#[allow(clippy::too_many_arguments)]
pub fn run<E>(
    world: &World,
    weather: &str,
    human: &Style,
    expert: &ExpertConfig,
    rng: Rng,
    fps: f64,
    camera: CameraSpec,
    mut sink: impl FnMut(&FrameAnno, &[u8]) -> Result<(), E>,
) -> Result<usize, E> {
    let mut world_now = ClosedLoop::new(world, expert, fps);
    let mut driver = Driver::new(human.clone(), world, rng);
    let delay = human.reaction_delay_s;
    let delay_frames = (delay / world_now.dt).round() as usize;
    let (mut pixels, mut shapes) = (Vec::new(), Vec::new());
    while !world_now.done() {
        let t = world_now.t_s();
        let seen = world_now.views_delayed(delay_frames);
        let lights_seen = world_now.lights_at((t - delay).max(0.0));
        let act = driver.decide(world, &world_now.vehicle, world_now.dt, &world_now.ego_view(), &seen, &lights_seen);
        let anno = world_now.annotate(&act.pedals);
        shapes.clear();
        shapes.extend(world_now.shapes());
        let e = world_now.ego_view();
        render::render(world, weather, &e.state, e.s, &mut shapes, camera.width, camera.height, camera.fov_deg, &mut pixels);
        sink(&anno, &pixels)?;
        world_now.advance(act.pedals);
    }
    Ok(world_now.frame())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenarios::ROUTES;
    use crate::synth::{driver, scene, SynthConfig};

    /// Each driver's lane changes over every route of the synthetic PDD of `seed`
    /// (the simulation without its camera), with the driver's latent aggressiveness.
    fn lane_changes(seed: u64, drivers: usize) -> Vec<(f64, i64)> {
        let expert = ExpertConfig::default();
        let camera = CameraSpec { width: 4, height: 2, fov_deg: 110.0 };
        let worlds: Vec<World> = ROUTES.iter().enumerate().map(|(i, r)| scene::build(r, i, seed, 1.0)).collect();
        (0..drivers)
            .map(|d| {
                let (style, _) = driver(seed, d);
                let total = worlds.iter().enumerate().map(|(ri, w)| {
                    let mut last = 0;
                    run(w, "ClearNoon", &style, &expert, driver_rng(seed, d, ri), 5.0, camera, |a: &FrameAnno, _| {
                        last = a.lane_change_count;
                        Ok::<(), ()>(())
                    })
                    .unwrap();
                    last
                });
                (style.aggressiveness, total.sum())
            })
            .collect()
    }

    fn pearson(xy: &[(f64, i64)]) -> f64 {
        let n = xy.len() as f64;
        let (mx, my) = (xy.iter().map(|p| p.0).sum::<f64>() / n, xy.iter().map(|p| p.1 as f64).sum::<f64>() / n);
        let cov: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 as f64 - my)).sum();
        let vx: f64 = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let vy: f64 = xy.iter().map(|p| (p.1 as f64 - my).powi(2)).sum();
        cov / (vx * vy).sqrt()
    }

    #[test]
    fn lane_changes_differ_between_drivers_and_follow_their_aggressiveness() {
        let default = SynthConfig::default();
        for seed in [default.seed, 1, 2, 3] {
            let counts = lane_changes(seed, default.drivers);
            let (lo, hi) = (counts.iter().map(|c| c.1).min().unwrap(), counts.iter().map(|c| c.1).max().unwrap());
            assert!(hi > lo, "seed {seed}: every driver made {lo} lane changes");
            let r = pearson(&counts);
            assert!(r > 0.4, "seed {seed}: lane changes correlate {r:.2} with aggressiveness: {counts:?}");
        }
    }
}
