//! The trainable weights: named candle `Var`s initialised from the project's seeded RNG
//! (candle's own CPU initialisers cannot be seeded), saved and loaded as safetensors.

use super::error::EncodersError;
use crate::rng::Rng;
use candle_core::{DType, Device, Tensor, Var};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

pub struct Weights {
    pub vars: BTreeMap<String, Var>,
    rng: Rng,
    pub device: Device,
}

impl Weights {
    pub fn new(seed: u64, device: Device) -> Self {
        Weights { vars: BTreeMap::new(), rng: Rng::stream(seed, &[Rng::label("encoders-init")]), device }
    }

    fn insert(&mut self, name: &str, values: Vec<f32>, shape: &[usize]) -> Result<Tensor, EncodersError> {
        assert!(!self.vars.contains_key(name), "weight `{name}` created twice");
        let var = Var::from_tensor(&Tensor::from_vec(values, shape, &self.device)?)?;
        let t = var.as_tensor().clone();
        self.vars.insert(name.to_string(), var);
        Ok(t)
    }

    /// A variable with given values (pretrained weights).
    pub fn tensor(&mut self, name: &str, t: Tensor) -> Result<Tensor, EncodersError> {
        assert!(!self.vars.contains_key(name), "weight `{name}` created twice");
        let var = Var::from_tensor(&t)?;
        let t = var.as_tensor().clone();
        self.vars.insert(name.to_string(), var);
        Ok(t)
    }

    /// Uniform in [-bound, bound].
    pub fn uniform(&mut self, name: &str, shape: &[usize], bound: f64) -> Result<Tensor, EncodersError> {
        let n: usize = shape.iter().product();
        let v = (0..n).map(|_| self.rng.range(-bound, bound) as f32).collect();
        self.insert(name, v, shape)
    }

    pub fn normal(&mut self, name: &str, shape: &[usize], std: f64) -> Result<Tensor, EncodersError> {
        let n: usize = shape.iter().product();
        let v = (0..n).map(|_| (self.rng.normal() * std) as f32).collect();
        self.insert(name, v, shape)
    }

    pub fn constant(&mut self, name: &str, shape: &[usize], value: f32) -> Result<Tensor, EncodersError> {
        let n: usize = shape.iter().product();
        self.insert(name, vec![value; n], shape)
    }

    /// A linear layer `prefix.weight` (out, in) and `prefix.bias`, PyTorch's default init.
    pub fn linear(&mut self, prefix: &str, d_in: usize, d_out: usize) -> Result<candle_nn::Linear, EncodersError> {
        let bound = 1.0 / (d_in as f64).sqrt();
        let w = self.uniform(&format!("{prefix}.weight"), &[d_out, d_in], bound)?;
        let b = self.uniform(&format!("{prefix}.bias"), &[d_out], bound)?;
        Ok(candle_nn::Linear::new(w, Some(b)))
    }

    pub fn layer_norm(&mut self, prefix: &str, d: usize, eps: f64) -> Result<Norm, EncodersError> {
        let weight = self.constant(&format!("{prefix}.weight"), &[d], 1.0)?;
        let bias = self.constant(&format!("{prefix}.bias"), &[d], 0.0)?;
        Ok(Norm::new(weight, bias, eps))
    }

    pub fn trainable(&self, frozen_prefix: Option<&str>) -> Vec<(String, Var)> {
        self.vars.iter().filter(|(k, _)| frozen_prefix.is_none_or(|p| !k.starts_with(p))).map(|(k, v)| (k.clone(), v.clone())).collect()
    }

    pub fn count(&self) -> usize {
        self.vars.values().map(|v| v.elem_count()).sum()
    }

    pub fn save(&self, path: &Path) -> Result<(), EncodersError> {
        save_tensors(self.vars.iter().map(|(k, v)| (k.clone(), v.as_tensor().clone())), path)
    }

    /// Overwrites every variable from a safetensors file written by [`Weights::save`].
    pub fn load(&self, path: &Path) -> Result<(), EncodersError> {
        let data =
            candle_core::safetensors::load(path, &self.device).map_err(|e| EncodersError::NotAModel { path: path.into(), reason: e.to_string() })?;
        self.set_all(data, path)
    }

    /// Overwrites every variable from the tensors of a file already read (`path` names it in errors).
    pub fn set_all(&self, mut data: HashMap<String, Tensor>, path: &Path) -> Result<(), EncodersError> {
        for (name, var) in &self.vars {
            let t = data.remove(name).ok_or_else(|| EncodersError::NotAModel { path: path.into(), reason: format!("no tensor `{name}`") })?;
            if t.dims() != var.dims() {
                return Err(EncodersError::NotAModel {
                    path: path.into(),
                    reason: format!("tensor `{name}` has shape {:?}, the model {:?}", t.dims(), var.dims()),
                });
            }
            var.set(&t.to_dtype(DType::F32)?)?;
        }
        if let Some(extra) = data.keys().next() {
            return Err(EncodersError::NotAModel {
                path: path.into(),
                reason: format!("tensor `{extra}` is not part of this model's configuration"),
            });
        }
        Ok(())
    }
}

/// Layer normalisation over the last dimension built from differentiable tensor ops
/// (candle-nn's fused kernel has no backward pass).
pub struct Norm {
    weight: Tensor,
    bias: Tensor,
    eps: f64,
}

impl Norm {
    pub fn new(weight: Tensor, bias: Tensor, eps: f64) -> Self {
        Norm { weight, bias, eps }
    }

    /// The fused kernel where it is available, else the composed form.
    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.forward_with(x, true)
    }

    /// `fused`: the fused kernel where it is available; false: candle's composed operations.
    pub fn forward_with(&self, x: &Tensor, fused: bool) -> candle_core::Result<Tensor> {
        if fused && super::kernels::available(x) {
            return x.contiguous()?.apply_op3(&self.weight, &self.bias, super::kernels::LayerNorm { eps: self.eps as f32 });
        }
        let mean = x.mean_keepdim(candle_core::D::Minus1)?;
        let centred = x.broadcast_sub(&mean)?;
        let var = centred.sqr()?.mean_keepdim(candle_core::D::Minus1)?;
        let normed = centred.broadcast_div(&(var + self.eps)?.sqrt()?)?;
        normed.broadcast_mul(&self.weight)?.broadcast_add(&self.bias)
    }
}

/// Writes tensors to a safetensors file through a temporary name (never left half-written).
pub fn save_tensors(tensors: impl Iterator<Item = (String, Tensor)>, path: &Path) -> Result<(), EncodersError> {
    let map: HashMap<String, Tensor> = tensors.collect();
    let tmp = path.with_extension("safetensors.tmp");
    candle_core::safetensors::save(&map, &tmp)?;
    // The writer creates the file owner-only; a model is as readable as the other outputs.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o644)).map_err(crate::error::io_at(&tmp))?;
    }
    std::fs::rename(&tmp, path).map_err(crate::error::io_at(path))?;
    Ok(())
}
