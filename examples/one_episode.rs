//! Runs one synthetic (driver, route) episode in memory and prints, once per second, what
//! the human driver model and the expert did. Useful to see how a latent style shows up.
//!
//! `cargo run --release --example one_episode -- [DRIVER_INDEX] [ROUTE_ID] [SEED]`
//! (defaults: 0 R12 7).

use pdd::scenarios::ROUTES;
use pdd::synth::{self, episode, scene};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let driver: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(0);
    let route_id = args.get(2).map(String::as_str).unwrap_or("R12");
    let seed: u64 = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(7);
    let Some(ri) = ROUTES.iter().position(|r| r.route_id == route_id) else {
        eprintln!("unknown route {route_id}; use R01..R20");
        std::process::exit(2);
    };
    let route = &ROUTES[ri];
    let (style, _) = synth::driver(seed, driver);
    println!(
        "driver {driver}: aggressiveness {:.2}, speed factor {:.2}, time headway {:.2} s",
        style.aggressiveness, style.speed_factor, style.time_headway_s
    );
    println!("route {} ({}, {})", route.route_id, route.scenario, route.scenario_type);
    let world = scene::build(route, ri, seed, 1.0);
    let rng = episode::driver_rng(seed, driver, ri);
    let camera = episode::CameraSpec { width: 32, height: 16, fov_deg: 110.0 };
    println!("{:>6} {:>7} {:>7} {:>6} {:>6} {:>7} {:>9} {:>8}", "t_s", "speed", "target", "thr", "brk", "steer", "front_m", "lane_chg");
    let frames = episode::run::<()>(&world, route.weather, &style, &synth::expert::ExpertConfig::default(), rng, 5.0, camera, |f, _| {
        if f.frame % 5 == 0 {
            println!(
                "{:>6.1} {:>7.2} {:>7.2} {:>6.2} {:>6.2} {:>7.3} {:>9.1} {:>8}",
                f.timestamp,
                f.speed,
                f.expert.target_speed,
                f.control.throttle,
                f.control.brake,
                f.control.steer,
                f.distance_to_front_vehicle,
                f.lane_change_count
            );
        }
        Ok(())
    })
    .expect("in-memory episode");
    println!("{frames} frames");
}
