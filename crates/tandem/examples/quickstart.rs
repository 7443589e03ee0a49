//! identify -> tune -> simulate: a wheel identified from a noisy step, its PI-sigma design,
//! and the built-in two-robot formation flown on the identified plants.
use tandem::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let data = synthesize(&SynthSpec {
        noise: 0.01,
        ..SynthSpec::step(Fopdt::seed_right())
    })?;
    let id = identify(&data, &IdentOptions::default(), |_, _| {})?;
    let design = tune(&id.plant, &Method::Sigma)?;
    println!(
        "plant {:?}, fit {:.2} %, PI-sigma {:?}",
        id.plant, id.fit_percent, design.gains
    );
    let mut scenario = Scenario::builtin()?;
    for robot in &mut scenario.robots {
        if let RobotKind::Differential(d) = &mut robot.kind {
            (d.right_wheel, d.left_wheel) = (id.plant, id.plant);
        }
    }
    let report = run(&scenario.validate()?, "quickstart", &mut Discard, |_| {})?;
    println!(
        "formation: {}, min distance {:.3} m",
        report.verdict(),
        report.summary.min_distance_m
    );
    Ok(())
}
