//! `pdd.Policy`: a variant trained by `pdd policy train`, deciding from observations (the
//! library's [`PolicyObservation`], passed as JSON by the Python layer) exactly as the
//! simulator's policy driver does; and `pdd.Observer`, which makes those observations from
//! world-frame state by the simulator's rules (a CARLA agent's sensors and actors).

use crate::errors::{raise, Failure};
use pdd::policy::context::Condition;
use pdd::policy::load::{Decision, LoadedPolicy};
use pdd::policy::observation::PolicyObservation;
use pdd::policy::observer::{Observer, WorldFrame};
use pdd::policy::{Style, Variant};
use pyo3::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[pyclass(module = "pdd._pdd", name = "Policy", frozen)]
pub struct PyPolicy {
    policy: LoadedPolicy,
    z_p: BTreeMap<String, Vec<f64>>,
}

/// (throttle, brake, steer, residual cell).
type Controls = (f64, f64, f64, usize);

fn controls(d: &Decision) -> Controls {
    (d.action.throttle, d.action.brake, d.action.steer, d.cell)
}

impl PyPolicy {
    /// The conditioning row for `driver` under `instruction` (text) and `style` (the label the
    /// StyleDrive-like variant reads; by default the instruction classifier's choice).
    fn condition(&self, driver: &str, instruction: Option<&str>, style: Option<&str>) -> Result<Vec<f32>, Failure> {
        let style = match style {
            Some(s) => Some(<Style as clap::ValueEnum>::from_str(s, true).map_err(|_| {
                let names: Vec<String> = Style::ALL.iter().filter_map(clap::ValueEnum::to_possible_value).map(|p| p.get_name().to_string()).collect();
                Failure::field("style", format!("invalid parameter `style`: `{s}`, expected one of {}", names.join(", ")))
            })?),
            None => None,
        };
        let instruction = match (instruction, style) {
            (Some(text), s) => Some((s.unwrap_or_else(|| self.policy.classifier.predict(text)), text.to_string())),
            (None, Some(_)) => return Err(Failure::field("instruction", "invalid parameter `instruction`: a style needs its instruction text")),
            (None, None) => None,
        };
        Ok(self.policy.condition(&self.z_p, &Condition { driver: driver.to_string(), instruction })?)
    }
}

fn parse_obs(text: &str, what: &str) -> Result<Vec<PolicyObservation>, Failure> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize::<_, Vec<PolicyObservation>>(de).map_err(|e| {
        let at = e.path().to_string();
        let field = at.rsplit('.').next().unwrap_or("obs").trim_start_matches(|c: char| c.is_ascii_digit() || c == '[' || c == ']').to_string();
        Failure {
            message: format!(
                "invalid parameter `{what}`: {}: {}",
                at.trim_start_matches(|c: char| c.is_ascii_digit() || c == '.' || c == '[' || c == ']').to_string(),
                e.inner()
            ),
            field: Some(field),
            path: None,
        }
    })
}

#[pymethods]
impl PyPolicy {
    /// Reads variant `variant` of POLICY_DIR, with the user embeddings of EMB_DIR (the dmw and
    /// vanilla variants read z_p).
    #[staticmethod]
    #[pyo3(signature = (policy_dir, variant="dmw", embeddings=None))]
    fn load(py: Python<'_>, policy_dir: PathBuf, variant: &str, embeddings: Option<PathBuf>) -> PyResult<Self> {
        let r = py.detach(|| -> Result<Self, Failure> {
            let v: Variant = <Variant as clap::ValueEnum>::from_str(variant, true).map_err(|_| {
                let names: Vec<String> = <Variant as clap::ValueEnum>::value_variants().iter().map(|v| v.as_str().to_string()).collect();
                Failure::field("variant", format!("invalid parameter `variant`: `{variant}`, expected one of {}", names.join(", ")))
            })?;
            if !policy_dir.is_dir() {
                return Err(Failure {
                    message: format!(
                        "invalid parameter `policy_dir`: {} is not a folder (the output folder of `pdd policy train`)",
                        policy_dir.display()
                    ),
                    field: Some("policy_dir".into()),
                    path: Some(policy_dir.display().to_string()),
                });
            }
            let policy = LoadedPolicy::load(&policy_dir, v)?;
            let z_p = match embeddings {
                Some(e) => pdd::dataset::embeddings::read(&e)?,
                None if matches!(v, Variant::Dmw | Variant::Vanilla) => {
                    return Err(Failure::field(
                        "embeddings",
                        format!("invalid parameter `embeddings`: variant {} reads z_p: give EMB_DIR (`pdd encoders embed`)", v.as_str()),
                    ));
                }
                None => Default::default(),
            };
            Ok(PyPolicy { policy, z_p })
        });
        raise(py, r)
    }

    #[getter]
    fn variant(&self) -> &'static str {
        self.policy.variant.as_str()
    }

    /// The thumbnail size (width, height) the variant reads, or None.
    #[getter]
    fn image_size(&self) -> Option<(usize, usize)> {
        self.policy.image_size().map(|[w, h]| (w, h))
    }

    /// A camera frame (packed RGB, `width` x `height`) resized to the variant's thumbnail
    /// size by convert's area average.
    fn thumbnail(&self, py: Python<'_>, rgb: Vec<u8>, width: u32, height: u32) -> PyResult<Vec<u8>> {
        let Some([w, h]) = self.policy.image_size() else {
            return Err(Failure::field(
                "thumbnail",
                format!("invalid parameter `thumbnail`: variant {} reads no images", self.policy.variant.as_str()),
            )
            .into_py(py));
        };
        if rgb.len() != width as usize * height as usize * 3 {
            return Err(
                Failure::field("thumbnail", format!("invalid parameter `thumbnail`: {} bytes for {width}x{height} RGB", rgb.len())).into_py(py)
            );
        }
        Ok(py.detach(|| pdd::convert::images::resize_box(&rgb, width, height, w as u32, h as u32)))
    }

    /// The decision for one observation (JSON) of `driver`.
    #[pyo3(signature = (obs_json, driver, instruction=None, style=None, thumbnail=None))]
    fn decide(
        &self,
        py: Python<'_>,
        obs_json: &str,
        driver: &str,
        instruction: Option<&str>,
        style: Option<&str>,
        thumbnail: Option<Vec<u8>>,
    ) -> PyResult<Controls> {
        let r = py.detach(|| -> Result<Controls, Failure> {
            let obs = parse_obs(&format!("[{obs_json}]"), "obs")?;
            let cond = self.condition(driver, instruction, style)?;
            let d = self.policy.decide_observed(&obs, &cond, thumbnail.as_deref())?;
            Ok(controls(&d[0]))
        });
        raise(py, r)
    }

    /// The decisions for many observations (a JSON array) in one network call; `drivers`,
    /// `instructions` and `styles` hold one entry per observation; `thumbnails` the
    /// thumbnails one after another.
    #[pyo3(signature = (obs_json, drivers, instructions, styles, thumbnails=None))]
    fn decide_batch(
        &self,
        py: Python<'_>,
        obs_json: &str,
        drivers: Vec<String>,
        instructions: Vec<Option<String>>,
        styles: Vec<Option<String>>,
        thumbnails: Option<Vec<u8>>,
    ) -> PyResult<Vec<Controls>> {
        let r = py.detach(|| -> Result<Vec<Controls>, Failure> {
            let obs = parse_obs(obs_json, "obs")?;
            if drivers.len() != obs.len() || instructions.len() != obs.len() || styles.len() != obs.len() {
                return Err(Failure::field(
                    "drivers",
                    format!(
                        "invalid parameter `drivers`: {} observations but {} drivers, {} instructions",
                        obs.len(),
                        drivers.len(),
                        instructions.len()
                    ),
                ));
            }
            let mut conds = Vec::new();
            let mut cache: BTreeMap<(&str, Option<&str>, Option<&str>), Vec<f32>> = BTreeMap::new();
            for ((d, i), s) in drivers.iter().zip(&instructions).zip(&styles) {
                let key = (d.as_str(), i.as_deref(), s.as_deref());
                if !cache.contains_key(&key) {
                    cache.insert(key, self.condition(d, i.as_deref(), s.as_deref())?);
                }
                conds.extend_from_slice(&cache[&key]);
            }
            Ok(self.policy.decide_observed(&obs, &conds, thumbnails.as_deref())?.iter().map(controls).collect())
        });
        raise(py, r)
    }
}

/// One route's observer ([`Observer`]): world-frame state in, observations out.
#[pyclass(module = "pdd._pdd", name = "Observer")]
pub struct PyObserver {
    observer: Observer,
}

#[pymethods]
impl PyObserver {
    /// The observer of the route through `points` ([x, y] in the world frame, in driving order).
    #[new]
    fn new(py: Python<'_>, points: Vec<[f64; 2]>) -> PyResult<Self> {
        if points.len() < 2 || points.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Failure::field("route", "invalid parameter `route`: at least two finite [x, y] points").into_py(py));
        }
        Ok(PyObserver { observer: Observer::new(&points) })
    }

    #[getter]
    fn length_m(&self) -> f64 {
        self.observer.length_m()
    }

    #[getter]
    fn progress_m(&self) -> Option<f64> {
        self.observer.progress_m()
    }

    /// The observation (JSON) of one world frame (JSON).
    fn observe(&mut self, py: Python<'_>, frame_json: &str) -> PyResult<String> {
        let de = &mut serde_json::Deserializer::from_str(frame_json);
        let frame: WorldFrame = raise(
            py,
            serde_path_to_error::deserialize(de).map_err(|e| {
                let at = e.path().to_string();
                Failure {
                    message: format!("invalid parameter `frame`: {at}: {}", e.inner()),
                    field: Some(at.rsplit('.').next().unwrap_or("frame").to_string()),
                    path: None,
                }
            }),
        )?;
        raise(py, serde_json::to_string(&self.observer.observe(&frame)).map_err(Failure::from))
    }
}
