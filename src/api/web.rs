//! The dashboard's files (`web/`), compiled into the binary so that `skyhose serve` and
//! `skyhose replay` serve it from anywhere with nothing fetched at run time: `/` is
//! `web/index.html`, `/web/...` the rest. Any other path outside `/api/v1` gets the API's
//! JSON 404.

use axum::http::{HeaderValue, Uri, header};
use axum::response::{IntoResponse, Response};

use super::ApiError;

/// (URL path, media type, contents).
const ASSETS: &[(&str, &str, &[u8])] = &[
    ("/", "text/html; charset=utf-8", include_bytes!("../../web/index.html")),
    ("/web/style.css", "text/css; charset=utf-8", include_bytes!("../../web/style.css")),
    ("/web/app.js", "text/javascript; charset=utf-8", include_bytes!("../../web/app.js")),
    ("/web/view3d.js", "text/javascript; charset=utf-8", include_bytes!("../../web/view3d.js")),
    ("/web/plots.js", "text/javascript; charset=utf-8", include_bytes!("../../web/plots.js")),
    ("/web/panels.js", "text/javascript; charset=utf-8", include_bytes!("../../web/panels.js")),
    ("/web/missions.js", "text/javascript; charset=utf-8", include_bytes!("../../web/missions.js")),
    ("/web/vendor/three.min.js", "text/javascript; charset=utf-8", include_bytes!("../../web/vendor/three.min.js")),
    (
        "/web/vendor/uPlot.iife.min.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../web/vendor/uPlot.iife.min.js"),
    ),
    ("/web/vendor/uPlot.min.css", "text/css; charset=utf-8", include_bytes!("../../web/vendor/uPlot.min.css")),
];

/// The asset at `uri`'s path, or the API's 404.
pub async fn asset(uri: Uri) -> Response {
    let path = if uri.path() == "/index.html" { "/" } else { uri.path() };
    match ASSETS.iter().find(|(p, _, _)| *p == path) {
        Some((_, mime, body)) => {
            let mut r = body.into_response();
            let h = r.headers_mut();
            h.insert(header::CONTENT_TYPE, HeaderValue::from_static(mime));
            // Always revalidated: a rebuilt binary's dashboard is never mixed with a cached one.
            h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
            r
        }
        None => ApiError::new(404, "not_found", format!("no such endpoint: {uri}")).into_response(),
    }
}

#[cfg(test)]
mod tests {
    use super::ASSETS;

    /// Every module the pages import is served (a missing one would only show in a browser).
    #[test]
    fn every_import_and_link_of_the_pages_is_an_asset() {
        let served: Vec<&str> = ASSETS.iter().map(|a| a.0).collect();
        for (path, _, body) in ASSETS.iter().filter(|a| a.1.starts_with("text/html") || a.0.ends_with(".js")) {
            if path.contains("/vendor/") {
                continue;
            }
            let text = std::str::from_utf8(body).unwrap();
            for quote in ["'", "\""] {
                for part in text.split(quote).skip(1).step_by(2) {
                    let local = part.starts_with("./") || part.starts_with("/web/");
                    if local && (part.ends_with(".js") || part.ends_with(".css")) {
                        let url =
                            if let Some(rest) = part.strip_prefix("./") { format!("/web/{rest}") } else { part.into() };
                        assert!(served.contains(&url.as_str()), "{path} refers to {part}, which is not served");
                    }
                }
            }
        }
    }
}
