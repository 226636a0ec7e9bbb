//! The bank of plants is stepped in one place: the node's loop core, replay's verification
//! and every `simulate` path own a `model::Bank` and step it, and none of them builds, steps
//! or reconfigures a valve or an actuated joint of its own. So a recording cannot re-simulate
//! with other code than the code that made it: a shell that grew its own stepping loop (the
//! way replay once copied the node's) fails here.

use std::fs;
use std::path::Path;

/// The shells that step a bank, and what each must call.
const SHELLS: &[&str] = &[
    "src/node/rt/core.rs",
    "src/record/verify/mod.rs",
    "src/cli/simulate/terminal.rs",
    "src/cli/simulate/single.rs",
];

/// What only `model::bank` (and `model::spec`, which checks a bank) may do with a plant.
const PLANT_CALLS: &[&str] = &[
    "Valve::new(",
    "Actuated::new(",
    ".update_params(",
    "system.step(",
    "system.update(",
];

fn code(path: &str) -> String {
    let text = fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap();
    // Comments name the model's types legitimately.
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn every_shell_steps_the_one_bank_and_no_plant_of_its_own() {
    for shell in SHELLS {
        let code = code(shell);
        assert!(code.contains("Bank::new("), "{shell} builds no Bank");
        assert!(
            code.contains("bank.step(") || code.contains(".bank.step("),
            "{shell} steps no Bank"
        );
        for call in PLANT_CALLS {
            assert!(
                !code.contains(call),
                "{shell} calls `{call}`: only model::bank builds, steps and reconfigures plants"
            );
        }
    }
}
