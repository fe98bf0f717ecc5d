//! Questionnaire answers of a synthetic driver. They follow the latent style through a
//! noisy self-perception, so they carry real but imperfect information: some drivers
//! rate themselves wrongly, and some contradict themselves across questions.

use super::style::Style;
use crate::rng::Rng;
use serde_json::{json, Value};
use std::collections::BTreeMap;

const OCCUPATIONS: [&str; 24] = [
    "software engineer",
    "nurse",
    "teacher",
    "graduate student",
    "accountant",
    "electrician",
    "sales manager",
    "delivery driver",
    "architect",
    "retired engineer",
    "pharmacist",
    "chef",
    "police officer",
    "journalist",
    "mechanic",
    "lawyer",
    "undergraduate student",
    "civil servant",
    "photographer",
    "real estate agent",
    "logistics coordinator",
    "physician",
    "barista",
    "taxi driver",
];

const CALM: [&str; 6] = [
    "I leave early so I never have to rush.",
    "I keep a long gap to the car in front and brake early.",
    "I would rather wait for a clear gap than squeeze in.",
    "Smooth driving matters more to me than arriving first.",
    "I stay in my lane and let faster cars pass.",
    "At junctions I wait until I am sure it is safe.",
];

const MIDDLE: [&str; 6] = [
    "I drive with the flow of traffic.",
    "I overtake when the road is clear but I do not push it.",
    "I usually drive near the speed limit.",
    "I adapt to the situation, faster on highways and careful in town.",
    "I brake and accelerate moderately.",
    "I change lanes when it helps, after checking my mirrors.",
];

const BOLD: [&str; 6] = [
    "I like to get where I am going quickly.",
    "I accelerate hard when the light turns green.",
    "Slow drivers in the left lane frustrate me and I overtake them.",
    "I take small gaps when merging rather than waiting.",
    "I often drive a little above the limit when the road is empty.",
    "I follow closely so nobody cuts in.",
];

fn level(x: f64, cuts: &[f64]) -> usize {
    cuts.iter().filter(|&&c| x > c).count()
}

/// Draws the answers to `pdd-profile-v1` for a driver with `style`.
pub fn answers(style: &Style, rng: &mut Rng) -> BTreeMap<String, Value> {
    let a = style.aggressiveness;
    // Self-perception: noisy, and about one driver in eight sees themselves the wrong way round.
    let mut p = a + 0.55 * rng.normal();
    if rng.bool(0.12) {
        p = -0.5 * p;
    }
    let mut out = BTreeMap::new();
    let mut put = |k: &str, v: Value| {
        out.insert(k.to_string(), v);
    };
    let exp = experience(a, rng);
    let (purposes, roads) = purposes_and_roads(a, rng);
    let answers = style_answers(style, p, rng);
    put("age", json!(exp.age));
    let genders = ["female", "male", "female", "male", "non_binary", "prefer_not_to_say"];
    let n_genders = if rng.bool(0.9) { 4 } else { 6 };
    put("gender", json!(*rng.choose(&genders[..n_genders])));
    put("occupation", json!(*rng.choose(&OCCUPATIONS)));
    put("years_driving", json!(exp.years));
    put("hours_per_week", json!(exp.hours));
    put("driving_frequency", json!(exp.frequency));
    put("annual_distance_km", json!(exp.km));
    put("accidents_5y", json!(exp.accidents));
    put("violations_5y", json!(exp.violations));
    put("driving_purposes", json!(purposes));
    if rng.bool(0.1) {
        put(
            "driving_purposes_other",
            json!(*rng.choose(&["hospital shifts at night", "weekend trips to the mountains", "driving my kids to sports"])),
        );
    }
    put("road_types", json!(roads));
    for (k, v) in answers {
        put(k, v);
    }
    out
}

/// The driving-experience answers, drawn in this order.
struct Experience {
    age: i64,
    years: i64,
    hours: i64,
    frequency: &'static str,
    km: &'static str,
    accidents: i64,
    violations: i64,
}

fn experience(a: f64, rng: &mut Rng) -> Experience {
    let age = (22.0 + 14.0 * rng.uniform() + 30.0 * rng.uniform() - 4.0 * a).round().clamp(19.0, 75.0) as i64;
    let years = ((age - 17) as f64 * rng.range(0.45, 1.0)).round().max(1.0) as i64;
    let hours = (2.0 + 10.0 * rng.uniform().powi(2) + 2.0 * a.max(0.0) + rng.range(0.0, 3.0)).round() as i64;
    let frequency = ["rarely", "monthly", "weekly", "several_times_a_week", "daily"][level(hours as f64, &[1.5, 3.0, 5.0, 8.0])];
    let km = ["under_5000", "5000_to_10000", "10000_to_20000", "20000_to_30000", "over_30000"]
        [level(hours as f64 + rng.normal(), &[3.0, 6.0, 10.0, 14.0])];
    let risk = (0.15 + 0.3 * a.max(-0.5)) * (years as f64 / 10.0).min(1.5);
    let accidents = rng.poisson(risk.max(0.02)) as i64;
    let violations = rng.poisson((0.4 + 0.9 * a.max(-0.4)).max(0.05) * 1.2) as i64;
    Experience { age, years, hours, frequency, km, accidents, violations }
}

/// Why and where the driver drives.
fn purposes_and_roads(a: f64, rng: &mut Rng) -> (Vec<&'static str>, Vec<&'static str>) {
    let mut purposes: Vec<&str> = Vec::new();
    for (opt, prob) in [
        ("commuting", 0.7),
        ("leisure", 0.6),
        ("errands", 0.5),
        ("family_transport", 0.25),
        ("business_travel", 0.15),
        ("long_distance_trips", 0.2),
        ("ride_hailing_or_delivery", 0.05),
    ] {
        if rng.bool(prob) {
            purposes.push(opt);
        }
    }
    if purposes.is_empty() {
        purposes.push("commuting");
    }
    let mut roads: Vec<&str> = vec!["urban_streets"];
    for (opt, prob) in [("suburban_roads", 0.5), ("highways", 0.55 + 0.1 * a), ("rural_roads", 0.3), ("mountain_roads", 0.08)] {
        if rng.bool(prob) {
            roads.push(opt);
        }
    }
    (purposes, roads)
}

/// The answers about style and preferences, from the self-perception `p` and the latent
/// style, with the free-text description; drawn before the demographic answers that follow.
fn style_answers(style: &Style, p: f64, rng: &mut Rng) -> Vec<(&'static str, Value)> {
    let words = ["cautious", "calm", "relaxed", "confident", "assertive", "sporty", "aggressive"];
    let word_level = level(p + 0.3 * rng.normal(), &[-1.2, -0.6, -0.1, 0.4, 0.9, 1.5]);
    let self_rated = (4.0 + 1.3 * p).round().clamp(1.0, 7.0) as i64;
    let speed_pref = ["well_below", "slightly_below", "at_the_limit", "slightly_above", "well_above"]
        [level(style.speed_factor + 0.04 * rng.normal(), &[0.82, 0.92, 1.0, 1.1])];
    let follow_pref =
        ["very_short", "short", "moderate", "long", "very_long"][level(style.time_headway_s + 0.3 * rng.normal(), &[0.9, 1.3, 1.9, 2.5])];
    let likert5 = |x: f64| (3.0 + x).round().clamp(1.0, 5.0) as i64;
    let overtaking = likert5(0.9 * p + 0.5 * rng.normal());
    let lane_keeping = likert5(-0.8 * p + 0.6 * rng.normal());
    let lc_comfort = likert5((4.5 - style.gap_acceptance_s) * 0.6 + 0.5 * rng.normal());
    let sim = *rng.choose(&["never", "never", "a_few_times", "regularly"]);
    let pool: &[&str] = match level(p, &[-0.5, 0.5]) {
        0 => &CALM,
        1 => &MIDDLE,
        _ => &BOLD,
    };
    let first = rng.int(0, pool.len() as i64 - 1) as usize;
    let second = (first + 1 + rng.int(0, pool.len() as i64 - 2) as usize) % pool.len();
    let describe = format!("{} {}", pool[first], pool[second]);
    vec![
        ("style_word", json!(words[word_level])),
        ("self_rated_style", json!(self_rated)),
        ("pref_lane_keeping", json!(lane_keeping)),
        ("pref_overtaking", json!(overtaking)),
        ("pref_following_distance", json!(follow_pref)),
        ("pref_speed_vs_limit", json!(speed_pref)),
        ("comfort_lane_change", json!(lc_comfort)),
        ("simulator_experience", json!(sim)),
        ("describe_driving", json!(describe)),
    ]
}
