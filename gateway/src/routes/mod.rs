//! The routes: one module per area, each with its `router()`; this file joins them, adds
//! auth, the body limit, the request telemetry, `/metrics` and `/readyz`, the OpenAPI
//! document, and the dashboard's pages.

mod checkpoints;
mod configs;
mod envs;
mod episodes;
mod evaluations;
mod policies;
mod runs;
mod tasks;
mod types;
mod vision;

use actuate_proto::common::v1::PageRequest;
use axum::body::Bytes;
use axum::extract::DefaultBodyLimit;
use axum::http::header;
use axum::routing::get;
use axum::{Router, middleware};
use serde_json::{Value, json};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;

use crate::AppState;
use crate::auth::require_token;
use crate::error::{ApiResult, AppError};

#[derive(OpenApi)]
#[openapi(
    info(title = "Actuate", description = "Train, evaluate and serve RL control policies for intralogistics and assembly."),
    components(schemas(crate::error::ErrorBody)),
    modifiers(&BearerAuth)
)]
struct ApiDoc;

struct BearerAuth;

impl utoipa::Modify for BearerAuth {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

fn api() -> OpenApiRouter<AppState> {
    let v1 = OpenApiRouter::new()
        .merge(tasks::router())
        .merge(envs::router())
        .merge(episodes::router())
        .merge(runs::router())
        .merge(configs::router())
        .merge(checkpoints::router())
        .merge(evaluations::router())
        .merge(policies::router())
        .merge(vision::router());
    OpenApiRouter::with_openapi(ApiDoc::openapi()).nest("/api/v1", v1)
}

/// The routes and their OpenAPI document (as JSON), its error responses and bounds completed.
fn parts() -> (axum::Router<AppState>, Value) {
    let (api, mut doc) = api().split_for_parts();
    complete_responses(&mut doc);
    let mut doc = serde_json::to_value(&doc).expect("the generated OpenAPI document serialises");
    complete_bounds(&mut doc);
    (api, doc)
}

/// What the annotations cannot say and the server checks, written into the document (as
/// JSON, the form it is served in): unsigned integers up to their type's largest value, `f32`
/// numbers within its range, positive ids, a task one of the registry's, a run status one of
/// five (or empty: any), an override `KEY=VALUE`, base64 a PNG is sent in, a frame side 0
/// (the default) or 16 to 4096 pixels, and a policy from exactly one source.
fn complete_bounds(doc: &mut Value) {
    walk_schemas(doc, &mut |schema| {
        let kind = schema.get("type").cloned().unwrap_or(Value::Null);
        let is = |t: &str| kind == t || kind.as_array().is_some_and(|a| a.iter().any(|k| k == t));
        let format = schema
            .get("format")
            .and_then(Value::as_str)
            .map(str::to_string);
        let unsigned = schema.get("minimum").and_then(Value::as_f64) == Some(0.0);
        if is("integer") && unsigned {
            let largest = match format.as_deref() {
                Some("int64") => Some(json!(u64::MAX)),
                Some("int32") => Some(json!(u32::MAX)),
                _ => None,
            };
            if let (Some(largest), Some(o)) = (largest, schema.as_object_mut()) {
                // An unsigned 64-bit value is not an int64: the format would refuse 2⁶³ and up.
                o.remove("format");
                o.entry("maximum").or_insert(largest);
            }
        }
        if is("number")
            && format.as_deref() == Some("float")
            && let Some(o) = schema.as_object_mut()
        {
            o.entry("minimum").or_insert(json!(-f32::MAX));
            o.entry("maximum").or_insert(json!(f32::MAX));
        }
    });
    let paths = doc.pointer_mut("/paths").and_then(Value::as_object_mut);
    for (path, item) in paths.into_iter().flatten() {
        for (method, op) in item.as_object_mut().into_iter().flatten() {
            let params = op.get_mut("parameters").and_then(Value::as_array_mut);
            for p in params.into_iter().flatten() {
                let name = p["name"].as_str().unwrap_or_default().to_string();
                let integer = p["schema"]["type"] == "integer"
                    || p["schema"]["type"]
                        .as_array()
                        .is_some_and(|t| t.iter().any(|k| k == "integer"));
                if name.ends_with("_id") && integer {
                    p["schema"]["minimum"] = json!(1);
                }
                if path == "/api/v1/runs" && method == "get" && name == "status" {
                    let mut any = vec![""];
                    any.extend(runs::STATUS_NAMES);
                    p["schema"] = json!({"type": "string", "enum": any});
                }
                if path == "/api/v1/runs" && method == "get" && name == "order" {
                    p["schema"] =
                        json!({"type": "string", "enum": ["", "newest", "oldest", "name", "best"]});
                }
                if path.ends_with("/frame") && (name == "width" || name == "height") {
                    p["schema"] = json!({"oneOf": [
                        {"type": "integer", "enum": [0]},
                        {"type": "integer", "minimum": 16, "maximum": 4096}
                    ]});
                }
                if path == "/api/v1/episodes" && (name == "width" || name == "height") {
                    p["schema"] = json!({"oneOf": [
                        {"type": "integer", "enum": [0]},
                        {"type": "integer", "minimum": 16, "maximum": 1024}
                    ]});
                }
                if (path == "/api/v1/episodes" || path == "/api/v1/evaluations") && name == "task" {
                    p["schema"]["enum"] = json!(actuate_tasks::TaskKind::names());
                }
            }
        }
    }
    // A run's event stream: `progress` events, then one `run` (its final state), or an
    // `error`. The schema is of one event (OpenAPI 3.2's reading of `text/event-stream`):
    // its name, id and data, the data JSON of the kind the name says.
    let events = doc
        .pointer_mut("/paths/~1api~1v1~1runs~1{run_id}~1events/get/responses/200/content/text~1event-stream/schema")
        .expect("the run events route is documented");
    let kind = |event: &str, schema: &str| {
        json!({
            "type": "object",
            "required": ["event", "data"],
            "properties": {
                "event": {"const": event},
                "id": {"type": "string"},
                "data": {"type": "string", "contentMediaType": "application/json",
                         "contentSchema": {"$ref": format!("#/components/schemas/{schema}")}},
            }
        })
    };
    *events = json!({"oneOf": [
        kind("progress", "ProgressEvent"),
        kind("run", "Run"),
        kind("error", "ErrorBody"),
    ]});
    let schemas = doc
        .pointer_mut("/components/schemas")
        .expect("the document has schemas");
    // Each target must exist: a renamed schema or field fails here (and in the tests), not
    // silently writes a stub.
    fn at<'a>(schemas: &'a mut Value, pointer: &str) -> &'a mut Value {
        schemas
            .pointer_mut(pointer)
            .unwrap_or_else(|| panic!("the OpenAPI document has no {pointer}"))
    }
    for body in ["CreateEnv", "BaselineRequest"] {
        at(schemas, &format!("/{body}/properties/task"))["enum"] =
            json!(actuate_tasks::TaskKind::names());
    }
    at(schemas, "/SubmitGroup/properties/seeds")["uniqueItems"] = json!(true);
    for body in ["CreateEnv", "SubmitRun"] {
        let items = at(schemas, &format!("/{body}/properties/overrides/items"));
        items["pattern"] = json!("^[^=]+=");
        items["maxLength"] = json!(actuate_proto::MAX_OVERRIDES.1);
    }
    at(schemas, "/DetectRequest/properties/png_base64")["pattern"] =
        json!("^(?:[A-Za-z0-9+/]{4})*(?:[A-Za-z0-9+/]{2}==|[A-Za-z0-9+/]{3}=)?$");
    let id = |description: &str| json!({"type": "integer", "format": "int64", "minimum": 1, "description": description});
    let source = |name: &str, schema: Value| {
        json!({"type": "object", "properties": {name: schema}, "required": [name],
               "additionalProperties": false})
    };
    *at(schemas, "/LoadPolicy") = json!({
        "description": "Which checkpoint to load: exactly one of the three.",
        "oneOf": [
            source("checkpoint_id", id("A checkpoint of the store (its hash is checked).")),
            source("path", json!({"type": "string", "minLength": 1,
                "description": "A checkpoint directory on the policy service's machine."})),
            source("latest_of_run", id("The newest checkpoint of this run (replacing a policy loaded for it).")),
        ]
    });
}

/// Calls `f` on every schema object of `v` (anything with a `type`), depth first.
fn walk_schemas(v: &mut Value, f: &mut impl FnMut(&mut Value)) {
    match v {
        Value::Object(o) => {
            for child in o.values_mut() {
                walk_schemas(child, f);
            }
            if o.contains_key("type") {
                f(v);
            }
        }
        Value::Array(a) => a.iter_mut().for_each(|c| walk_schemas(c, f)),
        _ => {}
    }
}

/// Adds the error responses that any route of a kind can give, where its annotation leaves
/// them out: 401 on the routes that need the bearer token (every one but GET), 413 on those
/// that take a body, 400 on those that take any input, 404 on those with an id in the path,
/// 500 and 503 on all (a fault on our side; a service behind the gateway is unreachable).
fn complete_responses(doc: &mut utoipa::openapi::OpenApi) {
    use utoipa::openapi::{ContentBuilder, Ref, RefOr, Response, ResponseBuilder};
    let error = |description: &str| -> RefOr<Response> {
        let body = ContentBuilder::new()
            .schema(Some(Ref::from_schema_name("ErrorBody")))
            .build();
        ResponseBuilder::new()
            .description(description)
            .content("application/json", body)
            .build()
            .into()
    };
    for (path, item) in doc.paths.paths.iter_mut() {
        let operations = [
            &mut item.get,
            &mut item.put,
            &mut item.post,
            &mut item.delete,
        ];
        for op in operations.into_iter().flatten() {
            let responses = &mut op.responses.responses;
            if op.security.is_some() {
                responses
                    .entry("401".into())
                    .or_insert_with(|| error("The bearer token is missing or wrong."));
            }
            if op.request_body.is_some() {
                responses
                    .entry("413".into())
                    .or_insert_with(|| error("The body is larger than the limit."));
            }
            let takes_input =
                op.request_body.is_some() || op.parameters.as_ref().is_some_and(|p| !p.is_empty());
            if takes_input {
                responses.entry("400".into()).or_insert_with(|| {
                    error("The input is invalid; the error's `field` names the part.")
                });
            }
            if path.contains('{') {
                responses
                    .entry("404".into())
                    .or_insert_with(|| error("The id in the path names nothing."));
            }
            responses
                .entry("500".into())
                .or_insert_with(|| error("A fault on our side (logged with its cause)."));
            responses
                .entry("503".into())
                .or_insert_with(|| error("A service behind the gateway is unavailable."));
        }
    }
}

/// The OpenAPI document of every route, as served.
pub fn openapi() -> Value {
    parts().1
}

/// The API at `/api/v1` (its document, routes and token check), the dashboard's pages
/// over it, `/healthz`, `/metrics` and `/readyz`, with the body limit and the request
/// telemetry around all.
pub fn router(state: AppState) -> axum::Router {
    let (api, doc) = parts();
    // Serialised once: the document is the same for every request.
    let doc = Bytes::from(doc.to_string());
    let limit = state.limits.max_body_bytes;
    let api: axum::Router = Router::new()
        .route(
            "/api/v1/openapi.json",
            get(move || {
                let doc = doc.clone();
                async move { ([(header::CONTENT_TYPE, "application/json")], doc) }
            }),
        )
        .merge(api)
        .route_layer(middleware::from_fn_with_state(state.clone(), require_token))
        .with_state(state.clone());
    // The pages call the same router in process: they read what a REST client can.
    let pages = actuate_dashboard::router(actuate_dashboard::Api::new(api.clone()));
    Router::new()
        .route("/healthz", get(|| async { "ok" }))
        .merge(crate::observe::router().with_state(state))
        .merge(api)
        .merge(pages)
        // On the matched routes, outside the token check: a 401 is counted under its
        // route too.
        .route_layer(middleware::from_fn(crate::observe::mark_route))
        .fallback(|| async {
            AppError::new(actuate_proto::ServiceErrorCode::NotFound, "no such route")
        })
        .layer(DefaultBodyLimit::max(limit))
        .layer(middleware::from_fn(crate::observe::track))
}

/// An id from a path segment; errors name `field`.
pub(crate) fn parse_id(value: &str, field: &str) -> ApiResult<i64> {
    // The document's ids are JSON Schema integers, of which `1.0` is one (bodies read it so
    // too): a whole number written with a fraction or exponent names the same id.
    let whole = || {
        let x = value.parse::<f64>().ok()?;
        (x.fract() == 0.0 && (1.0..=9_007_199_254_740_992.0).contains(&x)).then_some(x as i64)
    };
    value
        .parse::<i64>()
        .ok()
        .or_else(whole)
        .filter(|id| *id > 0)
        .ok_or_else(|| AppError::bad_request(field, format!("`{value}` is not an id")))
}

/// Items per page when a list request does not say.
const DEFAULT_PAGE: u32 = 50;

/// The page a list request asks for, its size (default 50) checked against the limit.
pub(crate) fn page(
    limits: &crate::Limits,
    page_size: Option<u32>,
    page_token: Option<String>,
) -> ApiResult<PageRequest> {
    let page_size = page_size.unwrap_or(DEFAULT_PAGE);
    if page_size == 0 || page_size > limits.max_page {
        return Err(AppError::bad_request(
            "page_size",
            format!("must be in 1..={}", limits.max_page),
        ));
    }
    Ok(PageRequest {
        page_size,
        page_token: page_token.unwrap_or_default(),
    })
}

/// A list call's error with the gRPC `page.page_size` / `page.page_token` named as the
/// query's `page_size` / `page_token`.
pub(crate) fn page_error(status: actuate_proto::tonic::Status) -> AppError {
    AppError::from(status).rename_field("page.", "")
}

/// The next page's token, absent on the last page (the wire's empty string).
pub(crate) fn next_page(token: String) -> Option<String> {
    (!token.is_empty()).then_some(token)
}

#[cfg(test)]
mod tests {
    use serde_json::Value;

    /// Every mutating route says it needs the token (the middleware asks it of all but GET),
    /// and the document lists the errors each kind of route can give.
    #[test]
    fn every_operation_documents_its_token_and_error_responses() {
        let doc = super::openapi();
        let mut mutating = 0;
        for (path, item) in doc["paths"].as_object().unwrap() {
            for (method, op) in item.as_object().unwrap() {
                let writes = method != "get";
                let responses = op["responses"].as_object().unwrap();
                assert_eq!(
                    op.get("security").is_some(),
                    writes,
                    "{path}: bearer security"
                );
                for status in ["500", "503"] {
                    assert!(responses.contains_key(status), "{method} {path}: {status}");
                }
                if writes {
                    mutating += 1;
                    assert!(responses.contains_key("401"), "{path}: 401");
                }
                let body = op.get("requestBody").is_some();
                if body {
                    assert!(responses.contains_key("413"), "{path}: 413");
                }
                let params = op["parameters"].as_array().is_some_and(|p| !p.is_empty());
                if body || params {
                    assert!(responses.contains_key("400"), "{method} {path}: 400");
                }
                if path.contains('{') {
                    assert!(responses.contains_key("404"), "{method} {path}: 404");
                }
                // Query strings are in the query, not the path; only path parameters are
                // required by their place.
                for p in op["parameters"].as_array().into_iter().flatten() {
                    let name = p["name"].as_str().unwrap();
                    let in_path = path.contains(&format!("{{{name}}}"));
                    assert_eq!(p["in"] == "path", in_path, "{method} {path} {name}");
                }
            }
        }
        assert!(mutating >= 10, "{mutating} mutating operations");
    }

    /// The bounds the server checks are in the document: positive ids, u64 without the
    /// int64 format, the registry's tasks, one policy source.
    #[test]
    fn ids_are_whole_positive_numbers_however_written() {
        for (text, id) in [("7", 7), ("1.0", 1), ("2e1", 20)] {
            assert_eq!(super::parse_id(text, "run_id").unwrap(), id, "{text}");
        }
        for text in ["0", "-3", "1.5", "x", "", "1e300", "NaN"] {
            assert!(super::parse_id(text, "run_id").is_err(), "{text}");
        }
    }

    #[test]
    fn a_runs_event_stream_is_documented_as_each_kind_of_event_it_sends() {
        let doc = super::openapi();
        let schema = &doc["paths"]["/api/v1/runs/{run_id}/events"]["get"]["responses"]["200"]["content"]
            ["text/event-stream"]["schema"];
        let kinds: Vec<(&str, &str)> = schema["oneOf"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                let p = &s["properties"];
                let data = p["data"]["contentSchema"]["$ref"].as_str().unwrap();
                (p["event"]["const"].as_str().unwrap(), data)
            })
            .collect();
        assert_eq!(
            kinds,
            [
                ("progress", "#/components/schemas/ProgressEvent"),
                ("run", "#/components/schemas/Run"),
                ("error", "#/components/schemas/ErrorBody")
            ]
        );
        for (_, data) in kinds {
            let name = data.rsplit('/').next().unwrap();
            assert!(doc["components"]["schemas"][name].is_object(), "{name}");
        }
    }

    #[test]
    fn the_document_states_the_bounds_the_server_checks() {
        let doc = super::openapi();
        let run = &doc["paths"]["/api/v1/runs/{run_id}"]["get"]["parameters"][0]["schema"];
        assert_eq!(run["minimum"], 1, "{run}");
        let seed = &doc["components"]["schemas"]["Reset"]["properties"]["seed"];
        assert_eq!(seed["maximum"], Value::from(u64::MAX), "{seed}");
        assert!(seed.get("format").is_none(), "{seed}");
        let task = &doc["components"]["schemas"]["CreateEnv"]["properties"]["task"]["enum"];
        assert_eq!(task, &serde_json::json!(actuate_tasks::TaskKind::names()));
        let sources = doc["components"]["schemas"]["LoadPolicy"]["oneOf"]
            .as_array()
            .unwrap();
        assert_eq!(sources.len(), 3);
    }
}
