//! `tandem serve`: the browser tuner ([`tandem_web`]); this only parses the flags and prints.

use std::net::IpAddr;

use anyhow::{Context, Result};

/// Arguments of `tandem serve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Address to listen on; the default, loopback, lets only this machine connect.
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// TCP port (0: any free port).
    #[arg(long, default_value_t = 8080)]
    port: u16,
}

pub fn run(a: &Args) -> Result<()> {
    let opts = tandem_web::ServeOptions {
        bind: a.bind,
        port: a.port,
    };
    if !opts.is_loopback() {
        eprintln!(
            "warning: listening on {}, not a loopback address: anyone who can reach this \
             machine can use the tuner (it has no authentication)",
            a.bind
        );
    }
    tandem_web::serve(&opts, |addr| {
        println!("tandem serve: open http://{addr}/ (Ctrl-C stops)");
    })
    .context("tandem serve")?;
    println!("tandem serve: stopped");
    Ok(())
}
