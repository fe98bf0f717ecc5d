//! Where a study's clips come from. The input is `pdd policy eval`'s output folder (the
//! drivers' logs are its dataset, the roll-outs its `rollouts/SOURCE/dataset`) or a converted
//! dataset (the logs; roll-outs only from the design's `sources`). Each method resolves to
//! the dataset its clips are read from, one per style in the instruction design.

use super::error::StudyError;
use super::params::{Design, StudyConfig};
use crate::dataset::Dataset;
use crate::error::ParamError;
use crate::policy::eval::{source_dir, EvalReport};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The built-in method: the driver's own log of the route.
pub const LOGS: &str = "logs";
/// The built-in negative control: another driver's log of the route.
pub const OTHER_DRIVER: &str = "other-driver";

/// Where one method's clips are read from.
#[derive(Debug, Clone, PartialEq)]
pub enum MethodData {
    /// A roll-out dataset per style (`none` in the alignment design), whose drivers are the
    /// conditioning drivers.
    Rollouts(BTreeMap<String, PathBuf>),
    Logs,
    OtherDriver,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Method {
    pub name: String,
    pub data: MethodData,
}

/// The resolved input of a study.
pub struct Inputs {
    /// The drivers' logs.
    pub logs: Dataset,
    pub drivers: Vec<String>,
    pub routes: Vec<String>,
    pub methods: Vec<Method>,
    /// Every driver's logged routes.
    pub logged: BTreeMap<String, BTreeSet<String>>,
}

fn param(field: &str, reason: String) -> StudyError {
    StudyError::Param(ParamError::new(field, reason))
}

/// What a study's input must be, for errors about one that is not.
pub const EXPECTED_INPUT: &str = "the output folder of `pdd policy eval` or a converted dataset";

pub fn resolve(input: &Path, c: &StudyConfig, base_dir: &Path) -> Result<Inputs, StudyError> {
    let eval: Option<EvalReport> = if input.join("eval.json").is_file() { Some(crate::files::read_json(&input.join("eval.json"))?) } else { None };
    let logs_root = match &eval {
        Some(e) => {
            let p = PathBuf::from(&e.dataset);
            if !p.join("manifest.json").is_file() {
                return Err(StudyError::data(
                    &input.join("eval.json"),
                    format!("its dataset {} is not a converted dataset here (run `pdd study clips` where the evaluation ran, or pass the dataset and the roll-outs as `sources`)", p.display()),
                ));
            }
            p
        }
        None => {
            crate::files::expect_file(input, "manifest.json", EXPECTED_INPUT)?;
            input.to_path_buf()
        }
    };
    let logs = Dataset::open(&logs_root)?;
    let mut logged: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (d, r) in logs.route_keys()? {
        logged.entry(d).or_default().insert(r);
    }
    let all_drivers: Vec<String> = match &eval {
        Some(e) => e.drivers.clone(),
        None => logged.keys().cloned().collect(),
    };
    let drivers = pick("drivers", &c.drivers, &all_drivers)?;
    let all_routes: Vec<String> = match &eval {
        Some(e) => e.test_routes.clone(),
        None => logged.values().flatten().cloned().collect::<BTreeSet<_>>().into_iter().collect(),
    };
    let routes = if c.routes.is_empty() {
        all_routes
    } else {
        let known: Vec<String> = logged.values().flatten().cloned().collect::<BTreeSet<_>>().into_iter().collect();
        pick("routes", &c.routes, &known)?
    };
    let methods = methods(eval.as_ref(), input, c, base_dir)?;
    Ok(Inputs { logs, drivers, routes, methods, logged })
}

/// `given` (all of `known` when empty), each checked against `known`.
fn pick(field: &str, given: &[String], known: &[String]) -> Result<Vec<String>, StudyError> {
    if given.is_empty() {
        return Ok(known.to_vec());
    }
    for g in given {
        if !known.contains(g) {
            return Err(param(field, format!("{g} is not in the input{}", crate::error::nearest_names(g, known))));
        }
    }
    Ok(given.to_vec())
}

fn methods(eval: Option<&EvalReport>, input: &Path, c: &StudyConfig, base_dir: &Path) -> Result<Vec<Method>, StudyError> {
    let sources: Vec<&crate::policy::eval::SourceRun> = eval.map(|e| e.sources.iter().collect()).unwrap_or_default();
    let variants: Vec<String> =
        sources.iter().filter_map(|s| s.variant.map(|v| v.as_str().to_string())).collect::<BTreeSet<_>>().into_iter().collect();
    let names: Vec<String> = if !c.methods.is_empty() {
        c.methods.clone()
    } else if eval.is_none() {
        let mut n = vec![LOGS.to_string(), OTHER_DRIVER.to_string()];
        n.extend(c.sources.keys().cloned());
        n
    } else {
        match c.design {
            Design::Alignment => {
                let mut n: Vec<String> = sources.iter().filter(|s| s.source == crate::policy::eval::HUMAN).map(|s| s.source.clone()).collect();
                n.extend(sources.iter().filter(|s| s.variant.is_some() && s.style == "none").map(|s| s.variant.unwrap().as_str().to_string()));
                n.extend(c.sources.keys().cloned());
                n
            }
            Design::Instruction => {
                let styled = |v: &String| c.styles.iter().all(|st| sources.iter().any(|s| s.source == format!("{v}/{}", st.as_str())));
                variants.iter().filter(|v| styled(v)).cloned().collect()
            }
        }
    };
    let rollouts = |name: &str, style: &str| -> Option<PathBuf> {
        let source = if name.contains('/') || style.is_empty() { name.to_string() } else { format!("{name}/{style}") };
        sources.iter().any(|s| s.source == source).then(|| source_dir(input, &source).join("dataset"))
    };
    let mut known: Vec<String> = sources.iter().map(|s| s.source.clone()).chain(variants.iter().cloned()).collect();
    known.extend(c.sources.keys().cloned());
    known.extend([LOGS.to_string(), OTHER_DRIVER.to_string()]);
    let mut out = Vec::new();
    for name in names {
        let unknown = || param("methods", format!("{name} is not a method of this input{}", crate::error::nearest_names(&name, &known)));
        let data = match c.design {
            Design::Alignment => {
                if name == LOGS {
                    MethodData::Logs
                } else if name == OTHER_DRIVER {
                    MethodData::OtherDriver
                } else if let Some(p) = c.sources.get(&name) {
                    MethodData::Rollouts(BTreeMap::from([("none".to_string(), base_dir.join(p))]))
                } else {
                    let path = rollouts(&name, "").or_else(|| rollouts(&name, "none")).ok_or_else(unknown)?;
                    MethodData::Rollouts(BTreeMap::from([("none".to_string(), path)]))
                }
            }
            Design::Instruction => {
                if !variants.contains(&name) {
                    return Err(param(
                        "methods",
                        format!(
                            "{name}: the instruction design compares variants evaluated under styles{}",
                            crate::error::nearest_names(&name, &variants)
                        ),
                    ));
                }
                let mut by_style = BTreeMap::new();
                for st in &c.styles {
                    let path = rollouts(&name, st.as_str())
                        .ok_or_else(|| param("styles", format!("{name} was not evaluated under {} in {}", st.as_str(), input.display())))?;
                    by_style.insert(st.as_str().to_string(), path);
                }
                MethodData::Rollouts(by_style)
            }
        };
        out.push(Method { name, data });
    }
    if out.is_empty() {
        return Err(param("methods", format!("{} offers no method for the {} design", input.display(), c.design.as_str())));
    }
    Ok(out)
}
