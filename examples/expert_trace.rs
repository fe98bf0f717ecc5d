//! The expert at the wheel of one route of synth's scenes, frame by frame: its speed, its
//! target speed, pedals, the front vehicle's distance, the lane, and the vehicles the logger
//! sees (id: ego-frame x, y in m, speed m/s). No dataset needed.
//!
//! cargo run --release --example expert_trace -- [ROUTE] [SEED]   (defaults: R07, 7)
use pdd::sim::models::ExpertDriver;
use pdd::sim::{run_episode, Scene, SimParams};
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let route = a.first().cloned().unwrap_or("R07".into());
    let seed: u64 = a.get(1).and_then(|x| x.parse().ok()).unwrap_or(7);
    let settings = pdd::synth::SynthConfig { seed, drivers: 1, ..Default::default() };
    let src = pdd::sim::synthetic::SyntheticSource { truth_path: "synth_truth.json".into(), settings, drivers: vec![] };
    let r = src.route(&route).unwrap();
    let e = run_episode(Scene::synthetic(&r, None, None), "x", &mut ExpertDriver, &SimParams::default(), &Default::default());
    for f in e.frames.unwrap() {
        let (ex, ey, yaw) = (f.location[0], f.location[1], f.rotation[2].to_radians());
        let near: Vec<String> = f
            .other_vehicles
            .iter()
            .map(|a| {
                let (dx, dy) = (a.transform.location.x - ex, a.transform.location.y - ey);
                let (lx, ly) = (dx * yaw.cos() + dy * yaw.sin(), -dx * yaw.sin() + dy * yaw.cos());
                format!("{}:({:.0},{:.1},{:.1})", a.id, lx, ly, a.speed_kmh)
            })
            .collect();
        println!(
            "{:>4} v {:>6.2} tgt {:>6.2} thr {:.2} brk {:.2} front {:>6.1} lane {} {}",
            f.frame,
            f.speed,
            f.expert.target_speed,
            f.control.throttle,
            f.control.brake,
            f.distance_to_front_vehicle,
            f.lane_info.lane_id,
            near.join(" ")
        );
    }
}
