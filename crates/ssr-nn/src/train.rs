//! Training infrastructure shared by the trainers (feature `candle`):
//! reproducible initialisation and an AdamW whose state can be saved, so
//! that a run resumed from a checkpoint continues exactly.
//!
//! candle's CPU generator cannot be seeded, so models built on a plain
//! `VarMap` start from different weights every run; [`seeded_var_builder`]
//! draws each new parameter from a generator keyed by (seed, parameter
//! name), honouring the layer's `Init` hint. candle's `AdamW` keeps its
//! moments private; [`AdamW`] here follows the same update and saves them.

use std::collections::HashMap;
use std::path::Path;

use candle_core::backprop::GradStore;
use candle_core::{DType, Device, Shape, Tensor, Var};
use candle_nn::init::{FanInOut, NormalOrUniform};
use candle_nn::var_builder::SimpleBackend;
use candle_nn::{Init, ParamsAdamW, VarBuilder, VarMap};

use ssr_core::io::temporary_sibling;
use ssr_core::{Error, Result};

/// SplitMix64: a tiny generator for parameter draws.
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1].
    fn unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        // Box-Muller; one of the pair is enough here.
        let (u, v) = (self.unit(), self.unit());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// FNV-1a of the name, mixed with the seed: each parameter has its own stream.
fn stream(seed: u64, name: &str) -> SplitMix {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in name.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3);
    }
    SplitMix(h ^ seed.wrapping_mul(0xD1B5_4A32_D192_ED03))
}

/// Values for a parameter of `shape` drawn as `init` prescribes.
fn draw(init: Init, shape: &Shape, rng: &mut SplitMix) -> Vec<f32> {
    let n = shape.elem_count();
    match init {
        Init::Const(c) => vec![c as f32; n],
        Init::Uniform { lo, up } => (0..n)
            .map(|_| (lo + (up - lo) * rng.unit()) as f32)
            .collect(),
        Init::Randn { mean, stdev } => (0..n)
            .map(|_| (mean + stdev * rng.normal()) as f32)
            .collect(),
        Init::Kaiming {
            dist,
            fan,
            non_linearity,
        } => {
            let fan = match fan {
                FanInOut::FanIn => FanInOut::FanIn.for_shape(shape),
                FanInOut::FanOut => FanInOut::FanOut.for_shape(shape),
            };
            let std = non_linearity.gain() / (fan as f64).sqrt();
            match dist {
                NormalOrUniform::Uniform => {
                    let bound = 3f64.sqrt() * std;
                    (0..n)
                        .map(|_| (bound * (2.0 * rng.unit() - 1.0)) as f32)
                        .collect()
                }
                NormalOrUniform::Normal => (0..n).map(|_| (std * rng.normal()) as f32).collect(),
            }
        }
    }
}

/// A `VarMap` backend that creates missing variables from seeded draws.
struct SeededInit {
    varmap: VarMap,
    seed: u64,
}

impl SimpleBackend for SeededInit {
    fn get(
        &self,
        s: Shape,
        name: &str,
        h: Init,
        dtype: DType,
        dev: &Device,
    ) -> candle_core::Result<Tensor> {
        let mut data = self
            .varmap
            .data()
            .lock()
            .map_err(|_| candle_core::Error::Msg("the VarMap lock is poisoned".into()))?;
        if let Some(var) = data.get(name) {
            let t = var.as_tensor();
            if t.shape() != &s {
                return Err(candle_core::Error::Msg(format!(
                    "parameter `{name}`: expected shape {s:?}, found {:?}",
                    t.shape()
                )));
            }
            return Ok(t.clone());
        }
        let values = draw(h, &s, &mut stream(self.seed, name));
        let var = Var::from_tensor(&Tensor::from_vec(values, s, dev)?.to_dtype(dtype)?)?;
        let t = var.as_tensor().clone();
        data.insert(name.to_string(), var);
        Ok(t)
    }

    fn get_unchecked(&self, name: &str, dtype: DType, dev: &Device) -> candle_core::Result<Tensor> {
        self.varmap.get_unchecked(name, dtype, dev)
    }

    fn contains_tensor(&self, name: &str) -> bool {
        self.varmap.contains_tensor(name)
    }
}

/// One step of SplitMix64 as a pure hash of `z`: the trainers key batch
/// orders and augmentation draws on it, independent of any crate's RNG, so
/// that runs stay reproducible across versions.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The permutation of `0..n` that a run with `seed` uses in `epoch`
/// (Fisher-Yates over [`splitmix64`]).
pub fn epoch_permutation(seed: u64, epoch: u64, n: usize) -> Vec<usize> {
    let mut state = splitmix64(seed ^ splitmix64(epoch.wrapping_add(0x5EED)));
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        state = splitmix64(state);
        let j = (state % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    order
}

/// Draws `(index, variant)` pairs for batches over a source of `n`
/// examples: a fresh [`epoch_permutation`] every epoch, and a variant (a
/// hash that augmentation can key on) per draw. The pair of draw `d`
/// depends only on `(seed, d)`, so a resumed run draws what the original
/// would have.
#[derive(Debug, Clone, Default)]
pub struct BatchOrder {
    seed: u64,
    cached: Option<(u64, Vec<usize>)>,
}

impl BatchOrder {
    /// The order of a run with `seed`.
    pub fn new(seed: u64) -> Self {
        Self { seed, cached: None }
    }

    /// The pairs of the batch at `step` (draws `step * batch .. (step + 1) * batch`).
    pub fn batch(&mut self, step: u64, batch: usize, n: usize) -> Vec<(usize, u64)> {
        let b = batch as u64;
        (0..b)
            .map(|i| {
                let draw = step * b + i;
                let epoch = draw / n.max(1) as u64;
                if self.cached.as_ref().is_none_or(|(e, _)| *e != epoch) {
                    self.cached = Some((epoch, epoch_permutation(self.seed, epoch, n)));
                }
                let index = self
                    .cached
                    .as_ref()
                    .map_or(0, |(_, order)| order[(draw % n.max(1) as u64) as usize]);
                (index, splitmix64(self.seed.wrapping_add(splitmix64(draw))))
            })
            .collect()
    }
}

/// The learning rate of step `step` (0-based) of a `steps`-long run: a
/// linear warm-up over `warmup` steps to `peak`, then a cosine down to
/// `final_fraction * peak` at the last step (and flat after it).
pub fn warmup_cosine(peak: f64, warmup: u64, steps: u64, final_fraction: f64, step: u64) -> f64 {
    if step < warmup {
        return peak * (step + 1) as f64 / warmup as f64;
    }
    let span = steps.saturating_sub(warmup).max(1) as f64;
    let t = ((step - warmup) as f64 / span).min(1.0);
    let floor = peak * final_fraction;
    floor + (peak - floor) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
}

/// A `VarBuilder` over the current values of `varmap` as plain tensors
/// (not variables): a network built from it runs without recording an
/// autograd graph, so a forward pass frees its intermediates as it goes
/// (inference memory and time, where a variable-backed network keeps every
/// activation alive until its output is dropped).
pub fn inference_var_builder(
    varmap: &VarMap,
    dtype: DType,
    device: &Device,
) -> Result<VarBuilder<'static>> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| Error::invalid_argument("VarMap", "its lock is poisoned"))?;
    let tensors = data
        .iter()
        .map(|(name, var)| (name.clone(), var.as_tensor().detach()))
        .collect();
    Ok(VarBuilder::from_tensors(tensors, dtype, device))
}

/// A `VarBuilder` over `varmap` whose new parameters are drawn from `seed`:
/// building the same model with the same seed gives the same weights on
/// every run. Existing variables of the map are reused as they are.
pub fn seeded_var_builder(
    varmap: &VarMap,
    seed: u64,
    dtype: DType,
    device: &Device,
) -> VarBuilder<'static> {
    VarBuilder::from_backend(
        Box::new(SeededInit {
            varmap: varmap.clone(),
            seed,
        }),
        dtype,
        device.clone(),
    )
}

/// Saves every variable of `varmap` as safetensors at `path`, atomically
/// (temporary sibling + rename).
pub fn save_varmap(varmap: &VarMap, path: &Path) -> Result<()> {
    let tmp = temporary_sibling(path);
    varmap.save(&tmp).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::InvalidField {
            file: path.to_path_buf(),
            field: "safetensors".into(),
            reason: e.to_string(),
        }
    })?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// AdamW with decoupled weight decay, the update of `candle_nn::AdamW`,
/// over the float variables of a `VarMap` (in name order), with its
/// moments and step count saved and restored by [`AdamW::save_state`] and
/// [`AdamW::load_state`].
pub struct AdamW {
    names: Vec<String>,
    vars: Vec<Var>,
    first: Vec<Tensor>,
    second: Vec<Tensor>,
    step: u64,
    /// Learning rate, betas, epsilon, weight decay.
    pub params: ParamsAdamW,
}

impl AdamW {
    /// An optimiser over every float variable of `varmap`.
    pub fn new(varmap: &VarMap, params: ParamsAdamW) -> Result<Self> {
        Self::over(&[("", varmap)], params)
    }

    /// An optimiser over the float variables of several `VarMap`s (a model
    /// and the encoders trained with it, say). Each map's names get its
    /// prefix (`"encoders."`) in the saved state, so that two maps may use
    /// the same names.
    pub fn over(varmaps: &[(&str, &VarMap)], params: ParamsAdamW) -> Result<Self> {
        let mut named: Vec<(String, Var)> = Vec::new();
        for (prefix, varmap) in varmaps {
            let data = varmap
                .data()
                .lock()
                .map_err(|_| Error::invalid_argument("VarMap", "its lock is poisoned"))?;
            named.extend(
                data.iter()
                    .filter(|(_, v)| v.dtype().is_float())
                    .map(|(k, v)| (format!("{prefix}{k}"), v.clone())),
            );
        }
        named.sort_by(|a, b| a.0.cmp(&b.0));
        if let Some(w) = named.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(Error::invalid_argument(
                "optimizer variables",
                format!(
                    "two variables are both named `{}`; give the maps distinct prefixes",
                    w[0].0
                ),
            ));
        }
        let mut opt = Self {
            names: Vec::with_capacity(named.len()),
            vars: Vec::with_capacity(named.len()),
            first: Vec::with_capacity(named.len()),
            second: Vec::with_capacity(named.len()),
            step: 0,
            params,
        };
        for (name, var) in named {
            opt.first.push(var.as_tensor().zeros_like()?);
            opt.second.push(var.as_tensor().zeros_like()?);
            opt.names.push(name);
            opt.vars.push(var);
        }
        Ok(opt)
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// One update from `grads`; variables without a gradient are left alone.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.step += 1;
        let p = &self.params;
        let t = i32::try_from(self.step).unwrap_or(i32::MAX);
        let (scale_m, scale_v) = (1.0 / (1.0 - p.beta1.powi(t)), 1.0 / (1.0 - p.beta2.powi(t)));
        for i in 0..self.vars.len() {
            let theta = &self.vars[i];
            let Some(g) = grads.get(theta) else { continue };
            let m = ((&self.first[i] * p.beta1)? + (g * (1.0 - p.beta1))?)?;
            let v = ((&self.second[i] * p.beta2)? + (g.sqr()? * (1.0 - p.beta2))?)?;
            let update = ((&m * scale_m)? / ((&v * scale_v)?.sqrt()? + p.eps)?)?;
            let next = ((theta.as_tensor() * (1.0 - p.lr * p.weight_decay))? - (update * p.lr)?)?;
            theta.set(&next)?;
            self.first[i] = m;
            self.second[i] = v;
        }
        Ok(())
    }

    /// Backpropagates `loss` and steps.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<()> {
        let grads = loss.backward()?;
        self.step(&grads)
    }

    /// Writes the moments and the step count as safetensors, atomically.
    pub fn save_state(&self, path: &Path) -> Result<()> {
        let mut tensors: HashMap<String, Tensor> = HashMap::new();
        for (i, name) in self.names.iter().enumerate() {
            tensors.insert(format!("m.{name}"), self.first[i].clone());
            tensors.insert(format!("v.{name}"), self.second[i].clone());
        }
        let device = self
            .vars
            .first()
            .map(|v| v.device().clone())
            .unwrap_or(Device::Cpu);
        tensors.insert("step".into(), Tensor::new(&[self.step as f64], &device)?);
        let tmp = temporary_sibling(path);
        candle_core::safetensors::save(&tensors, &tmp).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            Error::InvalidField {
                file: path.to_path_buf(),
                field: "optimizer state".into(),
                reason: e.to_string(),
            }
        })?;
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    }

    /// Restores what [`AdamW::save_state`] wrote; every variable's moments
    /// must be present with matching shapes.
    pub fn load_state(&mut self, path: &Path) -> Result<()> {
        let device = self
            .vars
            .first()
            .map(|v| v.device().clone())
            .unwrap_or(Device::Cpu);
        let tensors =
            candle_core::safetensors::load(path, &device).map_err(|e| Error::InvalidField {
                file: path.to_path_buf(),
                field: "optimizer state".into(),
                reason: e.to_string(),
            })?;
        let field = |name: String, reason: String| Error::InvalidField {
            file: path.to_path_buf(),
            field: name,
            reason,
        };
        for (i, name) in self.names.iter().enumerate() {
            for (key, slot) in [
                (format!("m.{name}"), &mut self.first[i]),
                (format!("v.{name}"), &mut self.second[i]),
            ] {
                let t = tensors
                    .get(&key)
                    .ok_or_else(|| field(key.clone(), "missing".into()))?;
                if t.shape() != slot.shape() {
                    return Err(field(
                        key,
                        format!("expected shape {:?}, found {:?}", slot.shape(), t.shape()),
                    ));
                }
                *slot = t.clone();
            }
        }
        let step = tensors
            .get("step")
            .ok_or_else(|| field("step".into(), "missing".into()))?;
        self.step = step.to_vec1::<f64>()?.first().copied().unwrap_or(0.0) as u64;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_nn::{Module, Optimizer};

    fn build(varmap: &VarMap, seed: u64) -> (candle_nn::Linear, Tensor) {
        let vb = seeded_var_builder(varmap, seed, DType::F32, &Device::Cpu);
        let lin = candle_nn::linear(6, 4, vb.pp("lin")).unwrap();
        let gamma = vb
            .get_with_hints(4, "norm.weight", Init::Const(1.0))
            .unwrap();
        (lin, gamma)
    }

    fn values(t: &Tensor) -> Vec<f32> {
        t.flatten_all().unwrap().to_vec1().unwrap()
    }

    #[test]
    fn every_epoch_is_a_permutation_and_epochs_differ() {
        let a = epoch_permutation(3, 0, 50);
        let b = epoch_permutation(3, 1, 50);
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..50).collect::<Vec<_>>());
        assert_ne!(a, b);
        assert_eq!(a, epoch_permutation(3, 0, 50));
    }

    #[test]
    fn batches_cover_each_example_once_per_epoch_and_replay() {
        let mut order = BatchOrder::new(7);
        let mut seen: Vec<usize> = (0..5)
            .flat_map(|s| order.batch(s, 4, 20))
            .map(|(i, _)| i)
            .collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..20).collect::<Vec<_>>());
        let mut again = BatchOrder::new(7);
        assert_eq!(again.batch(3, 4, 20), order.batch(3, 4, 20));
    }

    #[test]
    fn warmup_then_cosine_to_the_floor() {
        assert!((warmup_cosine(1e-3, 100, 1000, 0.05, 0) - 1e-5).abs() < 1e-12);
        assert!((warmup_cosine(1e-3, 100, 1000, 0.05, 100) - 1e-3).abs() < 1e-12);
        assert!((warmup_cosine(1e-3, 100, 1000, 0.05, 1000) - 0.05e-3).abs() < 1e-12);
        assert!((warmup_cosine(1e-3, 0, 1000, 1.0, 500) - 1e-3).abs() < 1e-12);
    }

    #[test]
    fn seeded_initialisation_is_reproducible_and_honours_the_hints() {
        let (a, ga) = build(&VarMap::new(), 7);
        let (b, _) = build(&VarMap::new(), 7);
        let (c, _) = build(&VarMap::new(), 8);
        assert_eq!(values(a.weight()), values(b.weight()));
        assert_ne!(values(a.weight()), values(c.weight()));
        assert_eq!(values(&ga), vec![1.0; 4]);
        // candle's linear: weight Kaiming-normal over fan-in 6 (std sqrt(2/6) = 0.58),
        // bias uniform within 1/sqrt(6).
        let std = (values(a.weight()).iter().map(|w| w * w).sum::<f32>() / 24.0).sqrt();
        assert!((0.3..0.9).contains(&std), "{std}");
        let bound = 1.0 / 6f32.sqrt();
        assert!(values(a.bias().unwrap()).iter().all(|b| b.abs() <= bound));
    }

    fn problem(varmap: &VarMap) -> (candle_nn::Linear, Tensor, Tensor) {
        let (lin, _) = build(varmap, 3);
        let x = Tensor::from_vec(
            (0..30).map(|i| (i as f32 * 0.37).sin()).collect::<Vec<_>>(),
            (5, 6),
            &Device::Cpu,
        )
        .unwrap();
        let y = Tensor::from_vec(
            (0..20).map(|i| (i as f32 * 0.11).cos()).collect::<Vec<_>>(),
            (5, 4),
            &Device::Cpu,
        )
        .unwrap();
        (lin, x, y)
    }

    fn loss(lin: &candle_nn::Linear, x: &Tensor, y: &Tensor) -> Tensor {
        lin.forward(x)
            .unwrap()
            .sub(y)
            .unwrap()
            .sqr()
            .unwrap()
            .mean_all()
            .unwrap()
    }

    const PARAMS: ParamsAdamW = ParamsAdamW {
        lr: 0.05,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
        weight_decay: 0.01,
    };

    #[test]
    fn matches_candles_adamw() {
        let (va, vb) = (VarMap::new(), VarMap::new());
        let (la, x, y) = problem(&va);
        let (lb, _, _) = problem(&vb);
        let mut ours = AdamW::new(&va, PARAMS).unwrap();
        let mut theirs = candle_nn::AdamW::new(vb.all_vars(), PARAMS).unwrap();
        for _ in 0..5 {
            ours.backward_step(&loss(&la, &x, &y)).unwrap();
            theirs.backward_step(&loss(&lb, &x, &y)).unwrap();
        }
        let d: f32 = values(la.weight())
            .iter()
            .zip(values(lb.weight()))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(d < 1e-6, "{d}");
    }

    #[test]
    fn a_resumed_run_continues_exactly() {
        let dir = tempfile::tempdir().unwrap();
        // Uninterrupted: 6 steps.
        let v1 = VarMap::new();
        let (l1, x, y) = problem(&v1);
        let mut o1 = AdamW::new(&v1, PARAMS).unwrap();
        for _ in 0..6 {
            o1.backward_step(&loss(&l1, &x, &y)).unwrap();
        }
        // Interrupted after 3 steps: weights and optimiser state saved ...
        let v2 = VarMap::new();
        let (l2, _, _) = problem(&v2);
        let mut o2 = AdamW::new(&v2, PARAMS).unwrap();
        for _ in 0..3 {
            o2.backward_step(&loss(&l2, &x, &y)).unwrap();
        }
        v2.save(dir.path().join("w.safetensors")).unwrap();
        o2.save_state(&dir.path().join("opt.safetensors")).unwrap();
        // ... and restored into a fresh process's objects.
        let mut v3 = VarMap::new();
        let (l3, _, _) = problem(&v3);
        v3.load(dir.path().join("w.safetensors")).unwrap();
        let mut o3 = AdamW::new(&v3, PARAMS).unwrap();
        o3.load_state(&dir.path().join("opt.safetensors")).unwrap();
        assert_eq!(o3.steps(), 3);
        for _ in 0..3 {
            o3.backward_step(&loss(&l3, &x, &y)).unwrap();
        }
        assert_eq!(values(l1.weight()), values(l3.weight()));
        assert_eq!(values(l1.bias().unwrap()), values(l3.bias().unwrap()));
        let err = o3
            .load_state(&dir.path().join("w.safetensors"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("m.lin.bias") && err.contains("missing"),
            "{err}"
        );
    }
}
