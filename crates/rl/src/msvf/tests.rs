//! Unit tests of the MSVF: Jacobian, solve, gradients, chart, centre, rates.

use super::*;
use candle_nn::VarMap;

/// The small networks of the tests.
fn small() -> MsvfConfig {
    MsvfConfig {
        ode_hidden: vec![16, 16],
        scale_hidden: vec![8],
        euler_steps: 6,
        ..MsvfConfig::default()
    }
}

/// The same, reading positions in 2 cm and rotations in 0.1 rad.
fn small_scaled() -> MsvfConfig {
    MsvfConfig {
        position_scale_m: 0.02,
        rotation_scale_rad: 0.1,
        ..small()
    }
}

/// A small MSVF in f64 with non-trivial weights (finite differences need f64).
fn msvf(dim: usize, seed: u64) -> (VarMap, Msvf) {
    msvf_with(&small(), dim, seed)
}

/// As [`msvf`] with `cfg`; the same seed gives the same weights whatever the scales.
fn msvf_with(cfg: &MsvfConfig, dim: usize, seed: u64) -> (VarMap, Msvf) {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F64, &Device::Cpu);
    let m = Msvf::new(cfg, dim, vb).unwrap();
    // Overwrite candle's thread-RNG init with seeded values of a useful size.
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
    let data = varmap.data().lock().unwrap();
    let mut names: Vec<_> = data.keys().cloned().collect();
    names.sort();
    for name in names {
        let v = &data[&name];
        let n = v.elem_count();
        let vals: Vec<f64> = (0..n)
            .map(|_| rand::Rng::random_range(&mut rng, -0.5..0.5))
            .collect();
        v.set(&Tensor::from_vec(vals, v.dims(), &Device::Cpu).unwrap())
            .unwrap();
    }
    drop(data);
    (varmap, m)
}

/// max |a − b| over all elements (f64).
fn max_abs_diff(a: &Tensor, b: &Tensor) -> f64 {
    (a - b)
        .unwrap()
        .abs()
        .unwrap()
        .max_all()
        .unwrap()
        .to_scalar::<f64>()
        .unwrap()
}

fn point(dim: usize) -> Tensor {
    let v: Vec<f64> = (0..dim).map(|i| 0.1 * (i as f64 + 1.0) - 0.25).collect();
    Tensor::from_vec(v, (1, dim), &Device::Cpu).unwrap()
}

#[test]
fn the_jacobian_matches_finite_differences_of_the_flow() {
    for (dim, cfg) in [
        (3, small()),
        (6, small()),
        (3, small_scaled()),
        (6, small_scaled()),
    ] {
        let (_vm, m) = msvf_with(&cfg, dim, 1);
        let x = point(dim);
        let (_, jac) = m.flow_with_jacobian(&x).unwrap();
        let jac: Vec<Vec<f64>> = jac.squeeze(0).unwrap().to_vec2().unwrap();
        let eps = 1e-6;
        for j in 0..dim {
            let mut dx = vec![0.0; dim];
            dx[j] = eps;
            let dx = Tensor::from_vec(dx, (1, dim), &Device::Cpu).unwrap();
            let plus: Vec<f64> = m
                .flow(&(&x + &dx).unwrap())
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap();
            let minus: Vec<f64> = m
                .flow(&(&x - &dx).unwrap())
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap();
            for i in 0..dim {
                let fd = (plus[i] - minus[i]) / (2.0 * eps);
                assert!(
                    (fd - jac[i][j]).abs() < 1e-6 * jac[i][j].abs().max(1.0),
                    "d={dim} J[{i}][{j}] {} vs fd {fd}",
                    jac[i][j]
                );
            }
        }
    }
}

#[test]
fn the_chart_scale_is_a_change_of_coordinates() {
    // Same weights: F with scales D at x̂ is F with scales 1 at D⁻¹·x̂, and its step Δx̂
    // is D times the unscaled one's there.
    for dim in [3, 6] {
        let (_a, plain) = msvf(dim, 3);
        let (_b, scaled) = msvf_with(&small_scaled(), dim, 3);
        let positions = if dim == 3 { 2 } else { 3 };
        let scale: Vec<f64> = (0..dim)
            .map(|i| if i < positions { 0.02 } else { 0.1 })
            .collect();
        let scale = Tensor::from_vec(scale, dim, &Device::Cpu).unwrap();
        let x = Tensor::cat(&[point(dim), (point(dim) * -0.3).unwrap()], 0).unwrap();
        let u = x.broadcast_div(&scale).unwrap();
        let (s, p) = (scaled.forward(&x).unwrap(), plain.forward(&u).unwrap());
        let close = |a: &Tensor, b: &Tensor, what: &str| {
            let a: Vec<f64> = a.flatten_all().unwrap().to_vec1().unwrap();
            let b: Vec<f64> = b.flatten_all().unwrap().to_vec1().unwrap();
            for (a, b) in a.iter().zip(&b) {
                assert!(
                    (a - b).abs() < 1e-12 * b.abs().max(1.0),
                    "d={dim} {what}: {a} vs {b}"
                );
            }
        };
        close(&s.z, &p.z, "z");
        close(&s.scale, &p.scale, "s");
        close(&s.delta, &p.delta.broadcast_mul(&scale).unwrap(), "Δx̂");
        close(&scaled.flow(&x).unwrap(), &p.z, "flow");
    }
}

#[test]
fn the_exact_center_maps_the_goal_to_zero_and_keeps_the_jacobian() {
    // Same weights: "exact" is "loss" shifted by F(0), with the same Jacobian, and its
    // goal is a fixed point with no loss at all; its gradients still match finite
    // differences (the shift is differentiated too).
    let exact = MsvfConfig {
        fix_center: FixCenter::Exact,
        ..small_scaled()
    };
    for dim in [3, 6] {
        let (_a, loss) = msvf_with(&small_scaled(), dim, 5);
        let (_b, shifted) = msvf_with(&exact, dim, 5);
        let zero = Tensor::zeros((1, dim), DType::F64, &Device::Cpu).unwrap();
        let f0: Vec<f64> = loss
            .flow(&zero)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        assert!(
            f0.iter().any(|v| v.abs() > 1e-3),
            "F(0) is already 0: {f0:?}"
        );
        let at_goal = shifted.forward(&zero).unwrap();
        let z0: Vec<f64> = at_goal.z.flatten_all().unwrap().to_vec1().unwrap();
        let d0: Vec<f64> = at_goal.delta.flatten_all().unwrap().to_vec1().unwrap();
        assert!(
            z0.iter().chain(&d0).all(|v| *v == 0.0),
            "z(0) {z0:?}, Δx̂(0) {d0:?}"
        );
        let x = Tensor::cat(&[point(dim), (point(dim) * -0.3).unwrap()], 0).unwrap();
        let (zl, jl) = loss.flow_with_jacobian(&x).unwrap();
        let (ze, je) = shifted.flow_with_jacobian(&x).unwrap();
        let f0 = Tensor::from_vec(f0, (1, dim), &Device::Cpu).unwrap();
        assert!(max_abs_diff(&ze, &zl.broadcast_sub(&f0).unwrap()) < 1e-12);
        assert!(max_abs_diff(&je, &jl) == 0.0);
        let tiny = shifted
            .fix_center_loss()
            .unwrap()
            .to_scalar::<f64>()
            .unwrap();
        assert_eq!(
            tiny,
            exact.fcl_alpha.ln(),
            "L_FCL of an exact centre is log α"
        );
    }
}

/// S_ψ starts at the configured scale over the whole allowed range: softplus of the
/// initial bias gives it back (once overflowed to ∞ above ~709, so s was NaN).
#[test]
fn the_initial_scale_bias_inverts_softplus_over_the_allowed_range() {
    for y in [1e-6, 0.4, 1.0, 10.0, 40.0, 1000.0] {
        let cfg = MsvfConfig {
            initial_scale: y,
            ..small()
        };
        let (_, m) = msvf_with(&cfg, 3, 0);
        let b = m.initial_scale_bias();
        let back = b.max(0.0) + (-b.abs()).exp().ln_1p();
        assert!(
            b.is_finite() && (back - y).abs() <= 1e-9 * y.max(1.0),
            "{y}: {b} → {back}"
        );
    }
}

#[test]
fn the_solve_inverts_the_jacobian() {
    let (_vm, m) = msvf(6, 2);
    let x = Tensor::cat(&[point(6), (point(6) * -0.5).unwrap()], 0).unwrap();
    let (_, jac) = m.flow_with_jacobian(&x).unwrap();
    let b = Tensor::from_vec(
        (0..12).map(|i| i as f64 * 0.1 - 0.5).collect::<Vec<_>>(),
        (2, 6),
        &Device::Cpu,
    )
    .unwrap();
    let v = batched_solve(&jac, &b).unwrap();
    let back = jac
        .matmul(&v.unsqueeze(2).unwrap())
        .unwrap()
        .squeeze(2)
        .unwrap();
    let err = max_abs_diff(&back, &b);
    assert!(err < 1e-10, "J·J⁻¹b − b = {err}");
}

/// ∂L/∂θ by autodiff through the Euler solve, the Jacobian and its inverse agrees with
/// central differences, for a loss on the policy output Δx̂ and on L_FCL, with either way of
/// fixing the centre.
#[test]
fn gradients_flow_through_the_ode_the_jacobian_and_its_inverse() {
    let mut checked = 0;
    let exact = MsvfConfig {
        fix_center: FixCenter::Exact,
        ..small()
    };
    let learned = MsvfConfig {
        latent_rates: LatentRates::Learned,
        ..exact.clone()
    };
    for cfg in [small(), exact, learned] {
        let (vm, m) = msvf_with(&cfg, 3, 3);
        let x = Tensor::cat(&[point(3), (point(3) * 0.3).unwrap()], 0).unwrap();
        let target = Tensor::from_vec(
            vec![0.01, -0.02, 0.03, 0.0, 0.01, -0.01],
            (2, 3),
            &Device::Cpu,
        )
        .unwrap();
        let loss = |m: &Msvf| -> Tensor {
            let out = m.forward(&x).unwrap();
            let l = (out.delta - &target)
                .unwrap()
                .sqr()
                .unwrap()
                .sum_all()
                .unwrap();
            (l + (m.fix_center_loss().unwrap() * 0.1).unwrap()).unwrap()
        };
        let grads = loss(&m).backward().unwrap();
        let data = vm.data().lock().unwrap();
        let rate = (cfg.latent_rates == LatentRates::Learned).then_some("rate");
        for name in [
            "ode.l0.weight",
            "ode.l1.bias",
            "ode.out.weight",
            "scale.l0.weight",
            "scale.out.bias",
        ]
        .into_iter()
        .chain(rate)
        {
            let var = &data[name];
            let g: Vec<f64> = grads
                .get(var)
                .unwrap_or_else(|| panic!("no gradient for {name}"))
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap();
            let orig: Vec<f64> = var.flatten_all().unwrap().to_vec1().unwrap();
            for idx in [0, orig.len() / 2, orig.len() - 1] {
                let eps = 1e-6;
                let at = |delta: f64| {
                    let mut v = orig.clone();
                    v[idx] += delta;
                    var.set(&Tensor::from_vec(v, var.dims(), &Device::Cpu).unwrap())
                        .unwrap();
                    loss(&m).to_scalar::<f64>().unwrap()
                };
                let fd = (at(eps) - at(-eps)) / (2.0 * eps);
                at(0.0);
                let tol = 1e-5 * (1.0 + fd.abs());
                assert!(
                    (fd - g[idx]).abs() < tol,
                    "{name}[{idx}]: autodiff {} vs fd {fd}",
                    g[idx]
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 2 * 15 + 18);
}

#[test]
fn the_goal_is_a_fixed_point_once_the_center_is_fixed() {
    // With F(0) = 0 exactly (H ≡ 0: zero output layer) the field at the goal is zero and
    // every step moves z toward 0 without passing it.
    let (vm, m) = msvf(3, 4);
    {
        let data = vm.data().lock().unwrap();
        for n in ["ode.out.weight", "ode.out.bias"] {
            let v = &data[n];
            v.set(&v.zeros_like().unwrap()).unwrap();
        }
    }
    let zero = Tensor::zeros((1, 3), DType::F64, &Device::Cpu).unwrap();
    let out = m.forward(&zero).unwrap();
    let d: Vec<f64> = out.delta.flatten_all().unwrap().to_vec1().unwrap();
    assert!(d.iter().all(|v| v.abs() < 1e-12), "{d:?}");
    let x = point(3);
    let out = m.forward(&x).unwrap();
    let z: Vec<f64> = out.z.flatten_all().unwrap().to_vec1().unwrap();
    let dz: Vec<f64> = out
        .jacobian
        .matmul(&out.delta.unsqueeze(2).unwrap())
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    let before: f64 = z.iter().map(|v| v * v).sum::<f64>().sqrt();
    let after: f64 = z
        .iter()
        .zip(&dz)
        .map(|(a, b)| (a + b).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(after < before, "‖z‖ {before} → {after}");
}

#[test]
fn learned_rates_start_as_eq_4_and_shrink_every_latent_component_at_its_own_rate() {
    let learned = MsvfConfig {
        latent_rates: LatentRates::Learned,
        fix_center: FixCenter::Exact,
        ..small_scaled()
    };
    let (vm, m) = msvf_with(&learned, 3, 7);
    let set_rate = |rho: Vec<f64>| {
        let data = vm.data().lock().unwrap();
        let v = &data["rate"];
        v.set(&Tensor::from_vec(rho, 3, &Device::Cpu).unwrap())
            .unwrap();
    };
    // At Λ = I it is eq. 4's field with the same networks (the same variables).
    set_rate(vec![UNIT_RATE_BIAS; 3]);
    let unit = MsvfConfig {
        latent_rates: LatentRates::Unit,
        ..learned.clone()
    };
    let eq4 = Msvf::new(
        &unit,
        3,
        VarBuilder::from_varmap(&vm, DType::F64, &Device::Cpu),
    )
    .unwrap();
    let xs = Tensor::from_vec(
        vec![0.03, 0.08, 0.2, -0.04, 0.12, -0.3, 0.001, 0.002, 0.01],
        (3, 3),
        &Device::Cpu,
    )
    .unwrap();
    let d = max_abs_diff(
        &m.forward(&xs).unwrap().delta,
        &eq4.forward(&xs).unwrap().delta,
    );
    assert!(d < 1e-12, "Λ = I differs from eq. 4 by {d}");
    // Anisotropic rates: λ = softplus(2, −1, 0.5) ≈ (2.13, 0.31, 0.97).
    set_rate(vec![2.0, -1.0, 0.5]);
    let lam = [2.126928, 0.313262, 0.974077];
    let out = m.forward(&xs).unwrap();
    let z: Vec<Vec<f64>> = out.z.to_vec2().unwrap();
    let dz: Vec<Vec<f64>> = out
        .jacobian
        .matmul(&out.delta.unsqueeze(2).unwrap())
        .unwrap()
        .squeeze(2)
        .unwrap()
        .to_vec2()
        .unwrap();
    let s: Vec<Vec<f64>> = out.scale.to_vec2().unwrap();
    for ((z, dz), s) in z.iter().zip(&dz).zip(&s) {
        let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt();
        for i in 0..3 {
            // Δz_i = −z_i·min(1, λ_i·s·Δt/‖z‖): every component shrinks, none past 0.
            let f = (lam[i] * s[0] * learned.dt / norm).min(1.0);
            assert!(
                (dz[i] + z[i] * f).abs() < 1e-6 * z[i].abs().max(1e-9),
                "Δz_{i} {} vs {}",
                dz[i],
                -z[i] * f
            );
            assert!((z[i] + dz[i]).abs() <= z[i].abs());
        }
    }
    // `initial_rates` start ρ where softplus(ρ) is those rates.
    let set = Msvf::new(
        &MsvfConfig {
            initial_rates: Some(vec![2.0, 0.5, 30.0]),
            ..learned.clone()
        },
        3,
        VarBuilder::from_varmap(&VarMap::new(), DType::F64, &Device::Cpu),
    )
    .unwrap();
    for (rho, want) in set.initial_rate_bias().iter().zip([2.0, 0.5, 30.0]) {
        let got = (*rho as f64).exp().ln_1p();
        assert!(
            (got / want - 1.0).abs() < 1e-5,
            "softplus(ρ) {got} ≠ {want}"
        );
    }
    // The goal stays a fixed point.
    let zero = Tensor::zeros((1, 3), DType::F64, &Device::Cpu).unwrap();
    let d: Vec<f64> = m
        .forward(&zero)
        .unwrap()
        .delta
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    assert!(d.iter().all(|v| v.abs() < 1e-12), "{d:?}");
}

#[test]
fn pretraining_on_the_fix_center_loss_drives_f0_to_zero() {
    let (vm, m) = msvf(6, 5);
    let f0_sq = |m: &Msvf| {
        let z = m.flow(&Tensor::zeros((1, 6), DType::F64, &Device::Cpu).unwrap());
        z.unwrap()
            .sqr()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f64>()
            .unwrap()
    };
    let start = f0_sq(&m);
    let vars: Vec<candle_core::Var> = {
        let data = vm.data().lock().unwrap();
        let mut names: Vec<_> = data
            .keys()
            .filter(|n| n.starts_with("ode."))
            .cloned()
            .collect();
        names.sort();
        names.iter().map(|n| data[n].clone()).collect()
    };
    use candle_nn::Optimizer;
    let params = candle_nn::ParamsAdamW {
        lr: 1e-2,
        weight_decay: 0.0,
        ..Default::default()
    };
    let mut opt = candle_nn::AdamW::new(vars, params).unwrap();
    for _ in 0..300 {
        opt.backward_step(&m.fix_center_loss().unwrap()).unwrap();
    }
    let end = f0_sq(&m);
    assert!(end < 1e-3 * start, "‖F(0)‖² {start} → {end}");
}

#[test]
fn the_left_jacobian_maps_chart_steps_to_world_rotations() {
    let w = Vector3::new(0.4, -0.7, 0.2);
    let dw = Vector3::new(1e-6, 2e-6, -1e-6);
    let r0 = nalgebra::Rotation3::from_scaled_axis(w);
    let r1 = nalgebra::Rotation3::from_scaled_axis(w + dw);
    let world = log_so3(&(r1 * r0.inverse()));
    let predicted = so3_left_jacobian(&w) * dw;
    assert!(
        (world - predicted).norm() < 1e-11,
        "{world:?} vs {predicted:?}"
    );
}
