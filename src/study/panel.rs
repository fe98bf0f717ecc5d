//! The studies a pipeline run makes of its evaluation ([`PanelStudies`]): the alignment
//! design and, where the evaluation ran instructed variants under styles, the instruction
//! design, each built like `pdd study clips`, answered by the simulated panel and scored, in
//! `OUT/alignment` and `OUT/instruction`. The secret is derived from the seed (the run is
//! reproducible; its links are not meant for people).

use super::error::StudyError;
use super::params::{ClipsParams, Design, PanelStudies, ScoreParams, SimulateParams, StudyConfig};
use crate::dataset::ratings::Ratings;
use crate::instructions::Style;
use crate::policy::eval::EvalReport;
use serde::Serialize;
use std::path::Path;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PanelReport {
    pub studies: Vec<(String, Ratings)>,
}

pub fn run(eval_dir: &Path, out: &Path, p: &PanelStudies) -> Result<PanelReport, StudyError> {
    let eval: EvalReport = crate::files::read_json_in(eval_dir, "eval.json", "the output folder of `pdd policy eval`")?;
    let (id, ood): (Vec<&String>, Vec<&String>) = eval.drivers.iter().partition(|d| !eval.ood_drivers.contains(d));
    let mut drivers = Vec::new();
    for k in 0..id.len().max(ood.len()) {
        drivers.extend(id.get(k).map(|d| (*d).clone()));
        drivers.extend(ood.get(k).map(|d| (*d).clone()));
    }
    drivers.truncate(p.drivers.max(1));
    let routes: Vec<String> = eval.test_routes.iter().take(p.routes.max(1)).cloned().collect();
    let styles: Vec<Style> = Style::ALL.into_iter().filter(|s| eval.sources.iter().any(|x| x.style == s.as_str())).collect();
    let _ = std::fs::remove_dir_all(out);
    std::fs::create_dir_all(out).map_err(crate::error::io_at(out))?;
    let mut studies = Vec::new();
    for design in [Design::Alignment, Design::Instruction] {
        if design == Design::Instruction && styles.is_empty() {
            continue;
        }
        let config = StudyConfig {
            design,
            drivers: drivers.clone(),
            routes: routes.clone(),
            styles: if design == Design::Instruction { styles.clone() } else { Style::ALL.to_vec() },
            evaluators: p.evaluators,
            raters_per_trial: p.raters_per_trial.min(p.evaluators),
            seed: p.seed,
            secret: format!("pdd-pipeline-study-{}", p.seed),
            clip: p.clip.clone(),
            ..StudyConfig::default()
        };
        let dir = out.join(design.as_str());
        let params = ClipsParams { input: eval_dir.to_path_buf(), out: dir.clone(), config, base_dir: eval_dir.to_path_buf(), force: true };
        super::run_clips(&params, &indicatif::ProgressBar::hidden())?;
        let mut sim = SimulateParams::new(dir.clone());
        (sim.noise, sim.bias, sim.seed, sim.force) = (p.noise, p.bias, Some(p.seed), true);
        super::simulate::run(&sim)?;
        let ratings = super::score::run(&ScoreParams { study: dir, answers: Vec::new() })?;
        studies.push((design.as_str().to_string(), ratings));
    }
    Ok(PanelReport { studies })
}
