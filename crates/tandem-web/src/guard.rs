//! What keeps `tandem serve` fit for a browser on a shared machine: who may talk to it
//! (`Host`, `Origin`, `Content-Type`), how much work one request may ask for (admission by
//! cost), and the limits of the connection layer ([`Limits`]).
//!
//! * **Host.** Only loopback names (`localhost`, `127.0.0.0/8`, `::1`) and the `--bind`
//!   address are served; anything else gets `403`. A web page cannot make the browser send a
//!   request to this server with its own Host unless it resolved its own name to this
//!   machine (DNS rebinding): that request carries the page's name, and is refused.
//! * **Origin.** A request with an `Origin` header other than the page's own
//!   (`http://` + the request's `Host`) gets `403`: another site's script can send requests
//!   here, and this check refuses them (and any `Origin: null`). Clients that send no
//!   `Origin` (curl, the CLI's tests, a browser opening the page) are served.
//! * **Content-Type.** `POST` bodies must be declared as one of the API's types, each
//!   route documenting its own: `application/json` (`/api/tune`, `/api/step`,
//!   `/api/region`), `text/csv` (`/api/identify`), `application/toml` (`/api/simulate`);
//!   parameters such as `; charset=utf-8` are allowed. Anything else, notably `text/plain`
//!   and the form encodings, which a page may send to any host without a CORS preflight, gets
//!   `415`. (None of the three may be sent cross-site without a preflight, which the `Origin`
//!   rule refuses, so a route does not insist on its own.)
//! * **Cost.** A formation run costs `steps × robots` robot-steps ([`admit_scenario`]); a
//!   tuning request costs its de-duplicated designs, `fastest` weighted
//!   ([`design_cost`]). Past a cap: `422`, naming the cap and its flag.

use std::net::IpAddr;

use axum::http::{header, HeaderMap, Method as HttpMethod, Uri};
use tandem_scenario::ValidScenario;
use tandem_tuning::Method;

use crate::api::{RegionRequest, TuneRequest};
use crate::ApiError;

/// Cost of one `fastest` design in [`design_cost`] units (a closed-form rule's analysis is
/// 1): `fastest` searches a 64 × 40 grid, its edges and six zooms before its converged
/// re-check. Measured through `/api/tune` on `seed-right` (release build, 2 cores under
/// load, `bench/serve_guards.py server`, three runs): `["fastest"]` 217 to 557 ms,
/// `["all"]` (five rules) 27 to 44 ms, one request's overhead about 5 ms: 48 to 85 rules to
/// a search.
pub const FASTEST_COST: u64 = 50;

/// The server's caps and timeouts (the flags of `tandem serve`; [`Limits::default`] holds
/// their defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Compute budget of one request, from its body read to its answer, including any wait
    /// for a compute slot \[s\] (`--max-request-seconds`, default 10). Past it: `503`.
    pub max_request_seconds: f64,
    /// Time a client has to send a request's headers, and the longest a kept-alive
    /// connection may sit idle \[s\] (`--header-timeout-seconds`, default 5).
    pub header_timeout_seconds: f64,
    /// Time a client has to send a request's body once its headers are in \[s\]
    /// (`--body-timeout-seconds`, default 10). Past it: `408`, and the connection is closed.
    pub body_timeout_seconds: f64,
    /// Open connections at most (`--max-connections`, default 64): at the cap the oldest
    /// idle one is closed to make room; while all are busy, more wait, unaccepted, in the
    /// kernel's queue.
    pub max_connections: usize,
    /// Requests computing at once (`--max-computations`, default
    /// [`crate::max_concurrent_computations`]); others wait for a slot within their budget.
    pub max_computations: usize,
    /// Largest `steps × robots` of one `/api/simulate` (`--max-robot-steps`, default 2e8:
    /// 10 s at 50 ns a robot-step, a third of the engine's fastest rate measured, so a run
    /// over it cannot finish within the default budget).
    pub max_robot_steps: u64,
    /// Most robots in one `/api/simulate` scenario (`--max-robots`, default 100).
    pub max_robots: usize,
    /// Largest [`design_cost`] of one `/api/tune`, `/api/step` or `/api/region`
    /// (`--max-design-cost`, default 64: every de-duplicated method list fits, the largest,
    /// five rules, manual and fastest, costing 56; a lower cap refuses `fastest`).
    pub max_design_cost: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_request_seconds: 10.0,
            header_timeout_seconds: 5.0,
            body_timeout_seconds: 10.0,
            max_connections: 64,
            max_computations: crate::max_concurrent_computations(),
            max_robot_steps: 200_000_000,
            max_robots: 100,
            max_design_cost: 64,
        }
    }
}

/// A [`Limits`] field out of its range: the flag, the value and the range accepted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("--{flag} = {value} is out of range: accepted {accepted}")]
pub struct BadLimit {
    /// The flag of `tandem serve`.
    pub flag: &'static str,
    /// The value given.
    pub value: String,
    /// The range accepted.
    pub accepted: &'static str,
}

impl Limits {
    /// Check every field's range; the error names the flag.
    pub fn validate(&self) -> Result<(), BadLimit> {
        fn seconds(
            flag: &'static str,
            v: f64,
            max: f64,
            accepted: &'static str,
        ) -> Result<(), BadLimit> {
            if v.is_finite() && v >= 0.1 && v <= max {
                Ok(())
            } else {
                Err(BadLimit {
                    flag,
                    value: v.to_string(),
                    accepted,
                })
            }
        }
        fn count(
            flag: &'static str,
            v: u64,
            lo: u64,
            hi: u64,
            accepted: &'static str,
        ) -> Result<(), BadLimit> {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(BadLimit {
                    flag,
                    value: v.to_string(),
                    accepted,
                })
            }
        }
        seconds(
            "max-request-seconds",
            self.max_request_seconds,
            3600.0,
            "0.1 to 3600 s",
        )?;
        seconds(
            "header-timeout-seconds",
            self.header_timeout_seconds,
            600.0,
            "0.1 to 600 s",
        )?;
        seconds(
            "body-timeout-seconds",
            self.body_timeout_seconds,
            3600.0,
            "0.1 to 3600 s",
        )?;
        count(
            "max-connections",
            self.max_connections as u64,
            1,
            10_000,
            "1 to 10000",
        )?;
        count(
            "max-computations",
            self.max_computations as u64,
            1,
            1024,
            "1 to 1024",
        )?;
        count(
            "max-robot-steps",
            self.max_robot_steps,
            1,
            1_000_000_000_000,
            "1 to 1e12",
        )?;
        count(
            "max-robots",
            self.max_robots as u64,
            2,
            100_000,
            "2 to 100000",
        )?;
        count(
            "max-design-cost",
            self.max_design_cost,
            1,
            1_000_000,
            "1 to 1000000",
        )
    }
}

/// The host part of a `Host` value or URI authority, without port or brackets, lowercase and
/// without a final dot.
fn host_name(authority: &str) -> String {
    let a = authority.trim();
    let host = if let Some(rest) = a.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        match a.rsplit_once(':') {
            Some((h, port)) if port.bytes().all(|b| b.is_ascii_digit()) => h,
            _ => a,
        }
    };
    host.trim_end_matches('.').to_ascii_lowercase()
}

/// Whether `authority` (`name[:port]`) names this server: a loopback name or address, or
/// `bind`.
#[must_use]
pub fn host_allowed(authority: &str, bind: IpAddr) -> bool {
    let host = host_name(authority);
    if host == "localhost" {
        return true;
    }
    match host.parse::<IpAddr>() {
        Ok(ip) => {
            let ip = ip.to_canonical();
            ip.is_loopback() || (ip == bind.to_canonical() && !bind.is_unspecified())
        }
        Err(_) => false,
    }
}

fn forbidden(message: String) -> ApiError {
    ApiError::new(403, message)
}

/// The `Host` and `Origin` rules (see the module docs): `Err` with `403` (or `400` for a
/// request without a usable `Host`).
pub fn check_origin(headers: &HeaderMap, uri: &Uri, bind: IpAddr) -> Result<(), ApiError> {
    let host = match headers.get(header::HOST).map(|v| v.to_str()) {
        Some(Ok(h)) => h.to_string(),
        Some(Err(_)) => return Err(ApiError::bad_request("the Host header is not text".into())),
        None => match uri.authority() {
            Some(a) => a.as_str().to_string(),
            None => {
                return Err(ApiError::bad_request(
                    "no Host header: send Host: 127.0.0.1:PORT (or localhost:PORT)".into(),
                ))
            }
        },
    };
    let refused = |what: &str, value: &str| {
        let shown: String = host_name(value).chars().take(100).collect();
        forbidden(format!(
            "{what} '{shown}' is not served: this server answers only Host values that are \
             loopback (localhost, 127.0.0.1, [::1]) or its --bind address {bind}"
        ))
    };
    if !host_allowed(&host, bind) {
        return Err(refused("Host", &host));
    }
    if let Some(a) = uri.authority() {
        if !host_allowed(a.as_str(), bind) {
            return Err(refused("request target", a.as_str()));
        }
    }
    if let Some(origin) = headers.get(header::ORIGIN) {
        let origin = origin.to_str().unwrap_or("");
        let own = format!("http://{host}");
        if !origin.eq_ignore_ascii_case(&own) {
            let shown: String = origin.chars().take(100).collect();
            return Err(forbidden(format!(
                "Origin '{shown}' is not this page's own ({own}): requests from other sites \
                 are refused"
            )));
        }
    }
    Ok(())
}

/// The body types of the API: `POST` bodies must be declared as one of them.
pub const BODY_TYPES: [&str; 3] = ["application/json", "text/csv", "application/toml"];

/// The `Content-Type` documented for a `POST` to `path`, for the API's routes.
#[must_use]
pub fn content_type_for(path: &str) -> Option<&'static str> {
    match path {
        "/api/tune" | "/api/step" | "/api/region" => Some("application/json"),
        "/api/identify" => Some("text/csv"),
        "/api/simulate" => Some("application/toml"),
        _ => None,
    }
}

/// The `Content-Type` rule (see the module docs): `Err` with `415`.
pub fn check_content_type(
    method: &HttpMethod,
    path: &str,
    headers: &HeaderMap,
) -> Result<(), ApiError> {
    if method != HttpMethod::POST {
        return Ok(());
    }
    let Some(want) = content_type_for(path) else {
        return Ok(());
    };
    let got = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let media = got.split(';').next().unwrap_or("").trim();
    if BODY_TYPES.iter().any(|t| media.eq_ignore_ascii_case(t)) {
        return Ok(());
    }
    let got: String = if got.is_empty() {
        "none".into()
    } else {
        format!("'{}'", got.chars().take(100).collect::<String>())
    };
    Err(ApiError::new(
        415,
        format!(
            "POST {path} needs Content-Type: {want} (the API takes {}), got {got}",
            BODY_TYPES.join(", ")
        ),
    ))
}

/// Cost units of a de-duplicated method list: [`FASTEST_COST`] for `fastest`, 1 for every
/// other method.
#[must_use]
pub fn design_cost(methods: &[Method]) -> u64 {
    methods
        .iter()
        .map(|m| match m {
            Method::Fastest(_) => FASTEST_COST,
            _ => 1,
        })
        .sum()
}

fn admit_methods(methods: &[Method], limits: &Limits) -> Result<(), ApiError> {
    let cost = design_cost(methods);
    if cost <= limits.max_design_cost {
        return Ok(());
    }
    let names: Vec<&str> = methods.iter().map(|m| m.name().name()).collect();
    Err(ApiError::new(
        422,
        format!(
            "methods: {} costs {cost} design units (fastest {FASTEST_COST}, any other method \
             1), above this server's cap of {} (--max-design-cost): ask for fewer methods",
            names.join(", "),
            limits.max_design_cost
        ),
    ))
}

/// Admission of a `/api/tune` or `/api/step` body by the cost of its expanded,
/// de-duplicated method list. A body that does not parse is let through: the route answers
/// it with its own `400`.
pub fn admit_tune(body: &[u8], limits: &Limits) -> Result<(), ApiError> {
    let Ok(req) = serde_json::from_slice::<TuneRequest>(body) else {
        return Ok(());
    };
    match req.methods() {
        Ok(m) => admit_methods(&m, limits),
        Err(_) => Ok(()),
    }
}

/// Admission of a `/api/region` body by the cost of the designs it marks (the region
/// itself is bounded by [`crate::api::MAX_REGION_VERTICES`]).
pub fn admit_region(body: &[u8], limits: &Limits) -> Result<(), ApiError> {
    let Ok(req) = serde_json::from_slice::<RegionRequest>(body) else {
        return Ok(());
    };
    match req.methods() {
        Ok(m) => admit_methods(&m, limits),
        Err(_) => Ok(()),
    }
}

/// Admission of a validated scenario: at most [`Limits::max_robots`] robots and
/// [`Limits::max_robot_steps`] robot-steps (`steps × robots`). `Err` with `422`.
pub fn admit_scenario(valid: &ValidScenario, limits: &Limits) -> Result<(), ApiError> {
    let robots = valid.config().robots.len();
    if robots > limits.max_robots {
        return Err(ApiError::new(
            422,
            format!(
                "scenario: {robots} robots, above this server's cap of {} robots \
                 (--max-robots)",
                limits.max_robots
            ),
        ));
    }
    let steps = valid.steps() as u64;
    let cost = steps.saturating_mul(robots as u64);
    if cost > limits.max_robot_steps {
        return Err(ApiError::new(
            422,
            format!(
                "scenario: {steps} steps x {robots} robots = {cost} robot-steps, above this \
                 server's cap of {} robot-steps (--max-robot-steps): shorten \
                 simulation.duration, lengthen simulation.step or use fewer robots",
                limits.max_robot_steps
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_and_bind_hosts_only() {
        let lo: IpAddr = [127, 0, 0, 1].into();
        for ok in [
            "localhost",
            "LOCALHOST:8080",
            "localhost.:1",
            "127.0.0.1",
            "127.0.0.1:8080",
            "127.1.2.3:80",
            "[::1]:8080",
            "[::ffff:127.0.0.1]:8080",
        ] {
            assert!(host_allowed(ok, lo), "{ok}");
        }
        for bad in [
            "evil.example",
            "evil.example:8080",
            "localhost.evil.example",
            "127.0.0.1.evil.example",
            "10.0.0.5:8080",
            "0.0.0.0:8080",
            "",
        ] {
            assert!(!host_allowed(bad, lo), "{bad}");
        }
        let lan: IpAddr = [10, 0, 0, 5].into();
        assert!(host_allowed("10.0.0.5:8080", lan));
        assert!(!host_allowed("0.0.0.0:8080", [0, 0, 0, 0].into()));
    }

    #[test]
    fn content_types_by_route() {
        let mut h = HeaderMap::new();
        let post = HttpMethod::POST;
        assert_eq!(
            check_content_type(&post, "/api/tune", &h)
                .unwrap_err()
                .status,
            415
        );
        h.insert(
            header::CONTENT_TYPE,
            "application/json; charset=utf-8".parse().unwrap(),
        );
        assert!(check_content_type(&post, "/api/tune", &h).is_ok());
        h.insert(header::CONTENT_TYPE, "Application/TOML".parse().unwrap());
        assert!(check_content_type(&post, "/api/simulate", &h).is_ok());
        assert!(check_content_type(&HttpMethod::GET, "/api/simulate", &h).is_ok());
        h.insert(header::CONTENT_TYPE, "text/plain".parse().unwrap());
        let e = check_content_type(&post, "/api/identify", &h).unwrap_err();
        assert!(
            e.message.contains("text/csv") && e.message.contains("text/plain"),
            "{e}"
        );
    }

    #[test]
    fn limits_name_the_flag() {
        assert!(Limits::default().validate().is_ok());
        let l = Limits {
            max_request_seconds: 0.0,
            ..Limits::default()
        };
        let e = l.validate().unwrap_err();
        assert_eq!(e.flag, "max-request-seconds");
        assert!(e.to_string().contains("0.1 to 3600 s"), "{e}");
        let l = Limits {
            max_robots: 1,
            ..Limits::default()
        };
        assert_eq!(l.validate().unwrap_err().flag, "max-robots");
    }

    #[test]
    fn every_deduplicated_list_fits_the_default_design_cap() {
        let mut all: Vec<Method> = Method::all_rules().to_vec();
        all.push(Method::Manual { kp: 1.0, ki: 1.0 });
        all.push(Method::Fastest(Default::default()));
        assert_eq!(design_cost(&all), 6 + FASTEST_COST);
        assert!(admit_methods(&all, &Limits::default()).is_ok());
        let tight = Limits {
            max_design_cost: 10,
            ..Limits::default()
        };
        let e = admit_methods(&all, &tight).unwrap_err();
        assert_eq!(e.status, 422);
        assert!(e.message.contains("--max-design-cost"), "{e}");
    }
}
