//! `valve_sim`: subcommand dispatch. `run` (the ROS node) is the default.
fn main() -> anyhow::Result<()> {
    let p = valve_sim::model::ValveParams::preset("mpye_5_1_8_hf")?;
    let mut v = valve_sim::model::Valve::new(p)?;
    let o = v.step(7.5);
    println!("{o:?}");
    Ok(())
}
