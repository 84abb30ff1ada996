//! The set-state modules of seed 000 on the singulation env: zero-padding, S3 padding from the
//! env's generator, and DeepSet's permutation invariance.

use actuate_rl::state::{StateConfig, StateEncoder};
use actuate_tasks::TaskKind;
use actuate_tasks::{Env, Observation};
use candle_core::{DType, Device, Module, Tensor};
use candle_nn::{VarBuilder, VarMap};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A singulation env a few steps in, with parcels on the array.
fn env_with_parcels() -> (Box<dyn Env>, Observation) {
    let mut env = TaskKind::Singulation.default_scenario().build(5).unwrap();
    let dim = env.spec().action.dim();
    let mut obs = env.reset(5);
    for _ in 0..15 {
        obs = env.step(&vec![1.0; dim]).unwrap().obs;
    }
    assert!(
        obs.len_items() >= 2,
        "need parcels present, got {}",
        obs.len_items()
    );
    (env, obs)
}

#[test]
fn zero_pad_keeps_the_items_then_zeros() {
    let (env, obs) = env_with_parcels();
    let Observation::Set { item_dim, items } = &obs else {
        panic!("set")
    };
    let k = obs.len_items();
    let enc = StateEncoder::new(&StateConfig::ZeroPad { slots: k + 3 }, env.spec()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut row = Vec::new();
    enc.encode(&obs, env.as_ref(), &mut rng, &mut row).unwrap();
    assert_eq!(row.len(), (k + 3) * item_dim);
    assert_eq!(&row[..items.len()], items.as_slice());
    assert!(row[items.len()..].iter().all(|&v| v == 0.0));
    // Fewer slots than parcels: the nearest the alignment area are kept.
    let enc = StateEncoder::new(&StateConfig::ZeroPad { slots: 1 }, env.spec()).unwrap();
    row.clear();
    enc.encode(&obs, env.as_ref(), &mut rng, &mut row).unwrap();
    assert_eq!(row, items[..*item_dim]);
}

#[test]
fn s3_pads_with_the_generator_and_redraws_every_step() {
    let (env, obs) = env_with_parcels();
    let Observation::Set { item_dim, items } = &obs else {
        panic!("set")
    };
    let (k, n) = (obs.len_items(), obs.len_items() + 4);
    let enc = StateEncoder::new(&StateConfig::S3 { slots: n }, env.spec()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (mut first, mut second) = (Vec::new(), Vec::new());
    enc.encode(&obs, env.as_ref(), &mut rng, &mut first)
        .unwrap();
    enc.encode(&obs, env.as_ref(), &mut rng, &mut second)
        .unwrap();
    assert_eq!(first.len(), n * item_dim);
    assert_eq!(
        &first[..items.len()],
        items.as_slice(),
        "the k observed parcels come first"
    );
    assert_ne!(
        first[items.len()..],
        second[items.len()..],
        "padding is re-drawn"
    );

    // The padded slots follow the generator's distribution: their per-feature means match
    // direct draws from the env's sampler within 4 standard errors.
    let draws = 3000;
    let (mut padded, mut direct) = (vec![Vec::new(); *item_dim], vec![Vec::new(); *item_dim]);
    let mut sample = Vec::new();
    let mut other = ChaCha8Rng::seed_from_u64(99);
    for _ in 0..draws {
        let mut row = Vec::new();
        enc.encode(&obs, env.as_ref(), &mut rng, &mut row).unwrap();
        for slot in row[k * item_dim..].chunks(*item_dim) {
            slot.iter()
                .enumerate()
                .for_each(|(j, &v)| padded[j].push(v as f64));
        }
        sample.clear();
        env.parcel_world()
            .unwrap()
            .sample_set_items(&mut other, n - k, &mut sample)
            .unwrap();
        for slot in sample.chunks(*item_dim) {
            slot.iter()
                .enumerate()
                .for_each(|(j, &v)| direct[j].push(v as f64));
        }
    }
    let moments = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        (
            m,
            x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64,
        )
    };
    for j in 0..*item_dim {
        let ((mp, vp), (md, vd)) = (moments(&padded[j]), moments(&direct[j]));
        let se = ((vp + vd) / padded[j].len() as f64).sqrt().max(1e-9);
        assert!(
            (mp - md).abs() <= 4.0 * se,
            "feature {j}: padded mean {mp}, generator {md}"
        );
        assert!(
            vp > 0.0 || vd == 0.0,
            "feature {j} varies in the generator but not in the padding"
        );
    }
    // Vector observations are refused with the key named.
    let pendulum = TaskKind::Pendulum.default_scenario().build(0).unwrap();
    let e = StateEncoder::new(&StateConfig::S3 { slots: 4 }, pendulum.spec()).unwrap_err();
    assert_eq!(e.field(), "state.kind");
}

#[test]
fn deep_set_is_invariant_to_parcel_order() {
    let (env, obs) = env_with_parcels();
    let Observation::Set { item_dim, items } = &obs else {
        panic!("set")
    };
    let k = obs.len_items();
    let cfg = StateConfig::DeepSet {
        slots: k + 2,
        phi_hidden: vec![16],
        phi_out: 8,
    };
    let enc = StateEncoder::new(&cfg, env.spec()).unwrap();
    let varmap = VarMap::new();
    let features = enc
        .features(VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu))
        .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let encode = |items: Vec<f32>, rng: &mut ChaCha8Rng| {
        let mut row = Vec::new();
        let o = Observation::Set {
            item_dim: *item_dim,
            items,
        };
        enc.encode(&o, env.as_ref(), rng, &mut row).unwrap();
        let x = Tensor::from_vec(row, (1, enc.encoded_dim()), &Device::Cpu).unwrap();
        features
            .forward(&x)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()
    };
    let base = encode(items.clone(), &mut rng);
    // Reverse the parcels, and rotate them by one.
    let rows: Vec<&[f32]> = items.chunks(*item_dim).collect();
    let reversed: Vec<f32> = rows.iter().rev().flat_map(|r| r.iter().copied()).collect();
    let rotated: Vec<f32> = rows
        .iter()
        .cycle()
        .skip(1)
        .take(k)
        .flat_map(|r| r.iter().copied())
        .collect();
    for permuted in [reversed, rotated] {
        let out = encode(permuted, &mut rng);
        for (a, b) in base.iter().zip(&out) {
            assert!(
                (a - b).abs() <= 1e-5 * a.abs().max(1.0),
                "{base:?} vs {out:?}"
            );
        }
    }
    // Adding a parcel changes the representation (the sum is over what is present).
    let mut more = items.clone();
    more.extend_from_slice(&items[..*item_dim]);
    assert_ne!(encode(more, &mut rng), base);
}

#[test]
fn normalisation_leaves_the_deep_set_mask_alone() {
    use actuate_rl::normalize::RunningMeanStd;
    use actuate_rl::rollout::Observer;
    let (env, obs) = env_with_parcels();
    let k = obs.len_items();
    let cfg = StateConfig::DeepSet {
        slots: k + 2,
        phi_hidden: vec![8],
        phi_out: 4,
    };
    let enc = StateEncoder::new(&cfg, env.spec()).unwrap();
    let (values, width) = (enc.value_dim(), enc.encoded_dim());
    let mut observer = Observer::new(enc, Some(10.0));
    let mut stats = RunningMeanStd::new(values);
    stats.mean.iter_mut().for_each(|m| *m = 5.0);
    observer.set_statistics(stats);
    let row = observer
        .observe_one(&obs, env.as_ref(), &mut ChaCha8Rng::seed_from_u64(0))
        .unwrap();
    assert_eq!(row.len(), width);
    let mask = &row[values..];
    assert_eq!(mask.iter().filter(|&&m| m == 1.0).count(), k);
    assert!(mask.iter().all(|&m| m == 0.0 || m == 1.0), "{mask:?}");
    assert!(
        row[..values].iter().all(|&v| v < 0.0),
        "values are centred on the statistics"
    );
}
