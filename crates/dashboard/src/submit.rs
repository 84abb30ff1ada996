//! `/submit`: a training job from a config of the server (`GET /api/v1/configs`) or a past
//! run (`?from_run=ID`, its spec as submitted), with overrides, seeds as a list or range,
//! a step and time budget; checked (`POST /api/v1/runs/validate`) to show the resolved
//! config and the equivalent `actuate train` command, then submitted as one run or a group
//! of seeds, all or nothing (`POST /api/v1/run-groups`). The browser sends both with the
//! token; errors appear beside the field the API names.

use askama::Template;
use axum::extract::{Query, State};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;

use crate::api::Api;
use crate::runs::{ApiRun, Choice};
use crate::{Layout, render};

#[derive(Debug, Default, Deserialize)]
pub(crate) struct SubmitQuery {
    /// A config's name.
    #[serde(default)]
    config: String,
    /// A run to clone.
    #[serde(default)]
    from_run: String,
}

#[derive(Debug, Deserialize)]
struct Configs {
    configs: Vec<ApiConfig>,
}

#[derive(Debug, Deserialize)]
struct ApiConfig {
    name: String,
    task: String,
    algorithm: String,
    total_steps: u64,
    config_toml: String,
}

/// The form's starting values.
#[derive(Debug, Default)]
struct Form {
    config_name: String,
    config_toml: String,
    overrides: String,
    seeds: String,
    total_steps: String,
    max_minutes: String,
    group: String,
    name: String,
}

#[derive(Template)]
#[template(path = "submit.html")]
struct SubmitPage {
    layout: Layout,
    /// Each config with its label, `name: task, algorithm, N steps`.
    configs: Vec<(Choice, String)>,
    form: Form,
    from_run: Option<i64>,
}

pub(crate) async fn page(State(api): State<Api>, Query(q): Query<SubmitQuery>) -> Response {
    let configs = match api.get::<Configs>("/configs").await {
        Ok(c) => c.configs,
        Err(e) => return e.into_response(),
    };
    let mut form = Form::default();
    let mut from_run = None;
    if !q.from_run.is_empty() {
        let run = match api.get::<ApiRun>(&format!("/runs/{}", q.from_run)).await {
            Ok(r) => r,
            Err(e) => return e.into_response(),
        };
        let spec = run.spec.clone().unwrap_or_default();
        let text = |k: &str| spec[k].as_str().unwrap_or_default().to_string();
        form.config_toml = text("config_toml");
        form.overrides = spec["overrides"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_str())
                    .collect::<Vec<_>>()
                    .join("\n")
            })
            .unwrap_or_default();
        form.seeds = run.seed.to_string();
        form.total_steps = spec["total_steps"]
            .as_u64()
            .map(|n| n.to_string())
            .unwrap_or_default();
        form.max_minutes = spec["max_minutes"]
            .as_f64()
            .map(|m| m.to_string())
            .unwrap_or_default();
        form.group = run.group.clone();
        form.name = text("name");
        from_run = Some(run.run_id);
    } else {
        let chosen = configs
            .iter()
            .find(|c| c.name == q.config)
            .or_else(|| configs.first());
        if let Some(c) = chosen {
            form.config_name.clone_from(&c.name);
            form.config_toml.clone_from(&c.config_toml);
        }
    }
    let names: Vec<&str> = configs.iter().map(|c| c.name.as_str()).collect();
    let labels: Vec<String> = configs
        .iter()
        .map(|c| {
            format!(
                "{}: {}, {}, {} steps",
                c.name,
                c.task,
                c.algorithm,
                crate::format::count(c.total_steps)
            )
        })
        .collect();
    render(SubmitPage {
        layout: Layout::new("Submit a run", "submit"),
        configs: crate::runs::choices(&names, &form.config_name)
            .into_iter()
            .zip(labels)
            .collect(),
        form,
        from_run,
    })
}
