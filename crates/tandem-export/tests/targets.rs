//! Each exported file checked by an independent reader: the C header compiled by the
//! machine's C compiler and run against `tandem_pi::DigitalPi`, the YAML parsed and its keys
//! checked against ros2_controllers' pid_controller parameter list (Jazzy, ros2_controllers
//! 4.x, `pid_controller/src/pid_controller.yaml`), the TOML parsed back into a `PiConfig`.

use std::process::Command;

use tandem_export::{export, Target, WheelLoop};
use tandem_pi::{DigitalPi, PiConfig, PiGains};
use tandem_plant::Fopdt;

fn wheels() -> Vec<WheelLoop> {
    let w = |name: &str, kp: f64, ki: f64| WheelLoop {
        name: name.into(),
        plant: Fopdt::new(1.0646, 0.084, 0.056).unwrap(),
        method: "fastest".into(),
        gains: PiGains::new(kp, ki).unwrap(),
        sample_period: 0.001,
        voltage_limit: 12.0,
    };
    vec![w("right", 0.2384, 4.214), w("left", 0.2087, 3.7271)]
}

/// The measurement at sample `n`: exact in binary and in C (no libm), saturating the
/// output at times so that the anti-windup branch is exercised.
fn measurement(n: usize) -> f64 {
    ((n * 7919) % 97) as f64 * 0.75 - 40.0
}

fn rust_outputs(w: &WheelLoop, steps: usize, reference: f64) -> Vec<f64> {
    let cfg = PiConfig::new(w.gains, w.sample_period)
        .unwrap()
        .with_limits(-w.voltage_limit, w.voltage_limit)
        .unwrap();
    let mut pi = DigitalPi::new(cfg);
    (0..steps)
        .map(|n| pi.update(reference, measurement(n)))
        .collect()
}

#[test]
fn the_c_header_compiles_and_runs_the_digital_pi_to_1e_12() {
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    if Command::new(&cc).arg("--version").output().is_err() {
        assert!(
            std::env::var("TANDEM_SKIP_CC").is_ok(),
            "no C compiler '{cc}' (set CC, or TANDEM_SKIP_CC=1 to skip this test)"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let ws = wheels();
    std::fs::write(
        dir.path().join("tandem_pi.h"),
        export(Target::CHeader, &ws).unwrap(),
    )
    .unwrap();
    let steps = 400;
    let main = format!(
        "#include <stdio.h>\n#include \"tandem_pi.h\"\n\
         static double measurement(unsigned long n) {{ return (double)((n * 7919UL) % 97UL) * 0.75 - 40.0; }}\n\
         int main(void) {{\n\
           tandem_pi_state r = {{0.0}}, l = {{0.0}};\n\
           for (unsigned long n = 0; n < {steps}UL; n++) {{\n\
             double ur = tandem_pi_update_right(&r, 10.0, measurement(n));\n\
             double ul = tandem_pi_update_left(&l, -5.0, measurement(n));\n\
             printf(\"%.17g %.17g\\n\", ur, ul);\n\
           }}\n\
           return 0;\n\
         }}\n"
    );
    std::fs::write(dir.path().join("main.c"), main).unwrap();
    let exe = dir.path().join("pi");
    let out = Command::new(&cc)
        .args([
            "-std=c99",
            "-O2",
            "-Wall",
            "-Werror",
            "-ffp-contract=off",
            "-o",
        ])
        .arg(&exe)
        .arg(dir.path().join("main.c"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(&exe).output().unwrap();
    assert!(run.status.success());
    let text = String::from_utf8(run.stdout).unwrap();
    let want_r = rust_outputs(&ws[0], steps, 10.0);
    let want_l = rust_outputs(&ws[1], steps, -5.0);
    let mut saturated = 0;
    for (n, line) in text.lines().enumerate() {
        let v: Vec<f64> = line.split(' ').map(|x| x.parse().unwrap()).collect();
        assert!(
            (v[0] - want_r[n]).abs() <= 1e-12,
            "step {n}: {} vs {}",
            v[0],
            want_r[n]
        );
        assert!(
            (v[1] - want_l[n]).abs() <= 1e-12,
            "step {n}: {} vs {}",
            v[1],
            want_l[n]
        );
        saturated += usize::from(v[0].abs() == 12.0) + usize::from(v[1].abs() == 12.0);
    }
    assert_eq!(text.lines().count(), steps);
    assert!(
        saturated > 10,
        "the limits were never reached ({saturated})"
    );
}

/// Every parameter ros2_controllers' Jazzy pid_controller declares
/// (`pid_controller/src/pid_controller.yaml`, ros2_controllers 4.x).
const PID_CONTROLLER_KEYS: [&str; 6] = [
    "dof_names",
    "reference_and_state_dof_names",
    "command_interface",
    "reference_and_state_interfaces",
    "use_external_measured_states",
    "gains",
];
const GAIN_KEYS: [&str; 7] = [
    "p",
    "i",
    "d",
    "antiwindup",
    "i_clamp_max",
    "i_clamp_min",
    "feedforward_gain",
];

#[test]
fn the_ros2_control_yaml_parses_with_the_documented_keys_and_the_design_gains() {
    let ws = wheels();
    let text = export(Target::Ros2Control, &ws).unwrap();
    let v: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).unwrap();
    let params = &v["pid_controller"]["ros__parameters"];
    let map = params.as_mapping().unwrap();
    for k in map.keys() {
        let k = k.as_str().unwrap();
        assert!(PID_CONTROLLER_KEYS.contains(&k), "undocumented key {k}");
    }
    let dofs: Vec<&str> = params["dof_names"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|d| d.as_str().unwrap())
        .collect();
    assert_eq!(dofs, ["right", "left"]);
    for w in &ws {
        let g = &params["gains"][w.name.as_str()];
        for k in g.as_mapping().unwrap().keys() {
            assert!(GAIN_KEYS.contains(&k.as_str().unwrap()), "{k:?}");
        }
        assert_eq!(g["p"].as_f64().unwrap(), w.gains.kp());
        assert_eq!(g["i"].as_f64().unwrap(), w.gains.ki());
        assert_eq!(g["d"].as_f64().unwrap(), 0.0);
        assert_eq!(g["i_clamp_max"].as_f64().unwrap(), 12.0);
        assert_eq!(g["i_clamp_min"].as_f64().unwrap(), -12.0);
        assert_eq!(g["antiwindup"].as_bool(), Some(true));
    }
    assert!(text.contains("update_rate = 1e3 Hz"), "{text}");
}

#[test]
fn the_tandem_pi_toml_builds_the_same_controller() {
    let ws = wheels();
    let text = export(Target::TandemPi, &ws).unwrap();
    let t: toml::Table = toml::from_str(&text).unwrap();
    for w in &ws {
        let s = &t[w.name.as_str()];
        let f = |k: &str| s[k].as_float().unwrap();
        let cfg = PiConfig::new(PiGains::new(f("kp"), f("ki")).unwrap(), f("sample_period"))
            .unwrap()
            .with_limits(f("u_min"), f("u_max"))
            .unwrap();
        let mut pi = DigitalPi::new(cfg);
        let got: Vec<f64> = (0..200).map(|n| pi.update(3.0, measurement(n))).collect();
        assert_eq!(got, rust_outputs(w, 200, 3.0));
        assert_eq!(s["anti_windup"].as_str(), Some("conditional_integration"));
    }
}

#[test]
fn the_rust_constants_name_every_wheel() {
    let text = export(Target::Rust, &wheels()).unwrap();
    for name in [
        "KP_RIGHT",
        "KI_LEFT",
        "TS_RIGHT",
        "U_MIN_LEFT",
        "U_MAX_RIGHT",
    ] {
        assert!(
            text.contains(&format!("pub const {name}: f64 = ")),
            "{name}"
        );
    }
}

#[test]
fn joint_names_become_identifiers_every_target_accepts() {
    assert_eq!(
        tandem_export::identifier("r1_left_wheel_joint"),
        "r1_left_wheel_joint"
    );
    assert_eq!(tandem_export::identifier("wheel-1/left"), "wheel_1_left");
    assert_eq!(tandem_export::identifier("1st"), "_1st");
    assert_eq!(tandem_export::identifier(""), "_");
    assert_eq!(tandem_export::identifier(&"x".repeat(100)).len(), 64);
}
