//! The browser code, bundled by `build.rs` and embedded: served at `/assets/{name}` with
//! names that change with their content, so they are cached for good.

use axum::extract::Path;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};

/// One file of the bundle.
pub struct Asset {
    /// Its content-hashed name (`main-2KX4T3QF.js`).
    pub name: &'static str,
    /// Its bytes.
    pub bytes: &'static [u8],
}

include!(concat!(env!("OUT_DIR"), "/assets.rs"));

/// The bundle's file ending in `ext` (`.js`, `.css`), if the build made one.
pub fn named(ext: &str) -> Option<&'static str> {
    ASSETS.iter().map(|a| a.name).find(|n| n.ends_with(ext))
}

/// The bundle's script and stylesheet, ~45 KB gzipped in all.
pub fn bundle_bytes() -> usize {
    ASSETS.iter().map(|a| a.bytes.len()).sum()
}

pub(crate) async fn serve(Path(name): Path<String>) -> Response {
    let Some(asset) = ASSETS.iter().find(|a| a.name == name) else {
        return (StatusCode::NOT_FOUND, "no such asset").into_response();
    };
    let kind = if name.ends_with(".js") {
        "text/javascript; charset=utf-8"
    } else if name.ends_with(".css") {
        "text/css; charset=utf-8"
    } else {
        "application/octet-stream"
    };
    (
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "public, max-age=31536000, immutable"),
        ],
        asset.bytes,
    )
        .into_response()
}
