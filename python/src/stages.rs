//! The stages as Python functions: each call's keyword arguments are the CLI's flags (`--out`
//! is `out`, `--ood` is `ood`; positional arguments in the CLI's order) and go through the
//! same clap definitions, so names, defaults, value checks and their messages are the CLI's;
//! the stage then runs on a worker thread with the GIL released while the caller's thread
//! passes its progress to a Python callable, and the report comes back as the CLI's `--json`.

use crate::errors::{raise, Failure};
use clap::{ArgAction, Args, Command, FromArgMatches};
use indicatif::ProgressBar;
use pyo3::prelude::*;
use std::path::PathBuf;
use std::time::Duration;

/// One keyword argument as the Python layer passes it: a bool (a switch), or the value(s) as
/// strings.
#[derive(Debug, Clone, FromPyObject)]
pub enum Value {
    Switch(bool),
    Values(Vec<String>),
}

/// `pdd validate`'s arguments (the CLI's own).
#[derive(Args, Debug)]
struct ValidateArgs {
    /// A raw PDD root, a converted dataset folder, or an artifact folder.
    dir: PathBuf,
    #[arg(long, value_name = "DIR", help = pdd::convert::source_root::HELP)]
    source_root: Option<PathBuf>,
}

/// The command line clap sees for `named` and `positional` under `cmd`'s definitions.
fn argv(cmd: &Command, stage: &str, positional: &[String], named: &[(String, Value)]) -> Result<Vec<String>, Failure> {
    let positionals: Vec<&clap::Arg> = cmd.get_positionals().collect();
    if positional.len() > positionals.len() {
        return Err(Failure::new(format!("pdd.{stage} takes {} positional arguments, {} given", positionals.len(), positional.len())));
    }
    let mut slots: Vec<Option<Vec<String>>> = vec![None; positionals.len()];
    for (i, v) in positional.iter().enumerate() {
        slots[i] = Some(vec![v.clone()]);
    }
    let mut out = Vec::new();
    for (name, value) in named {
        let Some(arg) = cmd.get_arguments().find(|a| a.get_id() == name.as_str()) else {
            let names: Vec<String> = cmd.get_arguments().map(|a| a.get_id().to_string()).filter(|n| n != "help").collect();
            let hint = pdd::error::nearest_names(name, &names);
            return Err(Failure::field(name, format!("invalid parameter `{name}`: pdd.{stage} has no such parameter{hint}")));
        };
        if let Some(i) = positionals.iter().position(|p| p.get_id() == arg.get_id()) {
            if slots[i].is_some() {
                return Err(Failure::field(name, format!("invalid parameter `{name}`: given both by position and by name")));
            }
            slots[i] = Some(match value {
                Value::Values(v) => v.clone(),
                Value::Switch(b) => vec![b.to_string()],
            });
            continue;
        }
        let long = format!("--{}", arg.get_long().unwrap_or(name));
        match (value, arg.get_action()) {
            (Value::Switch(true), ArgAction::SetTrue) | (Value::Switch(false), ArgAction::SetFalse) => out.push(long),
            (Value::Switch(_), ArgAction::SetTrue | ArgAction::SetFalse) => {}
            (Value::Switch(b), _) => out.push(format!("{long}={b}")),
            (Value::Values(vs), ArgAction::SetTrue | ArgAction::SetFalse) => {
                return Err(Failure::field(name, format!("invalid parameter `{name}`: a switch, give True or False (got {vs:?})")));
            }
            (Value::Values(vs), _) => out.extend(vs.iter().map(|v| format!("{long}={v}"))),
        }
    }
    // Positional values go after `--`, so that a value starting with `-` stays a value.
    let mut args = vec![format!("pdd.{stage}")];
    args.extend(out);
    let (mut rest, mut gap): (Vec<String>, Option<usize>) = (Vec::new(), None);
    for (i, slot) in slots.into_iter().enumerate() {
        match (slot, gap) {
            (Some(_), Some(g)) => {
                let missing = positionals[g].get_id();
                return Err(Failure::field(missing.as_str(), format!("invalid parameter `{missing}`: needed before `{}`", positionals[i].get_id())));
            }
            (Some(v), None) => rest.extend(v),
            (None, _) => {
                gap.get_or_insert(i);
            }
        }
    }
    if !rest.is_empty() {
        args.push("--".into());
        args.extend(rest);
    }
    Ok(args)
}

/// Parses `P` from the call's arguments through clap, as the CLI does.
fn parse<P: Args + FromArgMatches>(stage: &str, positional: &[String], named: &[(String, Value)]) -> Result<P, Failure> {
    let cmd = P::augment_args(Command::new("pdd").disable_help_flag(true));
    let args = argv(&cmd, stage, positional, named)?;
    let matches = cmd.clone().try_get_matches_from(&args).map_err(|e| clap_failure(&cmd, &e))?;
    P::from_arg_matches(&matches).map_err(|e| clap_failure(&cmd, &e))
}

/// clap's message without its usage lines, naming the parameter by its Python name.
fn clap_failure(cmd: &Command, e: &clap::Error) -> Failure {
    let text = e.render().to_string();
    let line = text.lines().next().unwrap_or_default().trim_start_matches("error: ").to_string();
    let field = cmd
        .get_arguments()
        .filter(|a| a.get_id() != "help")
        .find(|a| {
            a.get_long().is_some_and(|l| line.contains(&format!("--{l} ")) || line.contains(&format!("--{l}'")))
                || line.contains(&format!("<{}>", a.get_id().as_str().to_uppercase()))
        })
        .map(|a| a.get_id().to_string());
    Failure { message: line, field, path: None }
}

/// Runs `work` on a worker thread with the GIL released; every 100 ms the caller's thread
/// hands the progress bar's message, position and length to `progress` (when they changed).
fn with_progress<F>(py: Python<'_>, progress: Option<&Bound<'_, PyAny>>, work: F) -> PyResult<String>
where
    F: FnOnce(&ProgressBar) -> Result<String, Failure> + Send,
{
    let bar = ProgressBar::hidden();
    let result = std::thread::scope(|s| -> PyResult<Result<String, Failure>> {
        let worker = s.spawn(|| work(&bar));
        let mut last = None;
        let mut callback_error = None;
        loop {
            let done = py.detach(|| {
                let t = std::time::Instant::now();
                while !worker.is_finished() && t.elapsed() < Duration::from_millis(100) {
                    std::thread::sleep(Duration::from_millis(5));
                }
                worker.is_finished()
            });
            if let (Some(cb), None) = (progress, &callback_error) {
                let now = (bar.message(), bar.position(), bar.length());
                if last.as_ref() != Some(&now) {
                    if let Err(e) = cb.call1((now.0.clone(), now.1, now.2)) {
                        callback_error = Some(e);
                    }
                    last = Some(now);
                }
            }
            if done {
                break;
            }
        }
        let r = py.detach(|| worker.join()).unwrap_or_else(|_| Err(Failure::new("the stage panicked")));
        match callback_error {
            Some(e) => Err(e),
            None => Ok(r),
        }
    })?;
    raise(py, result)
}

fn json<T: serde::Serialize>(r: &T) -> Result<String, Failure> {
    serde_json::to_string(r).map_err(Failure::from)
}

/// Runs stage `stage` with the call's arguments; returns its report as JSON (the CLI's
/// `--json`).
#[pyfunction]
#[pyo3(signature = (stage, positional, named, progress=None))]
pub fn run_stage(
    py: Python<'_>,
    stage: &str,
    positional: Vec<String>,
    named: Vec<(String, Value)>,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<String> {
    let progress = progress.as_ref();
    macro_rules! stage {
        ($params:ty, $run:path) => {{
            let p: $params = raise(py, parse(stage, &positional, &named))?;
            with_progress(py, progress, move |bar| json(&$run(&p, bar)?))
        }};
    }
    match stage {
        "synth" => stage!(pdd::synth::SynthParams, pdd::synth::run),
        "convert" => stage!(pdd::convert::ConvertParams, pdd::convert::run),
        "stats" => stage!(pdd::stats::StatsParams, pdd::stats::run),
        "split" => stage!(pdd::split::SplitParams, pdd::split::run),
        "cluster" => stage!(pdd::cluster::ClusterParams, pdd::cluster::run),
        "align_score" => stage!(pdd::align::AlignParams, pdd::align::run),
        "export" => stage!(pdd::export::ExportParams, pdd::export::run),
        "validate" => {
            let a: ValidateArgs = raise(py, parse(stage, &positional, &named))?;
            with_progress(py, progress, move |_| {
                if a.dir.join(pdd::dataset::artifact::ARTIFACT_FILE).exists() {
                    let (meta, leaks) = pdd::dataset::artifact::validate_artifact(&a.dir)?;
                    return json(&serde_json::json!({"kind": meta.kind, "splits": meta.splits, "leaks": leaks}));
                }
                json(&pdd::convert::validate::run(&a.dir, a.source_root.as_deref())?)
            })
        }
        "pipeline_run" => {
            let a: pdd::pipeline::RunArgs = raise(py, parse(stage, &positional, &named))?;
            with_progress(py, progress, move |bar| {
                let (cfg, sel) = a.load()?;
                json(&pdd::pipeline::run(&cfg, &sel, bar)?)
            })
        }
        other => Err(Failure::new(format!("no stage `{other}`")).into_py(py)),
    }
}
