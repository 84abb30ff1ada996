//! Extractors whose rejections are [`AppError`]s: JSON bodies with the path of a bad field
//! (serde_path_to_error), query strings likewise, and 413 for bodies over the limit.

use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use serde::de::DeserializeOwned;

use actuate_proto::ServiceErrorCode;

use crate::error::AppError;

/// A JSON body; a bad one is 400 naming the field, an oversized one 413.
pub struct ApiJson<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequest<S> for ApiJson<T> {
    type Rejection = AppError;

    async fn from_request(req: Request, state: &S) -> Result<Self, AppError> {
        let (bytes, json) = body(req, state).await?;
        parse(&bytes, json).map(ApiJson)
    }
}

/// A JSON body that may be left out: an empty body or `null` is `T::default()` (a reset
/// without a seed, say); a body that is there is checked as [`ApiJson`] checks it.
pub struct OptionalJson<T>(pub T);

impl<T: DeserializeOwned + Default, S: Send + Sync> FromRequest<S> for OptionalJson<T> {
    type Rejection = AppError;

    async fn from_request(req: Request, state: &S) -> Result<Self, AppError> {
        let (bytes, json) = body(req, state).await?;
        // No body, or JSON's `null`: the document's optional body is left out either way.
        if bytes.trim_ascii().is_empty() || (json && bytes.trim_ascii() == b"null") {
            return Ok(OptionalJson(T::default()));
        }
        parse(&bytes, json).map(OptionalJson)
    }
}

/// The body's bytes (413 over the limit) and whether it was sent as JSON.
async fn body<S: Send + Sync>(req: Request, state: &S) -> Result<(Bytes, bool), AppError> {
    let json = req
        .headers()
        .get(axum::http::header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    let bytes = Bytes::from_request(req, state).await.map_err(|e| {
        if e.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
            AppError::new(
                ServiceErrorCode::PayloadTooLarge,
                "the body is larger than the limit",
            )
        } else {
            AppError::bad_request("body", e.body_text())
        }
    })?;
    Ok((bytes, json))
}

/// A JSON body as `T`; 400 naming the field when it is not one.
fn parse<T: DeserializeOwned>(bytes: &[u8], json: bool) -> Result<T, AppError> {
    if !json {
        return Err(AppError::bad_request(
            "body",
            "send Content-Type: application/json",
        ));
    }
    // Every body of the API is an object; serde would also read a struct from an array.
    if bytes.trim_ascii_start().first() != Some(&b'{') {
        return Err(AppError::bad_request("body", "must be a JSON object"));
    }
    let mut value: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| AppError::bad_request("body", e.to_string()))?;
    integral_floats_as_integers(&mut value);
    serde_path_to_error::deserialize(value).map_err(|e| rejection(e, "body"))
}

/// JSON Schema's integers include numbers like `830.0` (a zero fractional part); serde reads
/// those only into floats. They become integers here, so an integer field takes them too (a
/// float field takes an integer as it is).
fn integral_floats_as_integers(v: &mut serde_json::Value) {
    use serde_json::Value;
    match v {
        Value::Number(n) => {
            if let Some(f) = n.as_f64().filter(|f| n.is_f64() && f.fract() == 0.0) {
                if (0.0..18_446_744_073_709_551_616.0).contains(&f) {
                    *v = Value::from(f as u64);
                } else if (i64::MIN as f64..0.0).contains(&f) {
                    *v = Value::from(f as i64);
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(integral_floats_as_integers),
        Value::Object(o) => o.values_mut().for_each(integral_floats_as_integers),
        _ => {}
    }
}

/// A query string; a bad parameter is 400 naming it.
pub struct ApiQuery<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for ApiQuery<T> {
    type Rejection = AppError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, AppError> {
        let query = parts.uri.query().unwrap_or("");
        let de = serde_urlencoded::Deserializer::new(form_urlencoded::parse(query.as_bytes()));
        serde_path_to_error::deserialize(de)
            .map(ApiQuery)
            .map_err(|e| rejection(e, "query"))
    }
}

/// 400 naming the field a deserialisation error is about: its path, or for a missing field
/// the path with that field's name (serde reports a missing field at its parent); `whole`
/// (`body`, `query`) for the top level.
fn rejection<E: std::fmt::Display>(e: serde_path_to_error::Error<E>, whole: &str) -> AppError {
    let path = e.path().to_string();
    let message = e.into_inner().to_string();
    let missing = message
        .strip_prefix("missing field `")
        .and_then(|rest| rest.split('`').next());
    let field = match (path.as_str(), missing) {
        (".", Some(name)) => name.to_string(),
        (".", None) => whole.to_string(),
        (parent, Some(name)) => format!("{parent}.{name}"),
        (parent, None) => parent.to_string(),
    };
    AppError::bad_request(field, message)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Outer {
        name: String,
        inner: Vec<Inner>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Inner {
        values: Vec<f32>,
    }

    fn field(json: &str) -> Option<String> {
        let mut de = serde_json::Deserializer::from_str(json);
        let e = serde_path_to_error::deserialize::<_, Outer>(&mut de).unwrap_err();
        rejection(e, "body").0.field
    }

    #[test]
    fn a_missing_field_is_named_itself_not_its_parent() {
        assert_eq!(field(r#"{"inner": []}"#).as_deref(), Some("name"));
        assert_eq!(
            field(r#"{"name": "a", "inner": [{}]}"#).as_deref(),
            Some("inner[0].values")
        );
        assert_eq!(
            field(r#"{"name": 3, "inner": []}"#).as_deref(),
            Some("name")
        );
        assert_eq!(field("3").as_deref(), Some("body"));
    }

    #[derive(Debug, PartialEq, serde::Deserialize)]
    struct Counts {
        seed: u64,
        offset: i32,
        scale: f32,
    }

    #[test]
    fn integral_floats_read_as_integers_and_only_objects_are_bodies() {
        let parsed: Counts =
            parse(br#"{"seed": 830.0, "offset": -2.0, "scale": 2}"#, true).unwrap();
        assert_eq!(
            parsed,
            Counts {
                seed: 830,
                offset: -2,
                scale: 2.0
            }
        );
        let e = parse::<Counts>(br#"{"seed": 1.5, "offset": 0, "scale": 1}"#, true).unwrap_err();
        assert_eq!(e.0.field.as_deref(), Some("seed"));
        let e = parse::<Counts>(b"[830, 0, 1]", true).unwrap_err();
        assert_eq!(e.0.field.as_deref(), Some("body"));
        assert!(parse::<Counts>(br#"{"seed": 1, "offset": 0, "scale": 1}"#, false).is_err());
    }
}
