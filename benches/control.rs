//! The control goals in lock-step on the model, printed: the muscle-pair elbow's 0.5 rad step
//! and 1 N m load step, the DSNU-25's 10 -> 90 mm move and 100 N load step, and the pressure
//! loop's 2 -> 5 bar step in a closed 50 cm^3 chamber, each next to its goal.
//!
//! Run: `cargo bench --bench control`

#[path = "../tests/control_common/mod.rs"]
mod control_common;

use control_common::{chamber, cylinder, cylinder_goals, elbow, elbow_goals, pressure_goals};

fn main() {
    let (step, hold, _) = elbow_goals(elbow());
    println!("elbow 0 -> 0.5 rad: settles within 0.02 rad in {:.3} s (goal <= 0.5), overshoot {:.1} % (goal <= 10)", step.settle_s, 100.0 * step.overshoot / 0.5);
    println!(
        "elbow 1 N m load step: {:.4} rad after 1 s (goal <= 0.01), peak {:.4} rad",
        hold.after, hold.peak
    );
    let (step, hold, _) = cylinder_goals(cylinder());
    println!("cylinder 10 -> 90 mm: settles within 0.5 mm in {:.3} s (goal <= 0.6), overshoot {:.2} mm (goal <= 2)", step.settle_s, 1e3 * step.overshoot);
    println!(
        "cylinder 100 N load step: {:.3} mm after 1 s (goal <= 0.5), peak {:.2} mm",
        1e3 * hold.after,
        1e3 * hold.peak
    );
    let (step, _) = pressure_goals(chamber());
    println!("pressure 2 -> 5 bar in 50 cm3: within 2 kPa in {:.1} ms (goal <= 50), overshoot {:.2} kPa (goal <= 5)", 1e3 * step.settle_s, 1e-3 * step.overshoot);
}
