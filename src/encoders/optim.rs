//! AdamW (decoupled weight decay, bias-corrected moments) with global gradient-norm
//! clipping and the learning-rate schedule (linear warm-up, then cosine decay or constant).
//! Written here rather than taken from candle-nn so that the moments can be saved for
//! `--resume` and restored exactly.

use super::error::EncodersError;
use super::params::{Schedule, TrainConfig};
use super::weights::save_tensors;
use candle_core::backprop::GradStore;
use candle_core::{Tensor, Var};
use std::path::Path;

pub struct AdamW {
    vars: Vec<(String, Var)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    pub step: usize,
    cfg: TrainConfig,
}

impl AdamW {
    pub fn new(vars: Vec<(String, Var)>, cfg: &TrainConfig) -> Result<Self, EncodersError> {
        let m = vars.iter().map(|(_, v)| v.as_tensor().zeros_like()).collect::<Result<Vec<_>, _>>()?;
        let v = m.clone();
        Ok(AdamW { vars, m, v, step: 0, cfg: cfg.clone() })
    }

    /// Learning rate of step `step` (0-based) out of `total`.
    pub fn lr_at(cfg: &TrainConfig, step: usize, total: usize) -> f64 {
        if step < cfg.warmup_steps {
            return cfg.lr * (step + 1) as f64 / cfg.warmup_steps as f64;
        }
        match cfg.schedule {
            Schedule::Constant => cfg.lr,
            Schedule::Cosine => {
                let span = total.saturating_sub(cfg.warmup_steps).max(1);
                let p = ((step - cfg.warmup_steps) as f64 / span as f64).min(1.0);
                let floor = cfg.lr * cfg.min_lr_ratio;
                floor + (cfg.lr - floor) * 0.5 * (1.0 + (std::f64::consts::PI * p).cos())
            }
        }
    }

    /// The global L2 norm of the gradients (variables without a gradient count as zero).
    pub fn grad_norm(&self, grads: &GradStore) -> Result<f64, EncodersError> {
        let mut total = 0f64;
        for (_, var) in &self.vars {
            if let Some(g) = grads.get(var.as_tensor()) {
                total += g.sqr()?.sum_all()?.to_scalar::<f32>()? as f64;
            }
        }
        Ok(total.sqrt())
    }

    /// One update with learning rate `lr`; returns the gradient norm before clipping.
    pub fn step(&mut self, grads: &GradStore, lr: f64) -> Result<f64, EncodersError> {
        let norm = self.grad_norm(grads)?;
        let clip = if self.cfg.grad_clip > 0.0 && norm > self.cfg.grad_clip { self.cfg.grad_clip / norm } else { 1.0 };
        self.step += 1;
        let (b1, b2) = (self.cfg.beta1, self.cfg.beta2);
        let c1 = 1.0 - b1.powi(self.step as i32);
        let c2 = 1.0 - b2.powi(self.step as i32);
        for (i, (_, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            let g = (g * clip)?;
            let m = ((&self.m[i] * b1)? + (&g * (1.0 - b1))?)?;
            let v = ((&self.v[i] * b2)? + (g.sqr()? * (1.0 - b2))?)?;
            let update = ((&m / c1)? / ((&v / c2)?.sqrt()? + self.cfg.eps)?)?;
            let decayed = (var.as_tensor() * (1.0 - lr * self.cfg.weight_decay))?;
            var.set(&(decayed - (update * lr)?)?)?;
            self.m[i] = m;
            self.v[i] = v;
        }
        Ok(norm)
    }

    pub fn save(&self, path: &Path) -> Result<(), EncodersError> {
        let it = self
            .vars
            .iter()
            .enumerate()
            .flat_map(|(i, (name, _))| [(format!("m.{name}"), self.m[i].clone()), (format!("v.{name}"), self.v[i].clone())]);
        save_tensors(it, path)
    }

    pub fn load(&mut self, path: &Path, step: usize) -> Result<(), EncodersError> {
        let data = candle_core::safetensors::load(path, self.m.first().map(|t| t.device()).unwrap_or(&candle_core::Device::Cpu))
            .map_err(|e| EncodersError::NotAModel { path: path.into(), reason: e.to_string() })?;
        for (i, (name, _)) in self.vars.iter().enumerate() {
            let get = |k: String| {
                data.get(&k).cloned().ok_or_else(|| EncodersError::NotAModel { path: path.into(), reason: format!("no optimizer state `{k}`") })
            };
            self.m[i] = get(format!("m.{name}"))?;
            self.v[i] = get(format!("v.{name}"))?;
        }
        self.step = step;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_warms_up_linearly_then_decays_to_the_floor() {
        let cfg = TrainConfig { lr: 1.0, warmup_steps: 10, min_lr_ratio: 0.1, ..TrainConfig::default() };
        assert!((AdamW::lr_at(&cfg, 0, 110) - 0.1).abs() < 1e-12);
        assert!((AdamW::lr_at(&cfg, 9, 110) - 1.0).abs() < 1e-12);
        assert!((AdamW::lr_at(&cfg, 10, 110) - 1.0).abs() < 1e-12);
        assert!((AdamW::lr_at(&cfg, 60, 110) - 0.55).abs() < 1e-12);
        assert!((AdamW::lr_at(&cfg, 110, 110) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn one_step_matches_the_adamw_formula() {
        let dev = candle_core::Device::Cpu;
        let var = Var::from_tensor(&Tensor::new(&[1.0f32, -2.0], &dev).unwrap()).unwrap();
        let cfg = TrainConfig { weight_decay: 0.1, grad_clip: 0.0, ..TrainConfig::default() };
        let mut opt = AdamW::new(vec![("x".into(), var.clone())], &cfg).unwrap();
        let loss = var.as_tensor().sqr().unwrap().sum_all().unwrap();
        let grads = loss.backward().unwrap();
        opt.step(&grads, 0.5).unwrap();
        // First step: m/c1 = g, v/c2 = g^2, so the update is sign(g) (up to eps).
        let got = var.as_tensor().to_vec1::<f32>().unwrap();
        let want = [1.0 * (1.0 - 0.05) - 0.5, -2.0 * (1.0 - 0.05) + 0.5];
        for (g, w) in got.iter().zip(want) {
            assert!((*g as f64 - w).abs() < 1e-5, "{got:?} vs {want:?}");
        }
    }
}
