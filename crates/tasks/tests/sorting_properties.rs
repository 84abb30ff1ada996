//! Invariants of the kinematic sorting model (seed 001 Algorithm 1), checked with proptest over
//! random scenarios and random actions.

use actuate_tasks::Env;
use actuate_tasks::conveyor::{Parcel, aabb_lateral_overlap};
use actuate_tasks::sorting::{AmsLayout, ArrivalConfig, SortingConfig, SortingEnv};
use proptest::prelude::*;

fn boxed(p: &Parcel) -> (f32, f32, f32, f32) {
    (p.x_m, p.y_m, 0.5 * p.size_x_m, 0.5 * p.size_y_m)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn kinematic_sorting_invariants(
        seed in 0u64..10_000,
        load in 4u32..26,
        stream in any::<bool>(),
        actions in prop::collection::vec(prop::collection::vec(-1.0f32..4.0, 50), 60),
    ) {
        let cfg = SortingConfig {
            arrivals: if stream { ArrivalConfig::Stream { pph: 20_000.0 } } else { ArrivalConfig::KeepPresent { parcels: load } },
            ..SortingConfig::default()
        };
        let layout = AmsLayout::new(&cfg);
        let mut env = SortingEnv::new(cfg.clone(), seed).unwrap();
        let spec = env.spec().clone();
        for raw in &actions {
            let before: Vec<Parcel> = env.parcel_world().unwrap().parcels().to_vec();
            let step = env.step(raw).unwrap();
            let after = env.parcel_world().unwrap().parcels();
            // No two parcels overlap laterally after a step; none leaves the lateral bounds.
            for (i, a) in after.iter().enumerate() {
                prop_assert!(a.x_min() >= -1e-5 && a.x_max() <= layout.width_m + 1e-5, "{a:?} outside");
                for b in &after[i + 1..] {
                    prop_assert!(aabb_lateral_overlap(boxed(a), boxed(b)).is_none(), "lateral overlap {a:?} {b:?}");
                }
            }
            // Parcels in = out + present.
            let info = step.info.task.conveyor().unwrap();
            prop_assert_eq!(info.parcels_in, info.parcels_removed + info.parcels_present);
            prop_assert_eq!(info.parcels_present as usize, after.len());
            // No parcel moves faster than the surface under its barycentre allows.
            for p in &before {
                let Some(q) = after.iter().find(|q| q.id == p.id) else { continue };
                let limit = if p.y_m < 0.0 {
                    cfg.module.feed_speed_mps
                } else if p.y_m >= layout.exit_y_m {
                    cfg.module.outfeed_speed_mps
                } else {
                    let cell = layout.cell_at(p.x_m, p.y_m).unwrap();
                    let s = 2 * layout.slot(cell) + 1;
                    spec.action.clip(s, raw[s])
                };
                let moved = (q.x_m - p.x_m).hypot(q.y_m - p.y_m);
                prop_assert!(moved <= limit * cfg.dt_s + 1e-5, "parcel {} moved {moved} m, limit {}", p.id, limit * cfg.dt_s);
            }
            if step.done() {
                break;
            }
        }
    }
}
