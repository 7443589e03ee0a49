//! A Zenoh router in between, as on a ROS 2 robot (`rmw_zenohd`): the router of the zenoh
//! project's Python binding (tests/python/router.py) listens on TLS only and asks for a
//! user and password; the formation and both robots are clients of it with their default
//! session (no `--peer`), configured through `--zenoh-config` and `ZENOH_SESSION_CONFIG_URI`
//! as rmw_zenoh nodes are. The certificates come from `openssl` (a throwaway CA). Without
//! `TANDEM_ROS_PYTHON` the test says so and passes, except under CI.

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{free_port, Proc};

fn openssl(dir: &Path, args: &[&str]) {
    let st = Command::new("openssl")
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .expect("openssl");
    assert!(st.success(), "openssl {args:?}");
}

#[test]
fn formation_through_a_tls_router_with_user_password() {
    let Some(python) = std::env::var_os("TANDEM_ROS_PYTHON") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set TANDEM_ROS_PYTHON (see .ci/run)"
        );
        eprintln!("skipped: TANDEM_ROS_PYTHON is not set");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A CA, and a server certificate for 127.0.0.1 and localhost signed by it.
    openssl(
        d,
        &[
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-keyout",
            "ca.key",
            "-out",
            "ca.pem",
            "-days",
            "2",
            "-subj",
            "/CN=tandem test CA",
        ],
    );
    openssl(
        d,
        &[
            "req",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-keyout",
            "server.key",
            "-out",
            "server.csr",
            "-subj",
            "/CN=localhost",
        ],
    );
    std::fs::write(
        d.join("san.ext"),
        "subjectAltName=DNS:localhost,IP:127.0.0.1\n",
    )
    .unwrap();
    openssl(
        d,
        &[
            "x509",
            "-req",
            "-in",
            "server.csr",
            "-CA",
            "ca.pem",
            "-CAkey",
            "ca.key",
            "-CAcreateserial",
            "-out",
            "server.pem",
            "-days",
            "2",
            "-extfile",
            "san.ext",
        ],
    );
    std::fs::write(d.join("users.txt"), "tandem:s3cret\n").unwrap();
    let port = free_port();
    let tls_ep = format!("tls/127.0.0.1:{port}");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/router.py");
    let mut router = Command::new(python)
        .arg(script)
        .args(["--listen", &tls_ep])
        .arg("--cert")
        .arg(d.join("server.pem"))
        .arg("--key")
        .arg(d.join("server.key"))
        .arg("--ca")
        .arg(d.join("ca.pem"))
        .arg("--usrpwd-dictionary")
        .arg(d.join("users.txt"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the Python router");
    let mut line = String::new();
    BufReader::new(router.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert_eq!(line.trim(), "ready");

    // The clients' configuration: the CA, the user, the router's TLS endpoint.
    let client = d.join("client.json5");
    std::fs::write(
        &client,
        format!(
            r#"{{ mode: "client",
                 connect: {{ endpoints: ["{tls_ep}"] }},
                 transport: {{ link: {{ tls: {{ root_ca_certificate: "{}" }} }},
                              auth: {{ usrpwd: {{ user: "tandem", password: "s3cret" }} }} }} }}"#,
            d.join("ca.pem").display()
        ),
    )
    .unwrap();
    let cfg = client.to_str().unwrap();
    let out = d.join("live");
    let formation = Proc::spawn(
        "formation",
        &[
            "formation",
            "--set",
            "simulation.control_period=0.01",
            "--duration",
            "6",
            "--start-timeout",
            "30",
            "--zenoh-config",
            cfg,
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let robot = |name: &'static str| {
        Proc::spawn_env(
            name,
            &["sim-robot", "--name", name, "--duration", "40"],
            &[("ZENOH_SESSION_CONFIG_URI", cfg)],
        )
    };
    let _r1 = robot("r1");
    let _r2 = robot("r2");
    // A client with the wrong password is refused by the router.
    let bad = d.join("bad.json5");
    std::fs::write(
        &bad,
        std::fs::read_to_string(&client)
            .unwrap()
            .replace("s3cret", "wrong"),
    )
    .unwrap();
    let (code, _, err) = common::run_env(
        &["sim-robot", "--name", "r1", "--duration", "1"],
        &[
            ("ZENOH_SESSION_CONFIG_URI", bad.to_str().unwrap()),
            ("ZENOH_ROUTER_CHECK_ATTEMPTS", "2"),
        ],
        Duration::from_secs(30),
    );
    assert_eq!(code, Some(2), "a wrong password was accepted: {err}");

    let (code, stdout, stderr) = formation.wait(Duration::from_secs(60));
    drop(router.stdin.take());
    let _ = router.wait();
    assert_eq!(code, Some(0), "stdout {stdout}\nstderr {stderr}");
    assert!(stderr.contains("client session"), "{stderr}");
    let live: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("live.json")).unwrap()).unwrap();
    assert!(live["control_updates"].as_u64().unwrap() > 500, "{live}");
    assert!(
        live["odometry_received"][0].as_u64().unwrap() > 200,
        "{live}"
    );
    assert!(
        live["odometry_received"][1].as_u64().unwrap() > 200,
        "{live}"
    );
    assert!(live["stale_fraction"].as_f64().unwrap() <= 0.01, "{live}");
}
