//! Wheel PI designs as files for the controllers that run them.
//!
//! Every target runs the same discrete PI as [`tandem_pi::DigitalPi`] with conditional
//! integration: `e = r − y`, `u = Kp e + I`, `u_sat = clamp(u, u_min, u_max)`, and the
//! integral advances `I += Ki Ts e` unless the output is saturated and the step would push it
//! further in (Åström & Hägglund, *Advanced PID Control*, 2006, §3.5). Units are explicit
//! in every file: `Kp` V/(rad/s), `Ki` V/rad, `Ts` s, limits V.
//!
//! - [`Target::Ros2Control`]: a parameter file for ros2_controllers' `pid_controller` as
//!   released for Jazzy (ros2_controllers 4.x, parameters of
//!   `pid_controller/src/pid_controller.yaml`: `dof_names`, `command_interface`,
//!   `reference_and_state_interfaces`, `gains.<dof>.{p, i, d, antiwindup, i_clamp_max,
//!   i_clamp_min, feedforward_gain}`). That controller has no output clamp, so the
//!   integral clamp is set to the voltage limit; its period is the controller manager's
//!   `update_rate`, stated in a comment.
//! - [`Target::TandemPi`]: a TOML table per wheel for `tandem_pi::PiConfig`.
//! - [`Target::Rust`]: `const`s for `tandem_pi`.
//! - [`Target::CHeader`]: `#define`s and a `static inline` step function for a
//!   microcontroller.

#![warn(missing_docs)]

use std::fmt::Write as _;

use tandem_pi::PiGains;
use tandem_plant::Fopdt;

/// Why an export was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum ExportError {
    /// No wheel to export.
    #[error("nothing to export: no wheel design")]
    Empty,
    /// A wheel name that is not an identifier (letters, digits, `_`; not starting with a
    /// digit; 1 to 64 characters), or a name given twice.
    #[error("wheel name '{0}': use 1 to 64 letters, digits or '_', not starting with a digit, each name once")]
    BadName(String),
    /// A parameter out of range.
    #[error("{name} = {value}: {accepted}")]
    OutOfRange {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The accepted range.
        accepted: &'static str,
    },
}

/// The file formats tandem writes a design in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// ros2_controllers' `pid_controller` parameter YAML (Jazzy).
    Ros2Control,
    /// A TOML configuration of `tandem_pi::DigitalPi`.
    TandemPi,
    /// Rust `const`s for `tandem_pi`.
    Rust,
    /// A C header: `#define`s and a `static inline` step function.
    CHeader,
}

impl Target {
    /// Every target with its name on the command line.
    pub const ALL: [(&'static str, Target); 4] = [
        ("ros2-control", Target::Ros2Control),
        ("tandem-pi", Target::TandemPi),
        ("rust", Target::Rust),
        ("c-header", Target::CHeader),
    ];

    /// The target named `name` (`ros2-control`, `tandem-pi`, `rust`, `c-header`).
    #[must_use]
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, t)| t)
    }
}

/// One wheel's loop: its plant, the PI designed for it and how that PI runs.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelLoop {
    /// Wheel (joint) name, an identifier.
    pub name: String,
    /// The plant the design assumed.
    pub plant: Fopdt,
    /// The design method, in words (e.g. `fastest`).
    pub method: String,
    /// The gains.
    pub gains: PiGains,
    /// The loop period the design assumed \[s\].
    pub sample_period: f64,
    /// Output limit \[V\]: the command is clamped to `[-voltage_limit, voltage_limit]`.
    pub voltage_limit: f64,
}

fn check(wheels: &[WheelLoop]) -> Result<(), ExportError> {
    if wheels.is_empty() {
        return Err(ExportError::Empty);
    }
    for (i, w) in wheels.iter().enumerate() {
        let ok = !w.name.is_empty()
            && w.name.len() <= 64
            && w.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
            && !w.name.starts_with(|c: char| c.is_ascii_digit())
            && !wheels[..i].iter().any(|v| v.name == w.name);
        if !ok {
            return Err(ExportError::BadName(w.name.chars().take(64).collect()));
        }
        if !(w.sample_period.is_finite() && w.sample_period > 0.0) {
            return Err(ExportError::OutOfRange {
                name: "sample_period",
                value: w.sample_period,
                accepted: "finite and > 0 s",
            });
        }
        if !(w.voltage_limit.is_finite() && w.voltage_limit > 0.0) {
            return Err(ExportError::OutOfRange {
                name: "voltage_limit",
                value: w.voltage_limit,
                accepted: "finite and > 0 V",
            });
        }
    }
    Ok(())
}

/// A number as text that reads back to the same `f64` in YAML, TOML, Rust and C
/// (Rust's shortest round-trip form, always with a decimal point or an exponent).
fn lit(v: f64) -> String {
    // `{:e}` gives e.g. `2.5e-1` or `1e0`: valid in all four languages.
    format!("{v:e}")
}

fn provenance(w: &WheelLoop, comment: &str) -> String {
    format!(
        "{comment} wheel {}: PI by tandem, method {}, for the plant G(s) = k e^(-h s) / (T s + 1)\n\
         {comment}   with k = {} (rad/s)/V, h = {} s, T = {} s; loop period Ts = {} s.\n",
        w.name,
        w.method,
        w.plant.k(),
        w.plant.h(),
        w.plant.t(),
        w.sample_period
    )
}

const DISCRETISATION: &str = "u[n] = Kp e[n] + I[n], clamped to [u_min, u_max]; \
I[n+1] = I[n] + Ki Ts e[n] unless the output is clamped and the step pushes it further \
(conditional integration, forward-Euler integral, zero-order-hold output)";

/// The file for `target`, holding every wheel of `wheels`.
pub fn export(target: Target, wheels: &[WheelLoop]) -> Result<String, ExportError> {
    check(wheels)?;
    Ok(match target {
        Target::Ros2Control => ros2_control(wheels),
        Target::TandemPi => tandem_pi_toml(wheels),
        Target::Rust => rust_consts(wheels),
        Target::CHeader => c_header(wheels),
    })
}

/// A joint name as an export identifier (the [`WheelLoop::name`] every target accepts):
/// ASCII letters, digits and `_` kept, any other character `_`, at most 64 characters, a
/// leading digit or an empty name prefixed with `_`.
#[must_use]
pub fn identifier(joint: &str) -> String {
    let mut s: String = joint
        .chars()
        .take(64)
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
        s.truncate(64);
    }
    s
}

/// The relative difference of a target's loop period from the design's, when above 10 %:
/// the design's margins and settling time hold for the period it assumed.
#[must_use]
pub fn period_mismatch(design_period: f64, target_period: f64) -> Option<f64> {
    let rel = (target_period - design_period).abs() / design_period;
    (rel > 0.10).then_some(rel)
}

fn ros2_control(wheels: &[WheelLoop]) -> String {
    let mut s = String::from(
        "# ros2_controllers pid_controller parameters (Jazzy, ros2_controllers 4.x), written by tandem.\n\
         # Units: p [V/(rad/s)], i [V/rad], clamps [V]; the reference and the state are wheel\n\
         # speeds [rad/s], the command is a voltage (an effort-like command interface).\n",
    );
    for w in wheels {
        s += &provenance(w, "#");
    }
    let ts = wheels[0].sample_period;
    let _ = writeln!(
        s,
        "# The design assumed a loop period of {} s: run the controller manager at\n\
         # update_rate = {} Hz. pid_controller has no output clamp in Jazzy: the integral\n\
         # clamp is the voltage limit, and the hardware must clamp the command itself.\n\
         # Discretisation assumed: {DISCRETISATION}.",
        lit(ts),
        lit(1.0 / ts)
    );
    s += "pid_controller:\n  ros__parameters:\n";
    let names: Vec<&str> = wheels.iter().map(|w| w.name.as_str()).collect();
    let _ = writeln!(s, "    dof_names: [{}]", names.join(", "));
    s += "    command_interface: effort\n";
    s += "    reference_and_state_interfaces: [velocity]\n";
    s += "    gains:\n";
    for w in wheels {
        let _ = writeln!(
            s,
            "      {}:\n        p: {}\n        i: {}\n        d: 0.0\n        feedforward_gain: 0.0\n        antiwindup: true\n        i_clamp_max: {}\n        i_clamp_min: {}",
            w.name,
            lit(w.gains.kp()),
            lit(w.gains.ki()),
            lit(w.voltage_limit),
            lit(-w.voltage_limit)
        );
    }
    s
}

fn tandem_pi_toml(wheels: &[WheelLoop]) -> String {
    let mut s = String::from(
        "# tandem_pi::PiConfig per wheel, written by tandem: PiConfig::new(PiGains::new(kp, ki)?,\n\
         # sample_period)?.with_limits(u_min, u_max)? with conditional integration.\n\
         # Units: kp [V/(rad/s)], ki [V/rad], sample_period [s], u_min and u_max [V].\n",
    );
    let _ = writeln!(s, "# Discretisation: {DISCRETISATION}.");
    for w in wheels {
        s += &provenance(w, "#");
        let _ = writeln!(
            s,
            "[{}]\nkp = {}\nki = {}\nsample_period = {}\nu_min = {}\nu_max = {}\nanti_windup = \"conditional_integration\"\n",
            w.name,
            lit(w.gains.kp()),
            lit(w.gains.ki()),
            lit(w.sample_period),
            lit(-w.voltage_limit),
            lit(w.voltage_limit)
        );
    }
    s
}

fn suffix(w: &WheelLoop, many: bool) -> String {
    if many {
        format!("_{}", w.name.to_ascii_uppercase())
    } else {
        String::new()
    }
}

fn rust_consts(wheels: &[WheelLoop]) -> String {
    let many = wheels.len() > 1;
    let mut s = String::from(
        "// tandem_pi constants, written by tandem. Build the controller with\n\
         // DigitalPi::new(PiConfig::new(PiGains::new(KP, KI)?, TS)?.with_limits(U_MIN, U_MAX)?).\n",
    );
    let _ = writeln!(s, "// Discretisation: {DISCRETISATION}.");
    for w in wheels {
        s += &provenance(w, "//");
        let x = suffix(w, many);
        let _ = writeln!(
            s,
            "/// Proportional gain [V/(rad/s)].\npub const KP{x}: f64 = {};\n\
             /// Integral gain [V/rad].\npub const KI{x}: f64 = {};\n\
             /// Loop period [s].\npub const TS{x}: f64 = {};\n\
             /// Lower output limit [V].\npub const U_MIN{x}: f64 = {};\n\
             /// Upper output limit [V].\npub const U_MAX{x}: f64 = {};\n",
            lit(w.gains.kp()),
            lit(w.gains.ki()),
            lit(w.sample_period),
            lit(-w.voltage_limit),
            lit(w.voltage_limit)
        );
    }
    s
}

fn c_header(wheels: &[WheelLoop]) -> String {
    let many = wheels.len() > 1;
    let mut s = String::from(
        "/* PI wheel-speed loops, written by tandem. Units: KP [V/(rad/s)], KI [V/rad],\n\
         \x20* TS [s], U_MIN and U_MAX [V]; reference and measurement in rad/s, output in V.\n",
    );
    let _ = writeln!(s, " * Discretisation: {DISCRETISATION}.");
    for w in wheels {
        s += &provenance(w, " *");
    }
    s += " */\n#ifndef TANDEM_PI_H\n#define TANDEM_PI_H\n\n";
    for w in wheels {
        let x = suffix(w, many);
        let _ = writeln!(
            s,
            "#define TANDEM_PI_KP{x} ({}) /* V/(rad/s) */\n\
             #define TANDEM_PI_KI{x} ({}) /* V/rad */\n\
             #define TANDEM_PI_TS{x} ({}) /* s */\n\
             #define TANDEM_PI_U_MIN{x} ({}) /* V */\n\
             #define TANDEM_PI_U_MAX{x} ({}) /* V */\n",
            lit(w.gains.kp()),
            lit(w.gains.ki()),
            lit(w.sample_period),
            lit(-w.voltage_limit),
            lit(w.voltage_limit)
        );
    }
    s += "/* The controller's state: the integral I [V]. Start it at 0. */\n\
          typedef struct { double integral; } tandem_pi_state;\n\n\
          /* One sample: the output to apply [V]; the state advances. */\n\
          static inline double tandem_pi_step(tandem_pi_state *s, double kp, double ki_ts,\n\
          \x20                                   double u_min, double u_max,\n\
          \x20                                   double reference, double measurement) {\n\
          \x20   double e = reference - measurement;\n\
          \x20   double u = kp * e + s->integral;\n\
          \x20   double u_sat = u < u_min ? u_min : (u > u_max ? u_max : u);\n\
          \x20   double step = ki_ts * e;\n\
          \x20   int pushes_in = (u > u_sat && step > 0.0) || (u < u_sat && step < 0.0);\n\
          \x20   if (!pushes_in) s->integral += step;\n\
          \x20   return u_sat;\n\
          }\n\n";
    for w in wheels {
        let x = suffix(w, many);
        let lower = x.to_ascii_lowercase();
        let _ = writeln!(
            s,
            "/* Wheel {}: one sample of its loop. */\n\
             static inline double tandem_pi_update{lower}(tandem_pi_state *s, double reference,\n\
             \x20                                          double measurement) {{\n\
             \x20   return tandem_pi_step(s, TANDEM_PI_KP{x}, TANDEM_PI_KI{x} * TANDEM_PI_TS{x},\n\
             \x20                         TANDEM_PI_U_MIN{x}, TANDEM_PI_U_MAX{x}, reference, measurement);\n\
             }}\n",
            w.name
        );
    }
    s += "#endif /* TANDEM_PI_H */\n";
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn wheel(name: &str) -> WheelLoop {
        WheelLoop {
            name: name.into(),
            plant: Fopdt::new(1.0646, 0.084, 0.056).unwrap(),
            method: "fastest".into(),
            gains: PiGains::new(0.2384, 4.214).unwrap(),
            sample_period: 0.001,
            voltage_limit: 12.0,
        }
    }

    #[test]
    fn numbers_read_back_exactly() {
        for v in [0.2384, 4.214, 1e-3, -12.0, 1.0 / 3.0, 1e300] {
            assert_eq!(lit(v).parse::<f64>().unwrap(), v);
        }
    }

    #[test]
    fn bad_wheels_are_refused() {
        assert_eq!(export(Target::CHeader, &[]), Err(ExportError::Empty));
        for name in ["", "1st", "a-b", "a b"] {
            let e = export(Target::CHeader, &[wheel(name)]).unwrap_err();
            assert!(matches!(e, ExportError::BadName(_)), "{name}");
        }
        let e = export(Target::Rust, &[wheel("a"), wheel("a")]).unwrap_err();
        assert!(matches!(e, ExportError::BadName(_)));
        let mut w = wheel("a");
        w.sample_period = 0.0;
        assert!(export(Target::Rust, &[w]).is_err());
    }

    #[test]
    fn several_wheels_get_suffixes() {
        let h = export(Target::CHeader, &[wheel("right"), wheel("left")]).unwrap();
        assert!(
            h.contains("#define TANDEM_PI_KP_RIGHT") && h.contains("#define TANDEM_PI_U_MAX_LEFT")
        );
        let h = export(Target::CHeader, &[wheel("right")]).unwrap();
        assert!(h.contains("#define TANDEM_PI_KP (") && !h.contains("_RIGHT"));
    }

    #[test]
    fn a_period_off_by_more_than_ten_percent_is_flagged() {
        assert_eq!(period_mismatch(0.001, 0.00105), None);
        assert!(period_mismatch(0.001, 0.002).is_some());
    }
}
