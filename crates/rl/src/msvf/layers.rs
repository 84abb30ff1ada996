//! The MSVF's building blocks: dense and LeakyReLU layers that carry their Jacobian,
//! softplus, and the batched linear solve of J·v = ż.

use candle_core::{D, Result, Tensor};
use candle_nn::VarBuilder;

/// A dense layer's weight `[out, in]` and bias `[out]`.
#[derive(Debug, Clone)]
pub(super) struct Dense {
    pub(super) w: Tensor,
    pub(super) b: Tensor,
}

impl Dense {
    pub(super) fn new(input: usize, output: usize, vb: VarBuilder) -> Result<Self> {
        let bound = 1.0 / (input as f64).sqrt();
        let init = candle_nn::Init::Uniform {
            lo: -bound,
            up: bound,
        };
        Ok(Self {
            w: vb.get_with_hints((output, input), "weight", init)?,
            b: vb.get_with_hints(output, "bias", init)?,
        })
    }

    /// x·Wᵀ + b.
    pub(super) fn forward(&self, x: &Tensor) -> Result<Tensor> {
        x.matmul(&self.w.t()?)?.broadcast_add(&self.b)
    }
}

/// An MLP whose hidden layers are LeakyReLU; [`Self::forward_with_jacobian`] also returns
/// the Jacobian of the output with respect to the first `wrt` inputs.
#[derive(Debug, Clone)]
pub(super) struct LeakyMlp {
    hidden: Vec<Dense>,
    pub(super) out: Dense,
    slope: f64,
}

impl LeakyMlp {
    pub(super) fn new(
        input: usize,
        hidden: &[usize],
        output: usize,
        slope: f64,
        vb: VarBuilder,
    ) -> Result<Self> {
        let mut layers = Vec::with_capacity(hidden.len());
        let mut width = input;
        for (i, &h) in hidden.iter().enumerate() {
            layers.push(Dense::new(width, h, vb.pp(format!("l{i}")))?);
            width = h;
        }
        Ok(Self {
            hidden: layers,
            out: Dense::new(width, output, vb.pp("out"))?,
            slope,
        })
    }

    pub(super) fn leaky(&self, u: &Tensor) -> Result<Tensor> {
        u.maximum(&(u * self.slope)?)
    }

    pub(super) fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut a = x.clone();
        for l in &self.hidden {
            a = self.leaky(&l.forward(&a)?)?;
        }
        self.out.forward(&a)
    }

    /// (output `[B, out]`, ∂output/∂x[:, ..wrt] `[B, out, wrt]`).
    ///
    /// The Jacobian is carried transposed, `[B, wrt, width]`, so each layer is one plain
    /// matmul of `[B·wrt, width]` by Wᵀ (no per-sample copies of W), then the LeakyReLU
    /// slopes broadcast over the `wrt` rows.
    pub(super) fn forward_with_jacobian(&self, x: &Tensor, wrt: usize) -> Result<(Tensor, Tensor)> {
        let b = x.dim(0)?;
        let mut a = x.clone();
        // Jᵀ of the current layer's input with respect to x[..wrt].
        let mut jt: Option<Tensor> = None;
        let through = |jt: &Option<Tensor>, w: &Tensor| -> Result<Tensor> {
            let width = w.dim(0)?;
            match jt {
                None => w
                    .narrow(1, 0, wrt)?
                    .t()?
                    .unsqueeze(0)?
                    .broadcast_as((b, wrt, width))?
                    .contiguous(),
                Some(jt) => {
                    let k = jt.dim(2)?;
                    jt.reshape((b * wrt, k))?
                        .matmul(&w.t()?)?
                        .reshape((b, wrt, width))
                }
            }
        };
        for l in &self.hidden {
            let u = l.forward(&a)?;
            let slope = u.ge(0.0)?.to_dtype(u.dtype())?;
            let slope = ((&slope * (1.0 - self.slope))? + self.slope)?;
            jt = Some(through(&jt, &l.w)?.broadcast_mul(&slope.unsqueeze(1)?)?);
            a = self.leaky(&u)?;
        }
        let y = self.out.forward(&a)?;
        let jac = through(&jt, &self.out.w)?.transpose(1, 2)?.contiguous()?;
        Ok((y, jac))
    }
}

/// softplus(x) = log(1 + eˣ), stable for large |x|.
pub(super) fn softplus(x: &Tensor) -> Result<Tensor> {
    // max(x, 0) + log(1 + e^{−|x|})
    let relu = x.relu()?;
    let tail = (x.abs()?.neg()?.exp()? + 1.0)?.log()?;
    relu + tail
}

/// Solves A·v = b for every batch row by Gauss–Jordan elimination without pivoting
/// (`a` `[B, d, d]`, `b` `[B, d]` → `[B, d]`), in differentiable tensor ops.
pub fn batched_solve(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    let d = a.dim(1)?;
    let aug = Tensor::cat(&[a, &b.unsqueeze(D::Minus1)?], D::Minus1)?;
    let mut rows: Vec<Tensor> = (0..d)
        .map(|i| aug.narrow(1, i, 1)?.squeeze(1))
        .collect::<Result<_>>()?;
    for i in 0..d {
        let pivot = rows[i].narrow(1, i, 1)?;
        let ri = rows[i].broadcast_div(&pivot)?;
        for (r, row) in rows.iter_mut().enumerate() {
            if r != i {
                let f = row.narrow(1, i, 1)?;
                *row = (&*row - ri.broadcast_mul(&f)?)?;
            }
        }
        rows[i] = ri;
    }
    let cols: Vec<Tensor> = rows
        .iter()
        .map(|r| r.narrow(1, d, 1))
        .collect::<Result<_>>()?;
    Tensor::cat(&cols, 1)
}
