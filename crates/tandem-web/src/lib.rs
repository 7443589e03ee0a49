//! `tandem serve`: an interactive PI tuner in the browser and its JSON API.
//!
//! One page at `/` (HTML, JavaScript and CSS embedded in the binary with `include_str!`: no
//! CDN, no network; its Content-Security-Policy lets it reach only this server) and a JSON
//! API with the contracts of the CLI's `--json` output:
//!
//! | route | body | answer |
//! | --- | --- | --- |
//! | `POST /api/tune` | `{"plant": {"k", "h", "T"}, "methods": [..], "kp"?, "ki"?, ..}` | what `tandem tune --json` prints |
//! | `POST /api/region` | `{"plant", "sigma"?: [..], "methods"?, "points"?, ..}` | what `tandem region --json` prints |
//! | `POST /api/step` | as `/api/tune` | what `tandem step --json` prints, plus `series` (≤ 2000 points per curve) |
//! | `POST /api/identify` | CSV text (options in the query string) | what `tandem identify FILE --json` prints |
//! | `POST /api/simulate` | scenario TOML | `{"summary": <what simulate --json prints>, "timeseries": ..}` |
//! | `GET /api/scenario` | | the built-in default scenario (TOML) |
//!
//! Every body is parsed here (never from the file system); a bad one gets `400` with
//! `{"error": "<one line>"}`, one larger than its route's limit ([`BodyLimits`]) `413`. The
//! compute of a request is bounded by the CLI's caps (the same validators), runs on a
//! blocking thread, and at most [`max_concurrent_computations`] run at once (others wait).
//! The numbers are the CLI's: both serialise the same report structs of the library crates
//! with the same [`api::json_text`].
//!
//! Units: SI and radians (k in (rad/s)/V, h and T in s, Kp in V/(rad/s), Ki in V/rad).
#![warn(missing_docs)]

pub mod api;

use std::future::Future;
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;

use axum::body::Body;
use axum::extract::{RawQuery, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use http_body_util::{BodyExt, LengthLimitError, Limited};
use thiserror::Error;
use tokio::sync::Semaphore;

/// The page.
const INDEX_HTML: &str = include_str!("../assets/index.html");
/// The page's script (vanilla JavaScript; every number comes from the API).
const APP_JS: &str = include_str!("../assets/app.js");
/// The page's style sheet.
const STYLE_CSS: &str = include_str!("../assets/style.css");

/// Content-Security-Policy of every answer: the page may load and fetch only from this
/// server.
pub const CSP: &str = "default-src 'self'; script-src 'self'; connect-src 'self'; \
    img-src 'self' data: blob:; style-src 'self' 'unsafe-inline'; object-src 'none'; \
    base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

/// Largest request bodies \[bytes\]; larger ones get `413`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BodyLimits;

impl BodyLimits {
    /// JSON bodies of `/api/tune`, `/api/step`, `/api/region`: 64 KiB.
    pub const JSON: usize = 64 << 10;
    /// The CSV body of `/api/identify`: 32 MiB (about a million rows).
    pub const CSV: usize = 32 << 20;
    /// The scenario of `/api/simulate`: the CLI's scenario file cap,
    /// [`tandem_scenario::MAX_SCENARIO_BYTES`] (4 MiB).
    pub const SCENARIO: usize = tandem_scenario::MAX_SCENARIO_BYTES as usize;
}

/// Why the server could not start or stopped.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum WebError {
    /// The address could not be bound (in use, not local, no permission).
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The system's error.
        source: std::io::Error,
    },
    /// The runtime or the connection loop failed.
    #[error("server: {0}")]
    Io(#[from] std::io::Error),
    /// The server thread ended before it told its address.
    #[error("server thread ended before it started listening")]
    NotStarted,
}

/// A refused or failed request: its status and one line for `{"error": ...}`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ApiError {
    /// HTTP status (400, 404, 413 or 500).
    pub status: u16,
    /// What went wrong, one line.
    pub message: String,
}

impl ApiError {
    /// `400 Bad Request`.
    #[must_use]
    pub fn bad_request(message: String) -> Self {
        Self::new(400, message)
    }

    /// `500 Internal Server Error`.
    #[must_use]
    pub fn internal(message: String) -> Self {
        Self::new(500, message)
    }

    /// Any status; the message is folded to one line.
    #[must_use]
    pub fn new(status: u16, message: String) -> Self {
        Self {
            status,
            message: message.split_whitespace().collect::<Vec<_>>().join(" "),
        }
    }
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}", self.status, self.message)
    }
}

impl std::error::Error for ApiError {}

fn with_headers(mut r: Response, content_type: &'static str) -> Response {
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(CSP),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    r
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let body = serde_json::json!({ "error": self.message }).to_string() + "\n";
        with_headers((status, body).into_response(), "application/json")
    }
}

fn json_ok(text: String) -> Response {
    with_headers((StatusCode::OK, text).into_response(), "application/json")
}

/// Requests computing at once, at most: the machine's cores (at least 2).
#[must_use]
pub fn max_concurrent_computations() -> usize {
    std::thread::available_parallelism()
        .map(std::num::NonZeroUsize::get)
        .unwrap_or(2)
        .max(2)
}

#[derive(Clone)]
struct AppState {
    compute: Arc<Semaphore>,
}

/// The body, refused with 413 past `limit` bytes.
async fn read_body(headers: &HeaderMap, body: Body, limit: usize) -> Result<Vec<u8>, ApiError> {
    let too_large = || {
        ApiError::new(
            413,
            format!("request body larger than the limit of {limit} bytes for this route"),
        )
    };
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(too_large());
    }
    match Limited::new(body, limit).collect().await {
        Ok(c) => Ok(c.to_bytes().to_vec()),
        Err(e) if e.downcast_ref::<LengthLimitError>().is_some() => Err(too_large()),
        Err(e) => Err(ApiError::bad_request(format!(
            "cannot read the request body: {e}"
        ))),
    }
}

/// Run `f` on a blocking thread once a compute permit is free.
async fn compute(
    state: &AppState,
    f: impl FnOnce() -> Result<String, ApiError> + Send + 'static,
) -> Response {
    let Ok(permit) = state.compute.clone().acquire_owned().await else {
        return ApiError::internal("server shutting down".into()).into_response();
    };
    let res = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        f()
    })
    .await;
    match res {
        Ok(Ok(text)) => json_ok(text),
        Ok(Err(e)) => e.into_response(),
        Err(_) => {
            ApiError::internal("internal error while computing the answer".into()).into_response()
        }
    }
}

macro_rules! json_route {
    ($name:ident, $f:path) => {
        async fn $name(State(s): State<AppState>, headers: HeaderMap, body: Body) -> Response {
            match read_body(&headers, body, BodyLimits::JSON).await {
                Ok(b) => compute(&s, move || $f(&b)).await,
                Err(e) => e.into_response(),
            }
        }
    };
}

json_route!(tune_route, api::tune);
json_route!(step_route, api::step);
json_route!(region_route, api::region);

async fn identify_route(
    State(s): State<AppState>,
    RawQuery(q): RawQuery,
    headers: HeaderMap,
    body: Body,
) -> Response {
    match read_body(&headers, body, BodyLimits::CSV).await {
        Ok(b) => compute(&s, move || api::identify_csv(&b, q.as_deref())).await,
        Err(e) => e.into_response(),
    }
}

async fn simulate_route(State(s): State<AppState>, headers: HeaderMap, body: Body) -> Response {
    match read_body(&headers, body, BodyLimits::SCENARIO).await {
        Ok(b) => compute(&s, move || api::simulate(&b)).await,
        Err(e) => e.into_response(),
    }
}

/// The HTTP routes: the page, its assets and the API.
pub fn router() -> Router {
    let state = AppState {
        compute: Arc::new(Semaphore::new(max_concurrent_computations())),
    };
    let asset = |text: &'static str, ty: &'static str| {
        move || async move { with_headers(text.into_response(), ty) }
    };
    Router::new()
        .route("/", get(asset(INDEX_HTML, "text/html; charset=utf-8")))
        .route(
            "/app.js",
            get(asset(APP_JS, "text/javascript; charset=utf-8")),
        )
        .route("/style.css", get(asset(STYLE_CSS, "text/css; charset=utf-8")))
        .route(
            "/api/scenario",
            get(asset(
                tandem_scenario::DEFAULT_TOML,
                "text/plain; charset=utf-8",
            )),
        )
        .route("/api/tune", post(tune_route))
        .route("/api/step", post(step_route))
        .route("/api/region", post(region_route))
        .route("/api/identify", post(identify_route))
        .route("/api/simulate", post(simulate_route))
        .fallback(|| async {
            ApiError::new(
                404,
                "no such route: the page is at /, the API at /api/{tune,region,step,identify,simulate}"
                    .into(),
            )
        })
        .with_state(state)
}

/// Where to listen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServeOptions {
    /// Address to bind (default `127.0.0.1`: only this machine can connect).
    pub bind: IpAddr,
    /// TCP port (0: any free port).
    pub port: u16,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            bind: IpAddr::from([127, 0, 0, 1]),
            port: 8080,
        }
    }
}

impl ServeOptions {
    /// Whether only this machine can connect (a loopback address).
    #[must_use]
    pub fn is_loopback(&self) -> bool {
        self.bind.is_loopback()
    }
}

fn runtime() -> Result<tokio::runtime::Runtime, WebError> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?)
}

async fn run(
    opts: ServeOptions,
    ready: impl FnOnce(SocketAddr),
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), WebError> {
    let addr = SocketAddr::new(opts.bind, opts.port);
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|source| WebError::Bind { addr, source })?;
    ready(listener.local_addr()?);
    axum::serve(listener, router())
        .with_graceful_shutdown(shutdown)
        .await?;
    Ok(())
}

/// Ctrl-C (SIGINT) or, on Unix, SIGTERM.
async fn interrupted() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                let mut int = std::pin::pin!(tokio::signal::ctrl_c());
                let mut term = std::pin::pin!(term.recv());
                std::future::poll_fn(|cx| {
                    if int.as_mut().poll(cx).is_ready() || term.as_mut().poll(cx).is_ready() {
                        std::task::Poll::Ready(())
                    } else {
                        std::task::Poll::Pending
                    }
                })
                .await;
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// Serve until Ctrl-C (or SIGTERM), then finish the requests in flight and return.
/// `ready` is called with the bound address once the server listens (the CLI prints it).
pub fn serve(opts: &ServeOptions, ready: impl FnOnce(SocketAddr)) -> Result<(), WebError> {
    runtime()?.block_on(run(*opts, ready, interrupted()))
}

/// A server on a thread of its own, stopped and joined when dropped (for tests, benches and
/// embedding).
#[derive(Debug)]
pub struct RunningServer {
    addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<Result<(), WebError>>>,
}

impl RunningServer {
    /// The address it listens on.
    #[must_use]
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// `http://ADDR`.
    #[must_use]
    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// Stop, finish the requests in flight, and return how the server ended.
    pub fn stop(mut self) -> Result<(), WebError> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Result<(), WebError> {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(WebError::NotStarted),
            None => Ok(()),
        }
    }
}

impl Drop for RunningServer {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}

/// Start a server on its own thread (port 0 picks a free one) and return once it listens.
pub fn spawn(opts: &ServeOptions) -> Result<RunningServer, WebError> {
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let (addr_tx, addr_rx) = std::sync::mpsc::channel();
    let opts = *opts;
    let thread = std::thread::spawn(move || {
        let err_tx = addr_tx.clone();
        let r = runtime().and_then(|rt| {
            rt.block_on(run(
                opts,
                move |a| {
                    let _ = addr_tx.send(Ok(a));
                },
                async move {
                    let _ = rx.await;
                },
            ))
        });
        if let Err(e) = &r {
            let _ = err_tx.send(Err(e.to_string()));
        }
        r
    });
    match addr_rx.recv() {
        Ok(Ok(addr)) => Ok(RunningServer {
            addr,
            stop: Some(tx),
            thread: Some(thread),
        }),
        Ok(Err(_)) | Err(_) => match thread.join() {
            Ok(Err(e)) => Err(e),
            _ => Err(WebError::NotStarted),
        },
    }
}
