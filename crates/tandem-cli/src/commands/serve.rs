//! `tandem serve`: the browser tuner ([`tandem_web`]); this only parses the flags and prints.

use std::net::IpAddr;

use anyhow::{Context, Result};

/// Arguments of `tandem serve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Address to listen on; the default, loopback, lets only this machine connect. Requests
    /// are served only with a loopback Host (localhost, 127.0.0.1, [::1]) or this address.
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// TCP port (0: any free port).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Compute budget of one request [s], waiting for a compute slot included; past it the
    /// request is stopped and answered 503 (0.1 to 3600).
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    max_request_seconds: f64,
    /// Time a client has to send a request's headers, and the longest a kept-alive
    /// connection may sit idle [s] (0.1 to 600).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    header_timeout_seconds: f64,
    /// Time a client has to send a request's body once its headers are in [s]; past it 408
    /// and the connection is closed (0.1 to 3600).
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    body_timeout_seconds: f64,
    /// Open connections at most: at the cap the oldest idle one is closed to make room, and
    /// while all are busy further ones wait, unaccepted (1 to 10000).
    #[arg(long, default_value_t = 64)]
    max_connections: usize,
    /// Requests computing at once; others wait within their budget (1 to 1024; default: the
    /// machine's cores, at least 2).
    #[arg(long)]
    max_computations: Option<usize>,
    /// Largest steps x robots of one /api/simulate scenario; past it 422 (1 to 1e12).
    #[arg(long, default_value_t = 200_000_000)]
    max_robot_steps: u64,
    /// Most robots in one /api/simulate scenario; past it 422 (2 to 100000).
    #[arg(long, default_value_t = 100)]
    max_robots: usize,
    /// Largest design cost of one /api/tune, /api/step or /api/region: fastest counts 50,
    /// any other method 1, after repeats are dropped; past it 422 (1 to 1000000).
    #[arg(long, default_value_t = 64)]
    max_design_cost: u64,
}

pub fn run(a: &Args) -> Result<()> {
    let opts = tandem_web::ServeOptions {
        bind: a.bind,
        port: a.port,
    };
    let defaults = tandem_web::Limits::default();
    let limits = tandem_web::Limits {
        max_request_seconds: a.max_request_seconds,
        header_timeout_seconds: a.header_timeout_seconds,
        body_timeout_seconds: a.body_timeout_seconds,
        max_connections: a.max_connections,
        max_computations: a.max_computations.unwrap_or(defaults.max_computations),
        max_robot_steps: a.max_robot_steps,
        max_robots: a.max_robots,
        max_design_cost: a.max_design_cost,
    };
    // Refuse a bad flag before the warning and before binding.
    limits.validate()?;
    if !opts.is_loopback() {
        eprintln!(
            "warning: listening on {}, not a loopback address: anyone who can reach this \
             machine can use the tuner (it has no authentication)",
            a.bind
        );
    }
    tandem_web::serve_with(&opts, &limits, |addr| {
        println!("tandem serve: open http://{addr}/ (Ctrl-C stops)");
    })
    .context("tandem serve")?;
    println!("tandem serve: stopped");
    Ok(())
}
