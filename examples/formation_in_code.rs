//! Build a two-robot formation in code (no scenario file), simulate it, stream the rows to
//! your own sink, and read the typed summary.
use std::error::Error;

use tandem_robot::engine::{Sample, SampleSink};
use tandem_robot::{PlanarPath, RobotError, Scalar};
use tandem_scenario::Scenario;

/// A sink of your own: here, the largest distance error seen after 10 s.
#[derive(Default)]
struct WorstDistance(f64);

impl SampleSink for WorstDistance {
    fn record(&mut self, s: &Sample<'_>) -> Result<(), RobotError> {
        if let (true, Some(p)) = (s.t >= 10.0, s.pair) {
            self.0 = self.0.max(p.error[2].abs());
        }
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    // Start from the built-in robots and change what you need, in typed Rust.
    let mut scn = Scenario::builtin()?;
    scn.simulation.duration = 60.0;
    scn.trajectory = PlanarPath::Circle {
        center: [0.0, 0.0],
        radius: 2.0,
        omega: 0.05,
        phase: -std::f64::consts::FRAC_PI_2,
    };
    scn.formation.distance = Some(Scalar::Sine {
        offset: 0.6,
        amplitude: 0.1,
        omega: 0.2,
        phase: 0.0,
    });
    scn.robots[0].pose = [-0.1, -2.3, 0.0];
    scn.robots[1].pose = [0.05, -1.7, 0.0];
    let valid = scn.validate()?; // every range checked once, each wheel's PI designed

    let mut worst = WorstDistance::default();
    let report = tandem_run::run(&valid, "formation_in_code", &mut worst, |_| {})?;
    let errors = &report.summary.pair().ok_or("a pair")?.errors;
    println!(
        "verdict {}, min body distance {:.3} m, max |e_D| after 10 s {:.2e} m (own sink {:.2e} m)",
        report.verdict(),
        report.summary.min_distance_m,
        errors.distance.max_abs_after_settling,
        worst.0
    );
    assert!(!report.summary.collision);
    // The sink saw the recorded rows; the summary every control update: the sink's maximum
    // cannot exceed the summary's.
    assert!(worst.0 <= errors.distance.max_abs_after_settling);
    Ok(())
}
