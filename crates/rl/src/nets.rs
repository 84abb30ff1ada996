//! Networks as candle modules in the candle-nn style: a `Config`, `new(cfg, vb)`, `impl Module`;
//! tensor names follow the fields (`pi.l0.weight`, `pi.out.bias`).

use candle_core::{Module, Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear};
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
    fn apply(self, x: &Tensor) -> Result<Tensor> {
        match self {
            Self::Tanh => x.tanh(),
            Self::Relu => x.relu(),
            Self::LeakyRelu => candle_nn::ops::leaky_relu(x, 0.01),
        }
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
            x = self.activation.apply(&l.forward(&x)?)?;
        }
        self.out.forward(&x)
    }
}
