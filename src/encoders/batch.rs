//! Everything a training or evaluation run holds in memory: the split, the profile texts
//! and their tokens, the loaded routes with their normalisation, and the window sets
//! (training windows of the in-distribution drivers' training routes, held-out windows of
//! their test routes, and the out-of-distribution drivers' windows). Builds the tensors of
//! a batch of windows.

use super::data::{self, Normalization, Route, Window};
use super::error::EncodersError;
use super::model::Windows;
use super::params::{EncoderConfig, Input};
use super::tokenizer::{self, Batch};
use crate::dataset::Dataset;
use crate::dataset::Splits;
use candle_core::{Device, Tensor};
use std::collections::BTreeMap;
use tokenizers::Tokenizer;

pub struct Corpus {
    pub routes: Vec<Route>,
    pub names: Vec<&'static str>,
    pub norm: Normalization,
    /// Candidate drivers of each retrieval set, in label order.
    pub id_drivers: Vec<String>,
    pub ood_drivers: Vec<String>,
    pub id_profiles: Batch,
    pub ood_profiles: Option<Batch>,
    pub train: Vec<Window>,
    pub heldout: Vec<Window>,
    pub ood: Vec<Window>,
    /// Label of each route's driver within its candidate set.
    pub label: Vec<u32>,
    pub train_routes: Vec<String>,
}

/// The dataset's profile texts, read once.
pub struct Profiles {
    path: std::path::PathBuf,
    texts: BTreeMap<String, Option<String>>,
}

impl Profiles {
    pub fn read(ds: &Dataset) -> Result<Self, EncodersError> {
        Ok(Profiles { path: ds.root.join("drivers.parquet"), texts: ds.profile_texts()? })
    }

    /// Drivers with a non-empty profile text.
    pub fn drivers(&self) -> Vec<String> {
        self.texts.iter().filter(|(_, t)| t.as_deref().is_some_and(|t| !t.trim().is_empty())).map(|(d, _)| d.clone()).collect()
    }

    pub fn contains(&self, driver: &str) -> bool {
        self.texts.contains_key(driver)
    }

    /// Profile texts of `drivers`; a driver without one is an error naming it.
    pub fn texts(&self, drivers: &[String]) -> Result<Vec<String>, EncodersError> {
        drivers
            .iter()
            .map(|d| {
                self.texts.get(d).cloned().flatten().filter(|t| !t.trim().is_empty()).ok_or_else(|| EncodersError::Data {
                    path: self.path.clone(),
                    reason: format!("driver {d}: no profile_text (the questionnaire is needed for the profile encoder)"),
                })
            })
            .collect()
    }
}

impl Corpus {
    /// Loads the dataset for `cfg`; `norm` is reused when given (a trained model's), else
    /// fitted on the training routes of the in-distribution drivers.
    pub fn load(
        ds: &Dataset,
        profiles: &Profiles,
        splits: &Splits,
        cfg: &EncoderConfig,
        tok: &Tokenizer,
        norm: Option<Normalization>,
    ) -> Result<Self, EncodersError> {
        let id_drivers: Vec<String> = splits.id_drivers.iter().filter(|d| profiles.contains(d)).cloned().collect();
        let ood_drivers: Vec<String> = splits.ood_drivers.iter().filter(|d| profiles.contains(d)).cloned().collect();
        if id_drivers.len() < 2 {
            return Err(EncodersError::Data {
                path: ds.root.clone(),
                reason: format!(
                    "{} in-distribution drivers of the split are in the dataset; contrastive training needs at least 2",
                    id_drivers.len()
                ),
            });
        }
        let mut all = id_drivers.clone();
        all.extend(ood_drivers.iter().cloned());
        let routes = data::load(ds, &all, &cfg.route)?;
        let names = data::feature_names(&cfg.route.inputs);
        let index: BTreeMap<&str, usize> =
            id_drivers.iter().enumerate().map(|(i, d)| (d.as_str(), i)).chain(ood_drivers.iter().enumerate().map(|(i, d)| (d.as_str(), i))).collect();
        let label = routes.iter().map(|r| index[r.driver.as_str()] as u32).collect();
        let is_id = |r: &Route| splits.id_drivers.contains(&r.driver);
        let sel = |f: &dyn Fn(&Route) -> bool| -> Vec<usize> { routes.iter().enumerate().filter(|(_, r)| f(r)).map(|(i, _)| i).collect() };
        let train_idx = sel(&|r| is_id(r) && !splits.is_test_route(&r.route));
        let heldout_idx = sel(&|r| is_id(r) && splits.is_test_route(&r.route));
        let ood_idx = sel(&|r| !is_id(r));
        if train_idx.is_empty() {
            return Err(EncodersError::Data { path: ds.root.clone(), reason: "no training routes of in-distribution drivers".into() });
        }
        let norm = match norm {
            Some(n) => {
                if n.names.iter().map(String::as_str).ne(names.iter().copied()) {
                    return Err(EncodersError::Params(crate::error::ParamError::new(
                        "route.inputs",
                        "the model's normalisation lists other features",
                    )));
                }
                n
            }
            None => Normalization::fit(&train_idx.iter().map(|&i| &routes[i]).collect::<Vec<_>>(), &names),
        };
        let (k, s, es) = (cfg.route.window, cfg.route.stride, cfg.route.eval_stride);
        let mut train_routes: Vec<String> = train_idx.iter().map(|&i| routes[i].route.clone()).collect();
        train_routes.sort();
        train_routes.dedup();
        let id_profiles = tokenizer::encode(tok, &profiles.texts(&id_drivers)?, cfg.text.max_tokens)?;
        let ood_profiles =
            if ood_drivers.is_empty() { None } else { Some(tokenizer::encode(tok, &profiles.texts(&ood_drivers)?, cfg.text.max_tokens)?) };
        Ok(Corpus {
            train: data::windows(&routes, &train_idx, k, s),
            heldout: data::windows(&routes, &heldout_idx, k, es),
            ood: data::windows(&routes, &ood_idx, k, es),
            routes,
            names,
            norm,
            id_drivers,
            ood_drivers,
            id_profiles,
            ood_profiles,
            label,
            train_routes,
        })
    }

    pub fn labels(&self, ws: &[Window]) -> Vec<u32> {
        ws.iter().map(|w| self.label[w.route]).collect()
    }

    /// The normalised inputs of `ws`.
    pub fn tensors(&self, ws: &[Window], cfg: &EncoderConfig, dev: &Device) -> Result<Windows, EncodersError> {
        let (k, f) = (cfg.route.window, self.names.len());
        let mut v = Vec::with_capacity(ws.len() * k * f);
        for w in ws {
            let r = &self.routes[w.route];
            for t in (w.end + 1 - k)..=w.end {
                for j in 0..f {
                    v.push(self.norm.apply(j, r.features[t * f + j]));
                }
            }
        }
        let features = Tensor::from_vec(v, (ws.len(), k, f), dev)?;
        let images = if cfg.route.inputs.contains(&Input::Image) {
            let [iw, ih] = cfg.route.image_size;
            let px = iw * ih * 3;
            let mut img = Vec::with_capacity(ws.len() * k * px);
            for w in ws {
                let thumbs = self.routes[w.route].thumbs.as_ref().expect("thumbnails loaded with the image input");
                for t in (w.end + 1 - k)..=w.end {
                    img.extend(thumbs[t * px..(t + 1) * px].iter().map(|&b| b as f32 / 255.0));
                }
            }
            // (batch, k, h, w, 3) -> (batch, k, 3, h, w)
            Some(Tensor::from_vec(img, (ws.len(), k, ih, iw, 3), dev)?.permute((0, 1, 4, 2, 3))?.contiguous()?)
        } else {
            None
        };
        Ok(Windows { features, images })
    }

    pub fn missing_images(&self) -> usize {
        self.routes.iter().map(|r| r.missing_images).sum()
    }
}
