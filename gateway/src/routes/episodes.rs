//! `/episodes`: one episode run on the simulation service by a baseline controller or a
//! loaded policy, streamed as JSON lines (one per step, frames optional): the dashboard's
//! replay and a trace anyone can download.

use std::collections::BTreeMap;

use axum::body::{Body, Bytes};
use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use base64::Engine;
use serde::{Deserialize, Serialize};
use tokio_stream::StreamExt;
use utoipa::{IntoParams, ToSchema};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use actuate_proto::common::v1 as common;
use actuate_proto::sim::v1 as pb;

use super::types::Observation;
use crate::AppState;
use crate::error::{ApiResult, AppError, ErrorBody};
use crate::extract::ApiQuery;

/// The episode to run: a task, its scenario and seed, and one driver (a controller the task
/// lists, or a policy loaded with `POST /policies`).
#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct EpisodeQuery {
    /// A task of the registry.
    pub task: String,
    /// A scenario name (see `/tasks`) or empty for the task's default.
    #[serde(default)]
    pub scenario: String,
    /// Comma-separated `KEY=VALUE` overrides of the scenario's keys, e.g. insertion's
    /// `env=lshape2d,region=G` (a value with a comma: write a scenario file instead).
    #[serde(default)]
    pub overrides: String,
    /// The episode's seed.
    #[serde(default)]
    pub seed: u64,
    /// A baseline controller of the task (`/tasks` lists them); or give `policy_id`.
    #[serde(default)]
    pub controller: String,
    /// A loaded policy (`POST /policies`); or give `controller`.
    #[serde(default)]
    pub policy_id: String,
    /// Send a PNG frame with every step.
    #[serde(default)]
    pub frames: bool,
    /// Frame width in pixels (0: the default 640; at most 1,024 here, a frame a step).
    #[serde(default)]
    #[param(maximum = 1024)]
    pub width: u32,
    /// Frame height in pixels (0: the default 240; at most 1,024).
    #[serde(default)]
    #[param(maximum = 1024)]
    pub height: u32,
    /// Stop after this many steps (0: the episode's own limit).
    #[serde(default)]
    #[param(maximum = 100000)]
    pub max_steps: u32,
}

/// One line of the stream: a step of the episode. A failure after the first line is a
/// last line `{"error": {…}}` instead.
#[derive(Debug, Serialize, ToSchema)]
pub struct EpisodeStep {
    /// Steps taken (1 for the first).
    pub step: u32,
    /// The action taken, in the action space's order.
    pub action: Vec<f32>,
    /// The reward it earned.
    pub reward: f32,
    /// The episode reached a terminal state.
    pub terminated: bool,
    /// The episode was cut at its time limit.
    pub truncated: bool,
    /// The task's side information: a conveyor's parcel counts (`parcels_in`,
    /// `parcels_removed`, `parcels_present`, `crossings`, `passed`, `jammed`) or insertion's
    /// `goal_reached` and `out_of_bounds` (1 or 0).
    pub info: BTreeMap<String, f64>,
    /// The observation after the step.
    pub observation: Observation,
    /// The frame after the step (PNG, base64), when frames were asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub png_base64: Option<String>,
}

/// The task's side information as named numbers.
fn info(i: Option<common::StepInfo>) -> BTreeMap<String, f64> {
    use common::step_info::Task;
    let flag = |b: bool| if b { 1.0 } else { 0.0 };
    let mut out = BTreeMap::new();
    match i.and_then(|i| i.task) {
        Some(Task::Conveyor(c)) => {
            out.insert("parcels_in".into(), f64::from(c.parcels_in));
            out.insert("parcels_removed".into(), f64::from(c.parcels_removed));
            out.insert("parcels_present".into(), f64::from(c.parcels_present));
            out.insert("crossings".into(), c.crossings.len() as f64);
            let passed = c.crossings.iter().filter(|c| c.passed).count();
            out.insert("passed".into(), passed as f64);
            out.insert("jammed".into(), flag(c.jammed));
        }
        Some(Task::Insertion(s)) => {
            out.insert("goal_reached".into(), flag(s.goal_reached));
            out.insert("out_of_bounds".into(), flag(s.out_of_bounds));
        }
        None => {}
    }
    out
}

impl From<pb::EpisodeEvent> for EpisodeStep {
    fn from(e: pb::EpisodeEvent) -> Self {
        Self {
            step: e.step,
            action: e.action.map(|a| a.values).unwrap_or_default(),
            reward: e.reward,
            terminated: e.terminated,
            truncated: e.truncated,
            info: info(e.info),
            observation: e.observation.map(Observation::from).unwrap_or(Observation {
                values: Vec::new(),
                item_dim: 0,
            }),
            png_base64: (!e.png.is_empty())
                .then(|| base64::engine::general_purpose::STANDARD.encode(&e.png)),
        }
    }
}

/// The largest frame side an episode is rendered at (every step is a frame).
const MAX_SIDE: u32 = 1024;

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new().routes(routes!(run_episode))
}

/// One JSON line, newline-terminated.
fn line(value: &impl Serialize) -> Bytes {
    let mut bytes = serde_json::to_vec(value).unwrap_or_else(|_| b"{}".to_vec());
    bytes.push(b'\n');
    Bytes::from(bytes)
}

/// Runs one episode and streams its steps as JSON lines (`application/x-ndjson`): the
/// trace of a controller or a loaded policy on a scenario and seed, frames included when
/// asked for. Nothing is stored: the same query gives the same episode.
#[utoipa::path(get, path = "/episodes", tag = "envs", params(EpisodeQuery),
    responses((status = 200, content_type = "application/x-ndjson", body = EpisodeStep,
               description = "One EpisodeStep per line; a failure midway is a last line {\"error\": ErrorBody}."),
              (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn run_episode(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<EpisodeQuery>,
) -> ApiResult<Response> {
    let driver = match (q.controller.is_empty(), q.policy_id.is_empty()) {
        (false, true) => pb::stream_episode_request::Driver::Controller(q.controller),
        (true, false) => pb::stream_episode_request::Driver::PolicyId(q.policy_id),
        (true, true) => {
            return Err(AppError::bad_request(
                "controller",
                "name a controller or a policy_id",
            ));
        }
        (false, false) => {
            return Err(AppError::bad_request(
                "policy_id",
                "name a controller or a policy_id, not both",
            ));
        }
    };
    for (field, side) in [("width", q.width), ("height", q.height)] {
        if side > MAX_SIDE {
            return Err(AppError::bad_request(
                field,
                format!("{side} is more than {MAX_SIDE} pixels"),
            ));
        }
    }
    let overrides = q
        .overrides
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect();
    let stream = state
        .peers
        .simulation
        .clone()
        .stream_episode(pb::StreamEpisodeRequest {
            task: q.task,
            scenario: q.scenario,
            overrides,
            seed: q.seed,
            driver: Some(driver),
            frames: q.frames,
            width: q.width,
            height: q.height,
            max_steps: q.max_steps,
        })
        .await?
        .into_inner();
    // The service checks its input before its first event: a bad request fails above, or
    // with the first event, as a status rather than a line.
    let mut stream = stream.peekable();
    if let Some(Err(status)) = stream.peek().await {
        return Err(AppError::from(status.clone()));
    }
    let mut failed = false;
    let lines = stream.map_while(move |item| {
        if failed {
            return None;
        }
        Some(Ok::<_, std::convert::Infallible>(match item {
            Ok(event) => line(&EpisodeStep::from(event)),
            Err(status) => {
                failed = true;
                line(&serde_json::json!({ "error": ErrorBody::from(AppError::from(status).0) }))
            }
        }))
    });
    Ok((
        [(header::CONTENT_TYPE, "application/x-ndjson")],
        Body::from_stream(lines),
    )
        .into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_info_reads_as_named_numbers() {
        let conveyor = common::StepInfo {
            step: 3,
            task: Some(common::step_info::Task::Conveyor(common::ConveyorInfo {
                parcels_in: 4,
                parcels_removed: 1,
                parcels_present: 3,
                crossings: vec![
                    common::Crossing {
                        parcel_id: 1,
                        gap_m: Some(0.2),
                        passed: true,
                    },
                    common::Crossing {
                        parcel_id: 2,
                        gap_m: None,
                        passed: false,
                    },
                ],
                jammed: false,
            })),
        };
        let i = info(Some(conveyor));
        assert_eq!(i["parcels_in"], 4.0);
        assert_eq!((i["crossings"], i["passed"], i["jammed"]), (2.0, 1.0, 0.0));
        let insertion = common::StepInfo {
            step: 1,
            task: Some(common::step_info::Task::Insertion(common::InsertionInfo {
                goal_reached: true,
                out_of_bounds: false,
            })),
        };
        let i = info(Some(insertion));
        assert_eq!((i["goal_reached"], i["out_of_bounds"]), (1.0, 0.0));
        assert!(
            info(Some(common::StepInfo {
                step: 1,
                task: None
            }))
            .is_empty(),
            "pendulum"
        );
    }
}
