//! Seeded weight initialisation. candle draws its initial weights from a thread RNG; for runs
//! that repeat bit for bit every variable is overwritten here, in name order, from our own RNG.

use candle_core::{Result, Tensor};
use candle_nn::VarMap;
use rand::Rng;
use rand_distr::StandardNormal;

/// How one variable starts.
#[derive(Debug, Clone, PartialEq)]
pub enum Init {
    /// An orthogonal matrix times `gain` (Saxe et al. 2014; PyTorch's `orthogonal_`, SB3's
    /// PPO with gains √2 for hidden layers, 0.01 for the policy head, 1 for the value head).
    Orthogonal {
        /// Scale.
        gain: f32,
    },
    /// U(−b, b) with b = 1/√fan_in (PyTorch's `nn.Linear` default, SB3's SAC).
    FanInUniform,
    /// Every value `v`.
    Const(f32),
    /// These values, in order (their number must be the variable's size).
    Values(Vec<f32>),
}

/// Overwrites the variables of `varmap` whose names start with `prefix`, in name order, with
/// `init(name)`; `None` keeps the variable as is.
pub fn reinit(
    varmap: &VarMap,
    prefix: &str,
    rng: &mut impl Rng,
    init: impl Fn(&str) -> Option<Init>,
) -> Result<()> {
    let data = varmap.data().lock().expect("varmap lock");
    let mut names: Vec<&String> = data.keys().filter(|n| n.starts_with(prefix)).collect();
    names.sort();
    for name in names {
        let Some(how) = init(name) else { continue };
        let var = &data[name];
        let dims = var.dims().to_vec();
        let n: usize = dims.iter().product();
        let values = match how {
            Init::Const(v) => vec![v; n],
            Init::Values(v) if v.len() == n => v,
            Init::Values(v) => {
                candle_core::bail!("{name}: {} initial values for {n} entries", v.len())
            }
            Init::FanInUniform => {
                let fan_in = if dims.len() >= 2 {
                    dims[1]
                } else {
                    fan_in_of_bias(&data, name, n)
                };
                let b = 1.0 / (fan_in as f32).sqrt();
                (0..n).map(|_| rng.random_range(-b..b)).collect()
            }
            Init::Orthogonal { gain } => {
                let (rows, cols) = (dims[0], n / dims[0]);
                orthogonal(rows, cols, gain, rng)
            }
        };
        var.set(&Tensor::from_vec(values, dims, var.device())?)?;
    }
    Ok(())
}

/// A bias's fan-in is its layer weight's input width.
fn fan_in_of_bias(
    data: &std::collections::HashMap<String, candle_core::Var>,
    name: &str,
    fallback: usize,
) -> usize {
    name.strip_suffix("bias")
        .and_then(|p| data.get(&format!("{p}weight")))
        .map_or(fallback, |w| w.dims()[1])
}

/// A `rows × cols` matrix with orthonormal rows (rows ≤ cols) or columns (rows > cols), times
/// `gain`: Gram–Schmidt on a Gaussian matrix, which is QR with a positive diagonal of R, the
/// sign convention of PyTorch's `orthogonal_`.
pub fn orthogonal(rows: usize, cols: usize, gain: f32, rng: &mut impl Rng) -> Vec<f32> {
    // Work on the tall orientation: `n` vectors of length `len`, n ≤ len.
    let (n, len) = if rows <= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let mut q: Vec<Vec<f64>> = (0..n)
        .map(|_| {
            (0..len)
                .map(|_| rng.sample::<f64, _>(StandardNormal))
                .collect()
        })
        .collect();
    for i in 0..n {
        for j in 0..i {
            let dot: f64 = q[i].iter().zip(&q[j]).map(|(a, b)| a * b).sum();
            let qj = q[j].clone();
            q[i].iter_mut().zip(&qj).for_each(|(a, b)| *a -= dot * b);
        }
        let norm = q[i].iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-12);
        q[i].iter_mut().for_each(|a| *a /= norm);
    }
    let mut out = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let v = if rows <= cols { q[r][c] } else { q[c][r] };
            out[r * cols + c] = gain * v as f32;
        }
    }
    out
}

/// The variables of `varmap` with their names, sorted by name (a fixed update order).
pub fn named_vars(varmap: &VarMap) -> Vec<(String, candle_core::Var)> {
    let mut vars: Vec<_> = varmap
        .data()
        .lock()
        .expect("varmap lock")
        .iter()
        .map(|(n, v)| (n.clone(), v.clone()))
        .collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    vars
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn orthogonal_is_orthogonal_both_ways() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for (rows, cols) in [(4, 7), (7, 4), (5, 5)] {
            let m = orthogonal(rows, cols, 2.0, &mut rng);
            let k = rows.min(cols);
            // Gram matrix of the short side's vectors = gain²·I.
            for i in 0..k {
                for j in 0..k {
                    let dot: f32 = if rows <= cols {
                        (0..cols).map(|c| m[i * cols + c] * m[j * cols + c]).sum()
                    } else {
                        (0..rows).map(|r| m[r * cols + i] * m[r * cols + j]).sum()
                    };
                    let expect = if i == j { 4.0 } else { 0.0 };
                    assert!((dot - expect).abs() < 1e-4, "{rows}x{cols} ({i},{j}) {dot}");
                }
            }
        }
    }
}
