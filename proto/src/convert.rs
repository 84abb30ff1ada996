//! Wire ↔ domain for the shared types of `actuate.common.v1` (feature `tasks`): spaces,
//! observations, actions, step infos, and task errors as service errors. Every service that
//! carries observations uses these; service-specific conversions stay in each service's
//! `convert.rs`. Input from the wire is checked here (lengths, finiteness, item counts) and
//! refused with the field named.

use actuate_tasks::{
    Aggregate, BoxSpace, EnvSpec, MetricDef, Observation, ObservationSpace, StepInfo, TaskError,
    TaskInfo, TaskKind,
};

use crate::ServiceError;
use crate::common::v1 as pb;

/// A task error (every one names its field) as INVALID_ARGUMENT / 400.
pub fn task_error(error: TaskError) -> ServiceError {
    ServiceError::bad_request(error.field(), error.to_string())
}

/// The task a request names in `field`; an unknown one is refused naming the field and the
/// registry's tasks.
pub fn task_kind(name: &str, field: &str) -> Result<TaskKind, ServiceError> {
    TaskKind::from_name(name).map_err(|e| ServiceError::bad_request(field, e.to_string()))
}

pub use crate::MAX_OVERRIDES;

/// Checks the size of a request's `KEY=VALUE` overrides in `field` (their keys are checked
/// where they are applied).
pub fn check_overrides(overrides: &[String], field: &str) -> Result<(), ServiceError> {
    let (count, len) = MAX_OVERRIDES;
    if overrides.len() > count {
        return Err(ServiceError::bad_request(
            field,
            format!("{} overrides is more than {count}", overrides.len()),
        ));
    }
    if let Some(i) = overrides.iter().position(|o| o.len() > len) {
        return Err(ServiceError::bad_request(
            format!("{field}[{i}]"),
            format!("longer than {len} bytes"),
        ));
    }
    if let Some(i) = overrides.iter().position(|o| !o.contains('=')) {
        return Err(ServiceError::bad_request(
            format!("{field}[{i}]"),
            "an override is KEY=VALUE, e.g. region=G",
        ));
    }
    Ok(())
}

/// A metric of the registry on the wire.
pub fn metric_info(m: &MetricDef) -> pb::MetricInfo {
    pb::MetricInfo {
        name: m.name.into(),
        display: m.display.into(),
        unit: m.unit.into(),
        description: m.description.into(),
        selectable: m.selectable,
        aggregate: match m.aggregate {
            Aggregate::Mean => "mean",
            Aggregate::Pooled { .. } => "pooled",
        }
        .into(),
    }
}

/// A box space on the wire.
pub fn box_space(space: &BoxSpace) -> pb::BoxSpace {
    pb::BoxSpace {
        shape: space.shape.iter().map(|&d| d as u32).collect(),
        low: space.low.clone(),
        high: space.high.clone(),
        names: space.names.clone(),
        units: space.units.clone(),
    }
}

/// An observation space on the wire.
pub fn observation_space(space: &ObservationSpace) -> pb::ObservationSpace {
    use pb::observation_space::Kind;
    pb::ObservationSpace {
        kind: Some(match space {
            ObservationSpace::Box(b) => Kind::Box(box_space(b)),
            ObservationSpace::Set { item, max_items } => Kind::Set(pb::SetSpace {
                item: Some(box_space(item)),
                max_items: *max_items as u32,
            }),
        }),
    }
}

/// An env spec on the wire.
pub fn env_spec(spec: &EnvSpec) -> pb::EnvSpec {
    pb::EnvSpec {
        task: spec.task.name().to_string(),
        fidelity: spec.fidelity.clone(),
        observation: Some(observation_space(&spec.observation)),
        action: Some(box_space(&spec.action)),
        dt_s: spec.dt_s,
        max_episode_steps: spec.max_episode_steps,
    }
}

/// An observation on the wire (`item_dim` 0 for vectors).
pub fn observation(obs: &Observation) -> pb::Observation {
    match obs {
        Observation::Vector(v) => pb::Observation {
            values: v.clone(),
            item_dim: 0,
        },
        Observation::Set { item_dim, items } => pb::Observation {
            values: items.clone(),
            item_dim: *item_dim as u32,
        },
    }
}

/// An observation from the wire, checked against `space`; errors name `field`.
pub fn observation_from(
    obs: pb::Observation,
    space: &ObservationSpace,
    field: &str,
) -> Result<Observation, ServiceError> {
    if let Some(i) = obs.values.iter().position(|v| !v.is_finite()) {
        return Err(ServiceError::bad_request(
            format!("{field}.values[{i}]"),
            format!("{} is not finite", obs.values[i]),
        ));
    }
    match space {
        ObservationSpace::Box(b) => {
            if obs.values.len() != b.dim() {
                return Err(ServiceError::bad_request(
                    format!("{field}.values"),
                    format!("expected {} values, got {}", b.dim(), obs.values.len()),
                ));
            }
            Ok(Observation::Vector(obs.values))
        }
        ObservationSpace::Set { item, max_items } => {
            let dim = item.dim();
            if obs.item_dim as usize != dim {
                return Err(ServiceError::bad_request(
                    format!("{field}.item_dim"),
                    format!("expected {dim} values per item, got {}", obs.item_dim),
                ));
            }
            if !obs.values.len().is_multiple_of(dim) || obs.values.len() / dim > *max_items {
                return Err(ServiceError::bad_request(
                    format!("{field}.values"),
                    format!(
                        "expected at most {max_items} items of {dim} values, got {} values",
                        obs.values.len()
                    ),
                ));
            }
            Ok(Observation::Set {
                item_dim: dim,
                items: obs.values,
            })
        }
    }
}

/// The values of an action from the wire, checked against `space`; errors name `field`.
pub fn action_values<'a>(
    action: &'a pb::Action,
    space: &BoxSpace,
    field: &str,
) -> Result<&'a [f32], ServiceError> {
    if action.values.len() != space.dim() {
        return Err(ServiceError::bad_request(
            format!("{field}.values"),
            format!(
                "expected {} values, got {}",
                space.dim(),
                action.values.len()
            ),
        ));
    }
    if let Some(i) = action.values.iter().position(|v| !v.is_finite()) {
        return Err(ServiceError::bad_request(
            format!("{field}.values[{i}]"),
            format!("{} ({}) is not finite", action.values[i], space.names[i]),
        ));
    }
    Ok(&action.values)
}

/// A step's side information on the wire.
pub fn step_info(info: &StepInfo) -> pb::StepInfo {
    use pb::step_info::Task;
    let task = match &info.task {
        TaskInfo::None => None,
        TaskInfo::Conveyor(c) => Some(Task::Conveyor(pb::ConveyorInfo {
            parcels_in: c.parcels_in,
            parcels_removed: c.parcels_removed,
            parcels_present: c.parcels_present,
            crossings: c
                .crossings
                .iter()
                .map(|c| pb::Crossing {
                    parcel_id: c.parcel_id,
                    gap_m: c.gap_m,
                    passed: c.passed,
                })
                .collect(),
            jammed: c.jammed,
        })),
        TaskInfo::Insertion(i) => Some(Task::Insertion(pb::InsertionInfo {
            goal_reached: i.goal_reached,
            out_of_bounds: i.out_of_bounds,
        })),
    };
    pb::StepInfo {
        step: info.step,
        task,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn observations_round_trip_and_bad_ones_name_the_field() {
        for &task in TaskKind::ALL {
            let mut env = task.default_scenario().build(3).unwrap();
            let obs = env.reset(3);
            let space = env.spec().observation.clone();
            let back = observation_from(observation(&obs), &space, "obs").unwrap();
            assert_eq!(back, obs, "{task}");
            assert_eq!(env_spec(env.spec()).task, task.name());
        }
        let space = TaskKind::Sorting
            .default_scenario()
            .build(0)
            .unwrap()
            .spec()
            .observation
            .clone();
        let short = pb::Observation {
            values: vec![0.0; 3],
            item_dim: 0,
        };
        let error = observation_from(short, &space, "observations[2]").unwrap_err();
        assert_eq!(error.field.as_deref(), Some("observations[2].values"));
        let nan = pb::Observation {
            values: vec![0.0, f32::NAN],
            item_dim: 0,
        };
        let error = observation_from(nan, &space, "o").unwrap_err();
        assert_eq!(error.field.as_deref(), Some("o.values[1]"));
    }

    #[test]
    fn actions_are_checked_for_length_and_finiteness() {
        let spec = TaskKind::Pendulum
            .default_scenario()
            .build(0)
            .unwrap()
            .spec()
            .clone();
        let ok = pb::Action { values: vec![0.5] };
        assert_eq!(action_values(&ok, &spec.action, "a").unwrap(), [0.5]);
        let long = pb::Action {
            values: vec![0.5, 1.0],
        };
        let error = action_values(&long, &spec.action, "actions[0]").unwrap_err();
        assert_eq!(error.field.as_deref(), Some("actions[0].values"));
        let inf = pb::Action {
            values: vec![f32::INFINITY],
        };
        let error = action_values(&inf, &spec.action, "actions[1]").unwrap_err();
        assert_eq!(error.field.as_deref(), Some("actions[1].values[0]"));
        assert_eq!(error.code, crate::ServiceErrorCode::BadRequest);
    }
}
