//! `/replay`: one episode of a baseline controller or a checkpoint on a scenario and seed,
//! run by the simulation service (`GET /api/v1/episodes`, frames included): play, pause,
//! step and scrub, synced to the per-step trace (reward, actions, the task's info), the trace
//! as a table and as JSONL. The query is the whole state, so a replay's URL can be shared.

use std::collections::BTreeMap;

use askama::Template;
use axum::extract::{Query, State};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};

use crate::api::{Api, query};
use crate::runs::Choice;
use crate::{Layout, render};

#[derive(Debug, Default, Deserialize)]
pub(crate) struct ReplayQuery {
    #[serde(default)]
    task: String,
    #[serde(default)]
    scenario: String,
    #[serde(default)]
    overrides: String,
    #[serde(default)]
    seed: String,
    /// A controller's name, or `checkpoint` for the checkpoint below.
    #[serde(default)]
    driver: String,
    #[serde(default)]
    checkpoint_id: String,
    /// The step shown first (1-based).
    #[serde(default)]
    step: String,
}

#[derive(Debug, Deserialize)]
struct Tasks {
    tasks: Vec<Task>,
}

#[derive(Debug, Deserialize, Serialize)]
struct Task {
    name: String,
    #[serde(default)]
    controllers: Vec<String>,
    #[serde(default)]
    scenarios: Vec<String>,
    #[serde(default)]
    spec: Option<Spec>,
}

#[derive(Debug, Deserialize, Serialize)]
struct Spec {
    /// Simulated seconds per step: playback at 1× shows a step for this long.
    dt_s: f64,
    /// The action space (its dimensions' names label the trace).
    #[serde(default)]
    action: Option<Names>,
}

#[derive(Debug, Deserialize, Serialize)]
struct Names {
    #[serde(default)]
    names: Vec<String>,
}

#[derive(Template)]
#[template(path = "replay.html")]
struct ReplayPage {
    layout: Layout,
    tasks: Vec<Choice>,
    scenarios: Vec<Choice>,
    drivers: Vec<Choice>,
    q: ReplayQuery,
    /// Every task's scenarios and controllers (JSON), for the form's choices in the browser.
    choices_json: String,
    /// What `GET /api/v1/episodes` is asked (without the driver's policy), when a replay is
    /// set up.
    episode_query: Option<String>,
    /// The field a problem of the form is about (or empty), and the problem.
    invalid: String,
    message: String,
    /// Seconds per step of the chosen task (its default scenario's).
    dt_s: f64,
}

/// The episode query for the form's values, or the field that is wrong and why.
fn episode_query(q: &ReplayQuery, task: Option<&Task>) -> Result<String, (String, String)> {
    let Some(task) = task else {
        return Err(("task".into(), format!("no task `{}`", q.task)));
    };
    let seed = q.seed.trim();
    if !seed.is_empty() && seed.parse::<u64>().is_err() {
        return Err(("seed".into(), format!("`{seed}` is not a whole number")));
    }
    let mut pairs = vec![
        ("task", q.task.as_str()),
        ("scenario", q.scenario.as_str()),
        ("overrides", q.overrides.as_str()),
        ("seed", seed),
    ];
    if q.driver == "checkpoint" {
        if q.checkpoint_id
            .trim()
            .parse::<i64>()
            .map_or(true, |id| id <= 0)
        {
            return Err((
                "checkpoint_id".into(),
                format!("`{}` is not a checkpoint id", q.checkpoint_id),
            ));
        }
    } else if task.controllers.contains(&q.driver) {
        pairs.push(("controller", q.driver.as_str()));
    } else {
        return Err((
            "driver".into(),
            format!(
                "{} has no controller `{}` (it has {})",
                task.name,
                q.driver,
                task.controllers.join(", ")
            ),
        ));
    }
    Ok(query(&pairs))
}

pub(crate) async fn page(State(api): State<Api>, Query(mut q): Query<ReplayQuery>) -> Response {
    let tasks = match api.get::<Tasks>("/tasks").await {
        Ok(t) => t.tasks,
        Err(e) => return e.into_response(),
    };
    let asked = !q.task.is_empty();
    if q.task.is_empty() {
        q.task = tasks.first().map(|t| t.name.clone()).unwrap_or_default();
    }
    let task = tasks.iter().find(|t| t.name == q.task);
    if q.driver.is_empty() {
        q.driver = task
            .and_then(|t| t.controllers.first().cloned())
            .unwrap_or_else(|| "checkpoint".into());
    }
    let (episode_query, problem) = if asked {
        match episode_query(&q, task) {
            Ok(eq) => (Some(eq), None),
            Err(p) => (None, Some(p)),
        }
    } else {
        (None, None)
    };
    let names: Vec<&str> = tasks.iter().map(|t| t.name.as_str()).collect();
    let mut scenarios = vec![String::new()];
    let mut drivers = Vec::new();
    if let Some(t) = task {
        scenarios.extend(t.scenarios.iter().cloned());
        drivers.extend(t.controllers.iter().cloned());
    }
    drivers.push("checkpoint".into());
    let choices: BTreeMap<&str, &Task> = tasks.iter().map(|t| (t.name.as_str(), t)).collect();
    render(ReplayPage {
        layout: Layout::new("Replay", "replay"),
        tasks: crate::runs::choices(&names, &q.task),
        scenarios: crate::runs::choices(&scenarios, &q.scenario),
        drivers: crate::runs::choices(&drivers, &q.driver),
        choices_json: serde_json::to_string(&choices).unwrap_or_default(),
        episode_query,
        invalid: problem.as_ref().map(|p| p.0.clone()).unwrap_or_default(),
        message: problem.map(|p| p.1).unwrap_or_default(),
        dt_s: task.and_then(|t| t.spec.as_ref()).map_or(0.05, |s| s.dt_s),
        q,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorting() -> Task {
        Task {
            name: "sorting".into(),
            controllers: vec!["heuristic".into()],
            scenarios: vec!["table1".into()],
            spec: None,
        }
    }

    fn asked(driver: &str, seed: &str, checkpoint: &str) -> ReplayQuery {
        ReplayQuery {
            task: "sorting".into(),
            driver: driver.into(),
            seed: seed.into(),
            checkpoint_id: checkpoint.into(),
            ..Default::default()
        }
    }

    #[test]
    fn a_controller_replay_asks_for_it_by_name() {
        let q = episode_query(&asked("heuristic", "3", ""), Some(&sorting())).unwrap();
        assert_eq!(q, "?task=sorting&seed=3&controller=heuristic");
    }

    #[test]
    fn bad_fields_are_named() {
        let task = sorting();
        let field = |q: ReplayQuery| episode_query(&q, Some(&task)).unwrap_err().0;
        assert_eq!(field(asked("heuristic", "x", "")), "seed");
        assert_eq!(field(asked("greedy", "1", "")), "driver");
        assert_eq!(field(asked("checkpoint", "1", "0")), "checkpoint_id");
        assert_eq!(field(asked("checkpoint", "1", "")), "checkpoint_id");
        assert_eq!(
            episode_query(&asked("heuristic", "1", ""), None)
                .unwrap_err()
                .0,
            "task"
        );
        assert!(episode_query(&asked("checkpoint", "1", "4"), Some(&task)).is_ok());
    }
}
