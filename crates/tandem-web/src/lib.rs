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
//! compute of a request is bounded by the CLI's caps (the same validators) and by the
//! server's admission caps ([`guard`]: `422`), runs on a blocking thread, and at most
//! [`Limits::max_computations`] run at once (others wait). It is stopped, through the
//! library's `*_until` entry points, when its client disconnects, when its budget
//! ([`Limits::max_request_seconds`]) is spent (the client then gets `503`) and when the
//! server stops. Only loopback `Host`s and the page's own `Origin` are served, with the
//! route's `Content-Type` ([`guard`]: `403`, `415`); headers and bodies must arrive within
//! their timeouts (`408` for a body) and open connections are capped.
//! The numbers are the CLI's: both serialise the same report structs of the library crates
//! with the same [`api::json_text`].
//!
//! Units: SI and radians (k in (rad/s)/V, h and T in s, Kp in V/(rad/s), Ki in V/rad).
#![warn(missing_docs)]

pub mod api;
pub mod guard;

use std::future::Future;
use std::net::{IpAddr, SocketAddr};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use axum::body::Body;
use axum::extract::{RawQuery, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use http_body_util::{BodyExt, LengthLimitError, Limited};
use thiserror::Error;
use tokio::sync::{watch, Semaphore};

pub use guard::{BadLimit, Limits};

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
    /// A cap or timeout out of its range.
    #[error(transparent)]
    Limit(#[from] BadLimit),
}

/// A refused or failed request: its status and one line for `{"error": ...}`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ApiError {
    /// HTTP status (400, 403, 404, 408, 413, 415, 422, 500 or 503).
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

/// The default of [`Limits::max_computations`]: the machine's cores (at least 2).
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
    limits: Limits,
    /// Turns `true` when the server stops: computations in flight are cancelled.
    shutdown: watch::Receiver<bool>,
}

/// `v` seconds as a duration, never panicking: NaN and negatives are zero, too large a value
/// is [`Duration::MAX`] (the servers' own entry points validate [`Limits`] first; this is for
/// a [`router_with`] given unchecked ones).
fn secs(v: f64) -> Duration {
    Duration::try_from_secs_f64(v.max(0.0)).unwrap_or(Duration::MAX)
}

/// `d` from now, or a year from now if that overflows.
fn deadline_after(d: Duration) -> tokio::time::Instant {
    let now = tokio::time::Instant::now();
    now.checked_add(d)
        .unwrap_or_else(|| now + Duration::from_secs(365 * 86_400))
}

/// Resolves once `rx` says the server stops (never, if the sender is gone without saying).
async fn stopping(rx: &mut watch::Receiver<bool>) {
    if rx.wait_for(|stop| *stop).await.is_err() {
        std::future::pending::<()>().await;
    }
}

/// `e` with `Connection: close`: the connection is not reused after it.
fn closing(e: ApiError) -> Response {
    let mut r = e.into_response();
    r.headers_mut()
        .insert(header::CONNECTION, HeaderValue::from_static("close"));
    r
}

/// The body, refused with 413 past `limit` bytes and with 408 (closing the connection) if
/// it has not all arrived within `timeout`.
async fn read_body(
    headers: &HeaderMap,
    body: Body,
    limit: usize,
    timeout: Duration,
) -> Result<Vec<u8>, Response> {
    let too_large = || {
        ApiError::new(
            413,
            format!("request body larger than the limit of {limit} bytes for this route"),
        )
        .into_response()
    };
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(too_large());
    }
    match tokio::time::timeout(timeout, Limited::new(body, limit).collect()).await {
        Ok(Ok(c)) => Ok(c.to_bytes().to_vec()),
        Ok(Err(e)) if e.downcast_ref::<LengthLimitError>().is_some() => Err(too_large()),
        Ok(Err(e)) => {
            Err(ApiError::bad_request(format!("cannot read the request body: {e}")).into_response())
        }
        Err(_) => Err(closing(ApiError::new(
            408,
            format!(
                "the request body did not arrive within {} s (--body-timeout-seconds)",
                timeout.as_secs_f64()
            ),
        ))),
    }
}

/// Sets the flag when dropped: a handler whose client went away is dropped by the
/// connection, and its computation stops.
struct StopOnDrop(Arc<AtomicBool>);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

fn shutting_down() -> Response {
    closing(ApiError::new(
        503,
        "the server is shutting down: the request was stopped".into(),
    ))
}

/// Run `f` on a blocking thread once a compute permit is free, within the request's budget.
/// `f` gets the flag that stops it: set when the client disconnects (this future is dropped),
/// when the budget is spent (the answer is then `503`) and when the server stops. The permit
/// is held until `f` returns, so a stopped computation frees its slot only once it has
/// really stopped.
async fn compute(
    state: &AppState,
    f: impl FnOnce(&AtomicBool) -> Result<String, ApiError> + Send + 'static,
) -> Response {
    let budget = state.limits.max_request_seconds;
    let deadline = deadline_after(secs(budget));
    let stop = Arc::new(AtomicBool::new(false));
    let _stop_on_drop = StopOnDrop(stop.clone());
    let mut shutdown = state.shutdown.clone();
    let permit = tokio::select! {
        p = state.compute.clone().acquire_owned() => match p {
            Ok(p) => p,
            Err(_) => return shutting_down(),
        },
        () = tokio::time::sleep_until(deadline) => {
            return ApiError::new(
                503,
                format!(
                    "the server is busy: no compute slot was free within this request's \
                     budget of {budget} s (--max-request-seconds); try again"
                ),
            )
            .into_response();
        }
        () = stopping(&mut shutdown) => return shutting_down(),
    };
    let flag = stop.clone();
    let mut task = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        f(&flag)
    });
    let res = tokio::select! {
        r = &mut task => r,
        () = tokio::time::sleep_until(deadline) => {
            stop.store(true, Ordering::Relaxed);
            return ApiError::new(
                503,
                format!(
                    "the request needed more than this server's compute budget of {budget} s \
                     per request (--max-request-seconds) and was stopped: ask for less work"
                ),
            )
            .into_response();
        }
        () = stopping(&mut shutdown) => {
            stop.store(true, Ordering::Relaxed);
            return shutting_down();
        }
    };
    match res {
        Ok(Ok(text)) => json_ok(text),
        Ok(Err(e)) => e.into_response(),
        Err(_) => {
            ApiError::internal("internal error while computing the answer".into()).into_response()
        }
    }
}

fn body_timeout(s: &AppState) -> Duration {
    secs(s.limits.body_timeout_seconds)
}

/// A JSON route: read the body, admit it by cost (`$admit`), compute (`$f`, stoppable).
macro_rules! json_route {
    ($name:ident, $admit:path, $f:path) => {
        async fn $name(State(s): State<AppState>, headers: HeaderMap, body: Body) -> Response {
            let b = match read_body(&headers, body, BodyLimits::JSON, body_timeout(&s)).await {
                Ok(b) => b,
                Err(r) => return r,
            };
            if let Err(e) = $admit(&b, &s.limits) {
                return e.into_response();
            }
            compute(&s, move |stop| $f(&b, stop)).await
        }
    };
}

json_route!(tune_route, guard::admit_tune, api::tune_until);
json_route!(step_route, guard::admit_tune, api::step_until);
json_route!(region_route, guard::admit_region, api::region_until);

async fn identify_route(
    State(s): State<AppState>,
    RawQuery(q): RawQuery,
    headers: HeaderMap,
    body: Body,
) -> Response {
    match read_body(&headers, body, BodyLimits::CSV, body_timeout(&s)).await {
        // The identification has no stop flag: its work is bounded by the CLI's caps.
        Ok(b) => compute(&s, move |_| api::identify_csv(&b, q.as_deref())).await,
        Err(r) => r,
    }
}

async fn simulate_route(State(s): State<AppState>, headers: HeaderMap, body: Body) -> Response {
    match read_body(&headers, body, BodyLimits::SCENARIO, body_timeout(&s)).await {
        Ok(b) => {
            let limits = s.limits;
            compute(&s, move |stop| {
                api::simulate_until(&b, |v| guard::admit_scenario(v, &limits), stop)
            })
            .await
        }
        Err(r) => r,
    }
}

/// The `Host`, `Origin` and `Content-Type` rules of [`guard`], before any route.
async fn check_request(State(bind): State<IpAddr>, req: Request, next: Next) -> Response {
    let checked = guard::check_origin(req.headers(), req.uri(), bind)
        .and_then(|()| guard::check_content_type(req.method(), req.uri().path(), req.headers()));
    match checked {
        Ok(()) => next.run(req).await,
        Err(e) => closing(e),
    }
}

/// The HTTP routes: the page, its assets and the API, with the default [`Limits`] and only
/// loopback `Host`s served.
pub fn router() -> Router {
    router_with(&Limits::default(), IpAddr::from([127, 0, 0, 1]))
}

/// [`router`] with these limits; `bind` is the address, besides loopback ones, whose `Host`
/// is served.
pub fn router_with(limits: &Limits, bind: IpAddr) -> Router {
    // No sender: never told to stop (the server's own loop uses `app` with its channel).
    let (_, rx) = watch::channel(false);
    app(limits, bind, rx)
}

fn app(limits: &Limits, bind: IpAddr, shutdown: watch::Receiver<bool>) -> Router {
    let state = AppState {
        compute: Arc::new(Semaphore::new(
            limits.max_computations.min(Semaphore::MAX_PERMITS),
        )),
        limits: *limits,
        shutdown,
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
        .layer(axum::middleware::from_fn_with_state(bind, check_request))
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

/// How long connections get to finish once the server stops (their computations are
/// cancelled at once, so they answer `503` within milliseconds).
pub const SHUTDOWN_GRACE: Duration = Duration::from_millis(1000);
/// How long the runtime then waits for blocking threads (a computation without a stop flag
/// is abandoned to the process's exit).
pub const SHUTDOWN_LINGER: Duration = Duration::from_millis(300);
/// Pause after a failed `accept` (out of file descriptors, say) before the next.
const ACCEPT_BACKOFF: Duration = Duration::from_millis(100);

/// One open connection, as the connection cap sees it.
#[derive(Default)]
struct Conn {
    /// Requests of this connection whose answer has not been handed over in full yet.
    busy: AtomicUsize,
    /// Asks the connection to close if it is idle (its slot is wanted).
    evict: tokio::sync::Notify,
}

/// The open connections, oldest first.
#[derive(Default)]
struct Conns {
    next: u64,
    live: std::collections::BTreeMap<u64, Arc<Conn>>,
}

impl Conns {
    /// Ask the oldest idle connection (no request in flight: kept alive between requests,
    /// or still sending its headers) to close; `false` if every one is busy.
    fn evict_oldest_idle(&self) -> bool {
        match self
            .live
            .values()
            .find(|c| c.busy.load(Ordering::Relaxed) == 0)
        {
            Some(c) => {
                c.evict.notify_one();
                true
            }
            None => false,
        }
    }
}

type ConnTable = Arc<std::sync::Mutex<Conns>>;

fn lock(t: &ConnTable) -> std::sync::MutexGuard<'_, Conns> {
    // A panic while holding this lock leaves the table consistent (single inserts/removes).
    t.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Removes a connection from the table when its task ends.
struct Registered(ConnTable, u64);

impl Drop for Registered {
    fn drop(&mut self) {
        lock(&self.0).live.remove(&self.1);
    }
}

/// Counts a request as in flight until dropped (with its answer's body, once written).
struct Busy(Arc<Conn>);

impl Busy {
    fn new(c: &Arc<Conn>) -> Self {
        c.busy.fetch_add(1, Ordering::Relaxed);
        Self(c.clone())
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        self.0.busy.fetch_sub(1, Ordering::Relaxed);
    }
}

/// An answer's body that keeps its request counted as in flight until it is dropped.
struct TrackedBody {
    inner: Body,
    _busy: Busy,
}

impl hyper::body::Body for TrackedBody {
    type Data = hyper::body::Bytes;
    type Error = axum::Error;

    fn poll_frame(
        mut self: std::pin::Pin<&mut Self>,
        cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Option<Result<hyper::body::Frame<Self::Data>, Self::Error>>> {
        std::pin::Pin::new(&mut self.inner).poll_frame(cx)
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> hyper::body::SizeHint {
        self.inner.size_hint()
    }
}

/// How a connection's task ended its wait.
enum ConnEvent {
    Closed,
    Stopping,
    Evicted,
}

/// The accept loop: at most `max_connections` connections, each with hyper's header
/// timeout. At the cap, the oldest idle connection is closed to make room (so idle or
/// half-sent connections cannot lock the page out); when every one is busy, new ones wait,
/// unaccepted, in the kernel's queue. When `shutdown` resolves: stop accepting, cancel every
/// computation, and give connections [`SHUTDOWN_GRACE`] to close.
async fn run(
    opts: ServeOptions,
    limits: Limits,
    ready: impl FnOnce(SocketAddr),
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), WebError> {
    use hyper_util::rt::{TokioIo, TokioTimer};
    use hyper_util::service::TowerToHyperService;

    let addr = SocketAddr::new(opts.bind, opts.port);
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|source| WebError::Bind { addr, source })?;
    ready(listener.local_addr()?);
    let (stop_tx, stop_rx) = watch::channel(false);
    let app = TowerToHyperService::new(app(&limits, opts.bind, stop_rx.clone()));
    let slots = u32::try_from(limits.max_connections).unwrap_or(u32::MAX);
    let permits = Arc::new(Semaphore::new(slots as usize));
    let table = ConnTable::default();
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(secs(limits.header_timeout_seconds));
    let mut shutdown = std::pin::pin!(shutdown);
    'accept: loop {
        let stream = tokio::select! {
            () = &mut shutdown => break,
            r = listener.accept() => match r {
                Ok((s, _)) => s,
                Err(_) => {
                    tokio::time::sleep(ACCEPT_BACKOFF).await;
                    continue;
                }
            },
        };
        let permit = loop {
            if let Ok(p) = permits.clone().try_acquire_owned() {
                break p;
            }
            let evicted = lock(&table).evict_oldest_idle();
            // An evicted connection frees its slot within a poll; with none idle, look again
            // now and then (a busy one may have turned idle).
            let retry = Duration::from_millis(if evicted { 5 } else { 100 });
            tokio::select! {
                () = &mut shutdown => break 'accept,
                p = permits.clone().acquire_owned() => match p {
                    Ok(p) => break p,
                    Err(_) => break 'accept,
                },
                () = tokio::time::sleep(retry) => {}
            }
        };
        let _ = stream.set_nodelay(true);
        let conn_state = Arc::new(Conn::default());
        let id = {
            let mut t = lock(&table);
            t.next += 1;
            let id = t.next;
            t.live.insert(id, conn_state.clone());
            id
        };
        let registered = Registered(table.clone(), id);
        let (app, http, mut stop) = (app.clone(), http.clone(), stop_rx.clone());
        tokio::spawn(async move {
            let _permit = permit;
            let _registered = registered;
            let st = conn_state.clone();
            let svc = hyper::service::service_fn(move |req| {
                let busy = Busy::new(&st);
                let call = hyper::service::Service::call(&app, req);
                async move {
                    let res = call.await?;
                    Ok::<_, std::convert::Infallible>(
                        res.map(|inner| TrackedBody { inner, _busy: busy }),
                    )
                }
            });
            let conn = http.serve_connection(TokioIo::new(stream), svc);
            let mut conn = std::pin::pin!(conn);
            // A client that disconnects mid-request ends `conn` with an error: the handler is
            // dropped and its computation stopped.
            loop {
                let event = tokio::select! {
                    _ = conn.as_mut() => ConnEvent::Closed,
                    () = stopping(&mut stop) => ConnEvent::Stopping,
                    () = conn_state.evict.notified() => ConnEvent::Evicted,
                };
                match event {
                    ConnEvent::Closed => return,
                    ConnEvent::Stopping => {
                        conn.as_mut().graceful_shutdown();
                        let _ = conn.as_mut().await;
                        return;
                    }
                    // Dropping the connection closes it; a request that arrived meanwhile
                    // keeps it.
                    ConnEvent::Evicted if conn_state.busy.load(Ordering::Relaxed) == 0 => return,
                    ConnEvent::Evicted => {}
                }
            }
        });
    }
    drop(listener);
    let _ = stop_tx.send(true);
    // Every connection has ended once all their permits are back.
    let _ = tokio::time::timeout(SHUTDOWN_GRACE, permits.acquire_many(slots)).await;
    Ok(())
}

fn finish(rt: tokio::runtime::Runtime, r: Result<(), WebError>) -> Result<(), WebError> {
    rt.shutdown_timeout(SHUTDOWN_LINGER);
    r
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

/// Serve with the default [`Limits`] until Ctrl-C (or SIGTERM), see [`serve_with`].
pub fn serve(opts: &ServeOptions, ready: impl FnOnce(SocketAddr)) -> Result<(), WebError> {
    serve_with(opts, &Limits::default(), ready)
}

/// Serve until Ctrl-C (or SIGTERM), then stop within about 1.3 s: computations in flight
/// are cancelled (their clients get `503`), connections get [`SHUTDOWN_GRACE`] to close.
/// `ready` is called with the bound address once the server listens (the CLI prints it).
pub fn serve_with(
    opts: &ServeOptions,
    limits: &Limits,
    ready: impl FnOnce(SocketAddr),
) -> Result<(), WebError> {
    limits.validate()?;
    let rt = runtime()?;
    let r = rt.block_on(run(*opts, *limits, ready, interrupted()));
    finish(rt, r)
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

    /// Stop (computations in flight are cancelled, as on SIGTERM) and return how the server
    /// ended.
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

/// Start a server with the default [`Limits`] on its own thread (port 0 picks a free one)
/// and return once it listens.
pub fn spawn(opts: &ServeOptions) -> Result<RunningServer, WebError> {
    spawn_with(opts, &Limits::default())
}

/// [`spawn`] with these limits.
pub fn spawn_with(opts: &ServeOptions, limits: &Limits) -> Result<RunningServer, WebError> {
    limits.validate()?;
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let (addr_tx, addr_rx) = std::sync::mpsc::channel();
    let (opts, limits) = (*opts, *limits);
    let thread = std::thread::spawn(move || {
        let err_tx = addr_tx.clone();
        let r = runtime().and_then(|rt| {
            let r = rt.block_on(run(
                opts,
                limits,
                move |a| {
                    let _ = addr_tx.send(Ok(a));
                },
                async move {
                    let _ = rx.await;
                },
            ));
            finish(rt, r)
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
