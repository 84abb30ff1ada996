//! Fused CPU kernels where candle's generic path dominated a training step:
//!
//! - tanh: candle evaluates it with libm's `tanhf` per element and its derivative as four
//!   separate tensor operations; with SB3's 64-wide tanh MLPs that was ~40 % of a PPO
//!   iteration (`perf`, bench/notes/learning.md). Here it is a rational approximation ([`tanh_f32`]).
//! - bias + activation of a linear layer ([`bias_act`]): y = act(z + b) in one pass, and in
//!   the backward pass ∂z = g·act′ and ∂b = Σ_rows ∂z in one more — where candle broadcasts
//!   the bias, adds, activates, and backward compares, casts, multiplies and reduces over the
//!   batch with strided loads, each a new tensor.

use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};

/// tanh(x) to within 5·10⁻⁷ absolute (a few f32 ulps): x·P(x²)/Q(x²) with x clamped to ±7.905 (beyond which
/// tanh rounds to ±1 in f32) — the degree-13/6 minimax rational of Eigen's
/// `generic_fast_tanh_float`; |x| < 4·10⁻⁴ returns x.
#[inline]
pub fn tanh_f32(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    const A: [f32; 7] = [
        4.893_524_6e-3,
        6.372_619e-4,
        1.485_722_4e-5,
        5.122_297e-8,
        -8.604_672e-11,
        2.000_188e-13,
        -2.760_768_5e-16,
    ];
    const B: [f32; 4] = [4.893_525e-3, 2.268_434_6e-3, 1.185_347e-4, 1.198_258_4e-6];
    let c = x.clamp(-CLAMP, CLAMP);
    let x2 = c * c;
    let p = A[6];
    let p = p * x2 + A[5];
    let p = p * x2 + A[4];
    let p = p * x2 + A[3];
    let p = p * x2 + A[2];
    let p = p * x2 + A[1];
    let p = (p * x2 + A[0]) * c;
    let q = ((B[3] * x2 + B[2]) * x2 + B[1]) * x2 + B[0];
    if x.abs() < 4e-4 { x } else { p / q }
}

fn contiguous<'a>(s: &'a CpuStorage, l: &Layout, op: &'static str) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else {
        candle_core::bail!("{op}: f32 only")
    };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => candle_core::bail!("{op}: contiguous tensors only"),
    }
}

/// The nonlinearity of [`bias_act`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Act {
    /// y = z + b.
    Identity,
    /// max(0, ·).
    Relu,
    /// max(0.01·, ·).
    LeakyRelu,
    /// tanh, by [`tanh_f32`].
    Tanh,
}

struct BiasAct(Act);

impl CustomOp2 for BiasAct {
    fn name(&self) -> &'static str {
        "bias-act"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (z, b) = (
            contiguous(s1, l1, self.name())?,
            contiguous(s2, l2, self.name())?,
        );
        let n = b.len();
        if n == 0 || z.len() % n != 0 || l1.dims().last() != Some(&n) {
            candle_core::bail!(
                "bias-act: z {:?} and bias {:?} do not fit",
                l1.dims(),
                l2.dims()
            );
        }
        let mut y = vec![0.0f32; z.len()];
        // One monomorphic loop per activation, so each vectorises.
        fn rows(z: &[f32], b: &[f32], y: &mut [f32], f: impl Fn(f32) -> f32) {
            for (zr, yr) in z.chunks_exact(b.len()).zip(y.chunks_exact_mut(b.len())) {
                for ((y, &z), &b) in yr.iter_mut().zip(zr).zip(b) {
                    *y = f(z + b);
                }
            }
        }
        match self.0 {
            Act::Identity => rows(z, b, &mut y, |v| v),
            Act::Relu => rows(z, b, &mut y, |v| v.max(0.0)),
            Act::LeakyRelu => rows(z, b, &mut y, |v| if v > 0.0 { v } else { 0.01 * v }),
            Act::Tanh => rows(z, b, &mut y, tanh_f32),
        }
        Ok((CpuStorage::F32(y), l1.shape().clone()))
    }

    /// ∂z = g·act′ (act′ from the output y, which every activation here allows), ∂b = Σ_rows ∂z.
    fn bwd(
        &self,
        _z: &Tensor,
        b: &Tensor,
        y: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let n = b.elem_count();
        let (grad, y) = (grad.contiguous()?, y.contiguous()?);
        let mut dz = vec![0.0f32; grad.elem_count()];
        fn chain(g: &[f32], y: &[f32], dz: &mut [f32], df: impl Fn(f32) -> f32) {
            for ((d, &g), &y) in dz.iter_mut().zip(g).zip(y) {
                *d = g * df(y);
            }
        }
        with_f32(&grad, |g| {
            with_f32(&y, |y| {
                match self.0 {
                    Act::Identity => dz.copy_from_slice(g),
                    Act::Relu => chain(g, y, &mut dz, |y| if y > 0.0 { 1.0 } else { 0.0 }),
                    Act::LeakyRelu => chain(g, y, &mut dz, |y| if y > 0.0 { 1.0 } else { 0.01 }),
                    Act::Tanh => chain(g, y, &mut dz, |y| 1.0 - y * y),
                }
                Ok(())
            })
        })?;
        // Column sums of ∂z, row after row (contiguous, vectorised).
        let mut db = vec![0.0f32; n];
        for row in dz.chunks_exact(n) {
            db.iter_mut().zip(row).for_each(|(d, &v)| *d += v);
        }
        let dz = Tensor::from_vec(dz, grad.shape(), grad.device())?;
        let db = Tensor::from_vec(db, b.shape(), b.device())?;
        Ok((Some(dz), Some(db)))
    }
}

/// Runs `f` on the values of a contiguous f32 CPU tensor, without copying them out.
fn with_f32<T>(t: &Tensor, f: impl FnOnce(&[f32]) -> Result<T>) -> Result<T> {
    let (storage, layout) = t.storage_and_layout();
    match &*storage {
        candle_core::Storage::Cpu(s) => f(contiguous(s, layout, "bias-act")?),
        _ => candle_core::bail!("bias-act: CPU tensors only"),
    }
}

/// act(z + b) with `b` broadcast over the rows of `z` (`[.., n]` and `[n]`), differentiable in
/// both (f32, CPU).
pub fn bias_act(z: &Tensor, b: &Tensor, act: Act) -> Result<Tensor> {
    z.contiguous()?.apply_op2(&b.contiguous()?, BiasAct(act))
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    #[test]
    fn matches_tanh_everywhere() {
        let mut worst = 0.0f64;
        for i in -200_000..=200_000 {
            let x = i as f32 * 5e-5 * (1.0 + (i as f32).abs() * 1e-5);
            worst = worst.max((tanh_f32(x) as f64 - (x as f64).tanh()).abs());
        }
        assert!(worst < 5e-7, "worst error {worst}");
        // Saturated, and never past ±1 (a squashed action must stay in the box).
        assert!((tanh_f32(100.0) - 1.0).abs() < 1e-7 && tanh_f32(100.0) <= 1.0);
        assert!((tanh_f32(-100.0) + 1.0).abs() < 1e-7 && tanh_f32(-100.0) >= -1.0);
    }

    #[test]
    fn bias_act_gradients_match_finite_differences() {
        let dev = Device::Cpu;
        let zs: Vec<f32> = (0..12).map(|i| (i as f32 * 0.77).sin() * 2.0).collect();
        let bs = [0.3f32, -0.5, 0.1];
        let w: Vec<f32> = (0..12).map(|i| (i as f32 * 1.3).cos()).collect();
        for act in [Act::Identity, Act::Relu, Act::LeakyRelu, Act::Tanh] {
            let z = Var::from_tensor(&Tensor::from_slice(&zs, (4, 3), &dev).unwrap()).unwrap();
            let b = Var::from_tensor(&Tensor::new(&bs, &dev).unwrap()).unwrap();
            let wt = Tensor::from_slice(&w, (4, 3), &dev).unwrap();
            let y = bias_act(z.as_tensor(), b.as_tensor(), act).unwrap();
            let g = (y * &wt).unwrap().sum_all().unwrap().backward().unwrap();
            let (gz, gb) = (
                g.get(&z).unwrap().to_vec2::<f32>().unwrap(),
                g.get(&b).unwrap().to_vec1::<f32>().unwrap(),
            );
            let f = |v: f64| match act {
                Act::Identity => v,
                Act::Relu => v.max(0.0),
                Act::LeakyRelu => {
                    if v > 0.0 {
                        v
                    } else {
                        0.01 * v
                    }
                }
                Act::Tanh => v.tanh(),
            };
            let h = 1e-3;
            let mut fd_b = [0.0f64; 3];
            for r in 0..4 {
                for c in 0..3 {
                    let v = zs[r * 3 + c] as f64 + bs[c] as f64;
                    let d = (f(v + h) - f(v - h)) / (2.0 * h) * w[r * 3 + c] as f64;
                    fd_b[c] += d;
                    assert!(
                        (gz[r][c] as f64 - d).abs() < 1e-3,
                        "{act:?} z[{r}][{c}]: {} vs {d}",
                        gz[r][c]
                    );
                }
            }
            for c in 0..3 {
                assert!((gb[c] as f64 - fd_b[c]).abs() < 1e-3, "{act:?} b[{c}]");
            }
        }
    }
}
