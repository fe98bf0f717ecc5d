//! `pdd inspect`: what a folder of recordings holds, without converting it.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// A folder of recordings: a raw PDD root, the PDD release (`driver_XX/data/<Scenario>/`)
    /// or CARLA roll-outs (`metric/metric_info.json`).
    dir: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

pub fn inspect_cmd(a: InspectArgs) -> Result<i32> {
    let r = pdd::convert::inspect::run(&a.dir)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(0);
    }
    let join = |m: &std::collections::BTreeMap<String, usize>| m.iter().map(|(k, n)| format!("{k} ({n})")).collect::<Vec<_>>().join(", ");
    println!("{}: layout {} (`--source {}`)", r.path.display(), r.layout, r.layout);
    println!("  {} drivers, {} routes: {}", r.drivers.len(), r.routes, join(&r.scenarios));
    if !r.unknown_scenarios.is_empty() {
        println!("  not PDD scenarios (converted with a null scenario type): {}", r.unknown_scenarios.join(", "));
    }
    let s = &r.steps;
    println!("  steps per route: {} to {} (median {}), {} in all", s.min, s.max, s.median, s.total);
    let fps = if r.fps.is_empty() {
        "not stated by the files".to_string()
    } else {
        r.fps.iter().map(|(k, n)| format!("{k} fps ({n} routes)")).collect::<Vec<_>>().join(", ")
    };
    println!("  logging rate: {fps}");
    if !r.inferred_fps.is_empty() {
        println!(
            "  rate the logs move at (no route.json): {}",
            r.inferred_fps.iter().map(|(k, n)| format!("{k} Hz ({n} routes)")).collect::<Vec<_>>().join(", ")
        );
    }
    for (kind, m) in [("box", &r.box_stride), ("image", &r.image_stride)] {
        if !m.is_empty() {
            let strides = m.iter().map(|(k, n)| if k == "none" { format!("none fits ({n} routes)") } else { format!("k = {k} ({n} routes)") });
            println!("  {kind} stride (file n holds step n x k): {}", strides.collect::<Vec<_>>().join(", "));
        }
    }
    for u in &r.unfit {
        println!("  no stride fits {u}");
    }
    if let Some([w, h]) = r.image_size {
        let every = r.steps_per_image.map(|k| format!(", one image per {k:.1} steps")).unwrap_or_default();
        println!("  images: {w}x{h}{every}");
    }
    for (kind, f) in &r.files {
        let fields = f.fields.iter().map(|(k, n)| if *n == f.sampled { k.clone() } else { format!("{k} ({n}/{})", f.sampled) });
        let fields: Vec<String> = fields.collect();
        let shown = if fields.is_empty() { String::new() } else { format!("; fields: {}", fields.join(", ")) };
        println!("  {kind}: {} files{shown}", f.files);
    }
    match &r.profiles.dir {
        Some(d) => println!(
            "  profiles: {} files in {d}/, {} in pdd's questionnaire shape, the others read as free text (keys: {})",
            r.profiles.files,
            r.profiles.questionnaires,
            join(&r.profiles.keys)
        ),
        None => println!("  profiles: none found (looked in profiles/, personal_info/, user_profile_data/personal_info/)"),
    }
    if r.files.get("metric step").is_some_and(|f| f.sampled > 0 && !f.fields.contains_key("control")) {
        println!(
            "  the metric logs have no control key: human actions will be null (add --derive-actions for actions derived from the logged motion)"
        );
    }
    println!("convert with: {}", r.convert_command);
    Ok(0)
}
