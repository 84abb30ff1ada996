//! Adam (Kingma & Ba 2015, PyTorch's update rule) with its moments exposed, so a checkpoint
//! can hold the optimiser state and a resumed run continues exactly; and global-norm gradient
//! clipping.

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};

/// Adam over named variables. The update runs on host vectors in one fused pass per variable
/// (candle's CPU elementwise ops, one tensor per operation, made Adam a third of a SAC step).
pub struct Adam {
    vars: Vec<(String, Var)>,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    step: u64,
    /// Learning rate α (may change between steps: linear decay).
    pub lr: f64,
    /// Each variable's step size as a multiple of α (1 unless [`Adam::scale_lr`] set it).
    lr_scale: Vec<f64>,
    beta1: f64,
    beta2: f64,
    eps: f64,
}

impl Adam {
    /// β = (0.9, 0.999); `eps` is 1e-8 in PyTorch, 1e-5 in SB3's PPO.
    pub fn new(vars: Vec<(String, Var)>, lr: f64, eps: f64) -> Result<Self> {
        let m: Vec<Vec<f32>> = vars
            .iter()
            .map(|(_, v)| vec![0.0; v.elem_count()])
            .collect();
        Ok(Self {
            v: m.clone(),
            lr_scale: vec![1.0; vars.len()],
            m,
            vars,
            step: 0,
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps,
        })
    }

    /// Steps the variables whose names `pick` accepts at `factor`·α instead of α (one
    /// optimiser, one step count and one checkpoint layout for two rates).
    pub fn scale_lr(mut self, pick: impl Fn(&str) -> bool, factor: f64) -> Self {
        for ((name, _), scale) in self.vars.iter().zip(&mut self.lr_scale) {
            if pick(name) {
                *scale = factor;
            }
        }
        self
    }

    /// The variables, in update order.
    pub fn vars(&self) -> impl Iterator<Item = &Var> + Clone {
        self.vars.iter().map(|(_, v)| v)
    }

    /// The variables' names, in update order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.vars.iter().map(|(n, _)| n.as_str())
    }

    /// One update: m ← β₁m + (1−β₁)g, v ← β₂v + (1−β₂)g², θ ← θ − α·m̂/(√v̂ + ε) with the bias
    /// corrections m̂ = m/(1−β₁ᵗ), v̂ = v/(1−β₂ᵗ) (PyTorch's order of operations, in f32).
    /// Variables without a gradient are left alone.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.step += 1;
        let t = self.step as i32;
        let (c1, c2) = (1.0 - self.beta1.powi(t), 1.0 - self.beta2.powi(t));
        let (b1, b2) = (self.beta1 as f32, self.beta2 as f32);
        let step_size = (self.lr / c1) as f32;
        let c2_sqrt = c2.sqrt() as f32;
        let eps = self.eps as f32;
        for (i, (_, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var) else { continue };
            let step_size = step_size * self.lr_scale[i] as f32;
            let g = g.flatten_all()?.to_vec1::<f32>()?;
            let mut p = var.as_tensor().flatten_all()?.to_vec1::<f32>()?;
            let (m, v) = (&mut self.m[i], &mut self.v[i]);
            for (((p, &g), m), v) in p.iter_mut().zip(&g).zip(m.iter_mut()).zip(v.iter_mut()) {
                *m = b1 * *m + (1.0 - b1) * g;
                *v = b2 * *v + (1.0 - b2) * g * g;
                *p -= step_size * *m / (v.sqrt() / c2_sqrt + eps);
            }
            var.set(&Tensor::from_vec(p, var.shape(), var.device())?)?;
        }
        Ok(())
    }

    /// The state as named tensors (`{prefix}.m.{var}`, `{prefix}.v.{var}`, `{prefix}.step`).
    pub fn state(&self, prefix: &str) -> Result<Vec<(String, Tensor)>> {
        let mut out = Vec::with_capacity(2 * self.vars.len() + 1);
        for (i, (name, var)) in self.vars.iter().enumerate() {
            for (kind, data) in [("m", &self.m[i]), ("v", &self.v[i])] {
                let t = Tensor::from_slice(data, var.shape(), var.device())?;
                out.push((format!("{prefix}.{kind}.{name}"), t));
            }
        }
        let step = Tensor::new(&[self.step as f64], &candle_core::Device::Cpu)?;
        out.push((format!("{prefix}.step"), step));
        Ok(out)
    }

    /// Restores [`state`](Self::state); every tensor must be present with the variable's shape.
    pub fn load_state(
        &mut self,
        prefix: &str,
        get: &impl Fn(&str) -> Option<Tensor>,
    ) -> std::result::Result<(), String> {
        for (i, (name, var)) in self.vars.iter().enumerate() {
            for (kind, slot) in [("m", &mut self.m[i]), ("v", &mut self.v[i])] {
                let key = format!("{prefix}.{kind}.{name}");
                let t = get(&key).ok_or_else(|| format!("missing tensor {key}"))?;
                if t.dims() != var.dims() {
                    return Err(format!(
                        "{key}: shape {:?}, expected {:?}",
                        t.dims(),
                        var.dims()
                    ));
                }
                *slot = t
                    .flatten_all()
                    .and_then(|t| t.to_vec1::<f32>())
                    .map_err(|e| format!("{key}: {e}"))?;
            }
        }
        let key = format!("{prefix}.step");
        let step = get(&key).ok_or_else(|| format!("missing tensor {key}"))?;
        self.step = step
            .to_vec1::<f64>()
            .map_err(|e| format!("{key}: {e}"))?
            .first()
            .copied()
            .unwrap_or(0.0) as u64;
        Ok(())
    }
}

/// Each variable's squared gradient norm, in the order of `vars` (0 without a gradient).
pub fn grad_sq_norms<'a>(
    grads: &GradStore,
    vars: impl Iterator<Item = &'a Var>,
) -> Result<Vec<f64>> {
    vars.map(|v| match grads.get(v) {
        Some(g) => Ok(g.sqr()?.sum_all()?.to_scalar::<f32>()? as f64),
        None => Ok(0.0),
    })
    .collect()
}

/// Scales the gradients of `vars`, whose joint L2 norm is `norm` (√ of the sum of
/// [`grad_sq_norms`]), so it is at most `max_norm` (PyTorch's `clip_grad_norm_`: factor
/// max_norm/(norm + 1e-6) when below 1).
pub fn scale_to_norm<'a>(
    grads: &mut GradStore,
    vars: impl Iterator<Item = &'a Var>,
    norm: f64,
    max_norm: f64,
) -> Result<()> {
    let scale = max_norm / (norm + 1e-6);
    if scale < 1.0 {
        for v in vars {
            if let Some(g) = grads.remove(v) {
                grads.insert(v, (g * scale)?);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn first_adam_step_moves_by_lr_times_sign() {
        // With bias correction the first step is −α·g/(|g| + ε) ≈ −α·sign(g).
        let x = Var::from_tensor(&Tensor::new(&[1.0f32, -2.0], &Device::Cpu).unwrap()).unwrap();
        let mut opt = Adam::new(vec![("x".into(), x.clone())], 0.1, 1e-8).unwrap();
        let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
        opt.step(&loss.backward().unwrap()).unwrap();
        let v = x.as_tensor().to_vec1::<f32>().unwrap();
        assert!(
            (v[0] - 0.9).abs() < 1e-6 && (v[1] + 1.9).abs() < 1e-6,
            "{v:?}"
        );
    }

    #[test]
    fn a_scaled_variable_steps_at_its_multiple_of_lr() {
        let var = |v: f32| Var::from_tensor(&Tensor::new(&[v], &Device::Cpu).unwrap()).unwrap();
        let (a, b) = (var(1.0), var(1.0));
        let vars = vec![("pi.w".into(), a.clone()), ("vf.w".into(), b.clone())];
        let mut opt = Adam::new(vars, 0.01, 1e-8)
            .unwrap()
            .scale_lr(|n| n.starts_with("vf."), 30.0);
        let loss = (a.as_tensor() + b.as_tensor()).unwrap().sum_all().unwrap();
        opt.step(&loss.backward().unwrap()).unwrap();
        let moved = |v: &Var| 1.0 - v.as_tensor().to_vec1::<f32>().unwrap()[0];
        assert!((moved(&a) - 0.01).abs() < 1e-6, "{}", moved(&a));
        assert!((moved(&b) - 0.3).abs() < 1e-5, "{}", moved(&b));
    }

    #[test]
    fn clipping_caps_the_joint_norm() {
        let x = Var::from_tensor(&Tensor::new(&[3.0f32, 4.0], &Device::Cpu).unwrap()).unwrap();
        let loss = x.as_tensor().sum_all().unwrap().affine(10.0, 0.0).unwrap();
        let mut g = loss.backward().unwrap();
        // ∇ = (10, 10), norm 14.142.
        let sq = grad_sq_norms(&g, [x.clone()].iter()).unwrap();
        let norm = sq.iter().sum::<f64>().sqrt();
        assert!((norm - 200f64.sqrt()).abs() < 1e-4);
        scale_to_norm(&mut g, [x.clone()].iter(), norm, 1.0).unwrap();
        let clipped = g.get(&x).unwrap().to_vec1::<f32>().unwrap();
        let n = (clipped[0].powi(2) + clipped[1].powi(2)).sqrt();
        assert!((n - 1.0).abs() < 1e-5, "{n}");
    }
}
