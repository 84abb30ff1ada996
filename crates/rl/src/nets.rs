//! Networks as candle modules in the candle-nn style: a `Config`, `new(cfg, vb)`, `impl Module`;
//! tensor names follow the fields (`pi.l0.weight`, `pi.out.bias`).

use candle_core::{Module, Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear};

use crate::ops::{Act, bias_act};
use serde::{Deserialize, Serialize};

/// Hidden-layer nonlinearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// tanh (SB3's PPO default).
    Tanh,
    /// max(0, x) (SB3's SAC default).
    Relu,
    /// max(0.01·x, x).
    LeakyRelu,
}

impl Activation {
    fn act(self) -> Act {
        match self {
            Self::Tanh => Act::Tanh,
            Self::Relu => Act::Relu,
            Self::LeakyRelu => Act::LeakyRelu,
        }
    }
}

/// act(x·Wᵀ + b) of a candle-nn `Linear`: the matmul in candle, bias and activation fused
/// ([`bias_act`]).
fn layer(l: &Linear, x: &Tensor, act: Act) -> Result<Tensor> {
    let z = x.matmul(&l.weight().t()?)?;
    match l.bias() {
        Some(b) => bias_act(&z, b, act),
        None => bias_act(
            &z,
            &Tensor::zeros(l.weight().dim(0)?, z.dtype(), z.device())?,
            act,
        ),
    }
}

/// A multilayer perceptron.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpConfig {
    /// Input width.
    pub input: usize,
    /// Hidden widths, in order.
    pub hidden: Vec<usize>,
    /// Output width (a linear layer, no activation).
    pub output: usize,
    /// Nonlinearity after every hidden layer.
    pub activation: Activation,
}

/// `out(act(l_{k}(… act(l0(x)))))`; layers are named `l0`, `l1`, …, `out`.
#[derive(Debug, Clone)]
pub struct Mlp {
    hidden: Vec<Linear>,
    out: Linear,
    activation: Activation,
}

impl Mlp {
    /// The layers under `vb` (created or looked up by name).
    pub fn new(cfg: &MlpConfig, vb: VarBuilder) -> Result<Self> {
        let mut hidden = Vec::with_capacity(cfg.hidden.len());
        let mut width = cfg.input;
        for (i, &h) in cfg.hidden.iter().enumerate() {
            hidden.push(linear(width, h, vb.pp(format!("l{i}")))?);
            width = h;
        }
        let out = linear(width, cfg.output, vb.pp("out"))?;
        Ok(Self {
            hidden,
            out,
            activation: cfg.activation,
        })
    }

    /// The same layers with weights cut from the autograd graph: gradients flow to the input
    /// only (SAC's actor loss needs ∂Q/∂a, not ∂Q/∂θ_Q).
    pub fn detached(&self) -> Self {
        let cut = |l: &Linear| Linear::new(l.weight().detach(), l.bias().map(|b| b.detach()));
        Self {
            hidden: self.hidden.iter().map(cut).collect(),
            out: cut(&self.out),
            activation: self.activation,
        }
    }
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut x = x.clone();
        for l in &self.hidden {
            x = layer(l, &x, self.activation.act())?;
        }
        layer(&self.out, &x, Act::Identity)
    }
}
