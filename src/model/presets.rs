//! Presets: the paper's valve (Table 1) and the Festo MPYE-5 family (catalogue figures).
//!
//! # `paper`: Table 1
//! The paper gives T_m and xi with and without gas-dynamic forces but no mass, stiffness,
//! friction, width or pressure. We fix what the paper names (MPYE-5-1/8-LF: port width
//! b = pi * 4 mm, mu = 0.7, the Fig. 5 inlet pressure 5 bar, theta = 293.15 K, jet angle 69 deg,
//! n_c + cos(theta) = 0.465) and calibrate the rest to the table:
//!
//! * T_m = 1.59155e-3 s = 1/(2 pi 100 Hz): k_sp = m_v (2 pi 100)^2.
//! * xi = 0.5000 with the paper's convention T_m^2 s^2 + xi T_m s + 1 (see
//!   [`super::spool`]): f_fr = 0.5 sqrt(m_v k_sp).
//! * T_m,gd / T_m = 0.999202 requires c_gd / k_sp = 1.5966e-3; with c_gd from the
//!   dimensionally consistent eq. (12) at choked flow (671.2 N/m) this gives
//!   k_sp = 420410.3 N/m and m_v = 1.064912 kg.
//! * xi_gd / xi = 1.0026 then requires k_in / f_fr = 3.400e-3, i.e. L = 0.109564 m in eq. (13).
//!
//! The mass (1.06 kg) and L (11 cm) are not plausible for a real spool. They are what Table 1
//! implies once eq. (12) is corrected: with the paper's constant 5.88e-3 (universal R, see
//! [`super::spool`]) the same table gives m_v = 31 g and L = 3.2 mm. So the paper's Table 1
//! was evidently computed with the erroneous constant; the `paper` preset reproduces its
//! printed digits with correct physics, and the MPYE presets use plausible values instead.
//! The paper neglects dry friction and the solenoid lag, so does the preset (t_em = 0). It
//! keeps the paper's geometry and formulas: an annulus port (A = b x, x_max = 1.047 mm for
//! the catalogue's 350 l/min), 3 % overlap, mu1 falling 1 -> 0.6, throttle 2 = b x_max and the
//! paper's jet velocity in the gas-dynamic force.
//!
//! # MPYE-5 presets
//! Calibrated to the figures of the Festo MPYE-5 catalogue ([`CATALOGUE`]: standard nominal
//! flow, maximum mid-position leakage, limit frequency, maximum hysteresis per variant) and to
//! the shape of its flow characteristic ([`FESTO_FLOW_CHARACTERISTIC`]). What each value rests
//! on:
//! * **Ports: drilled round holes** (`port_shape = round_holes`), overlap o = 0.10 x_max and
//!   hole diameter d = 0.90 x_max: the shape of Festo's characteristic (dead band, soft start,
//!   linear middle, saturation just before 10 V; the derivation is in [`super::orifice`]). The
//!   hole count is a plausible layout around a spool of about the nominal size (4, 6, 8, 8, 10
//!   holes from M5 to 3/8, spaced at least a diameter apart); d (and with it x_max = d / 0.9,
//!   0.98 to 2.77 mm holes, 1.09 to 3.08 mm stroke) is then fixed by the catalogue's nominal
//!   flow through the `series` model. Port width b = pi * nominal size only normalises the
//!   equivalent opening (A = b x).
//! * **Series channel:** mu1 = 0.7 constant (a sharp-edged hole; the falling 1 -> 0.6 of the
//!   paper double-counts the channel), throttle 2 = 1.5 x the full hole area with mu2 = 1, the
//!   paper's channel loss xi = 0.5 over the bore A_ch = pi size^2 / 4.
//! * **The other flow models** meet the same nominal flow: `simple` with its mu calibrated
//!   (0.59-0.61), `iso6358` with the catalogue's b_c = 0.23 and sonic conductance (6.25 l/(s
//!   bar) for the 1/4 valve, the others scaled with the nominal flow), scaled by A(x) / A_full.
//! * **Overlap and leakage:** the 10 % overlap is Festo's dead band (about 1 % of the flow at
//!   7 % of the stroke, which only the clearance supplies); the leakage opening is set to give
//!   about 40 % of the catalogue's maximum mid-position leakage.
//! * **Gas-dynamic force** at the vena contracta (`flow_force_model = vena_contracta`,
//!   [`super::spool`]): the physical jet velocity, 2-3x the paper's force.
//! * **Spool: the MPYE's position loop** (`spool_drive = position_loop`, [`super::drive`]).
//!   A physical mass, 20, 30, 40, 50, 60 g from M5 to 3/8 (a grooved steel spool of ~10 x 70
//!   mm weighs ~30 g, 30-60 g with the armature); the loop's proportional gain k_sp = m_v
//!   omega_n^2 and velocity feedback f_fr = 2 zeta m_v omega_n with zeta = 0.7 (no resonance
//!   peak), omega_n at the catalogue limit frequency (the simulated -3 dB frequency at full
//!   stroke then lands within 3 % of it); integral time T_i = 20 / omega_n (28-45 ms: a corner
//!   1/20 of omega_n, raising the -3 dB frequency by ~2 %); drive-force limit 2 k_sp x_max; a
//!   0.2 ms lag on the setpoint. The loop's full-scale setpoint is 0.995 x_max (`k_em = 0.995
//!   k_sp x_max / 5 V`), just inside the end stop: a loop with integral action that rests on a
//!   stop winds up there (the error is 0 at the stop while z keeps the integral of the
//!   approach), which alone made 0.4-1.1 % of hysteresis at x_set = x_max; 0.5 % inside, the
//!   error at the stop unwinds it. With the loop the spool holds 0.995 x_max at 10 V against
//!   the choked flow force (open loop it fell short by 4 % (M5) to 25 % (3/8),
//!   `tests/model_drive.rs`).
//! * Karnopp friction with breakaway force 0.0047 x_max k_sp: the integral action wears down
//!   the quasi-static band (the stuck spool breaks away once `k_sp e + z / T_i` reaches the
//!   breakaway force), so the fraction is larger than the open loop's 0.0033 for the same
//!   hysteresis, 0.32-0.37 %, under the catalogue's 0.4 %.
//!
//! * Integration: 1 kHz output with 4 RK4 substeps (h = 0.25 ms). Against a run with 10x finer
//!   steps, a 2 s sine-driven run differs by < 5e-5 x_max in spool position and < 1e-5
//!   relative in chamber pressure for every flow model (well inside the 0.1 % goal).
//!
//! The calibration is checked by tests that compute every figure with [`super::analysis`]:
//!
//! | preset | nominal l/min | leakage l/min | limit Hz | hysteresis % | worst vs Festo, points |
//! |---|---|---|---|---|---|
//! | mpye_5_m5 | 100.0 | 2.8 | 117.2 | 0.32 | 5.1 (6.2 V) |
//! | mpye_5_1_8_lf | 350.0 | 7.9 | 96.6 | 0.34 | 4.1 (6.2 V) |
//! | mpye_5_1_8_hf | 700.0 | 9.9 | 96.4 | 0.34 | 2.6 (6.2 V) |
//! | mpye_5_1_4 | 1400.0 | 12.0 | 80.7 | 0.36 | 2.4 (7.12 V) |
//! | mpye_5_3_8 | 2000.0 | 14.0 | 70.3 | 0.37 | 2.9 (7.12 V) |

use std::f64::consts::PI;

use super::control::pressure::{
    DEFAULT_GAIN as PRESSURE_GAIN, DEFAULT_INTEGRAL_GAIN as PRESSURE_INTEGRAL_GAIN,
};
use super::control::ControlMode;
use super::gas::{ThermoProcess, P_ATM};
use super::params::{
    ConfigError, FlowForceModel, FlowModel, FrictionModel, PortShape, SpoolDrive, ValveParams,
};

/// Names of all presets; the default is `mpye_5_1_8_hf`.
pub const PRESETS: &[&str] = &[
    "paper",
    "mpye_5_m5",
    "mpye_5_1_8_lf",
    "mpye_5_1_8_hf",
    "mpye_5_1_4",
    "mpye_5_3_8",
];

/// The default preset.
pub const DEFAULT_PRESET: &str = "mpye_5_1_8_hf";

/// Catalogue figures of one MPYE variant (serialized without the preset name).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Catalogue {
    #[serde(skip)]
    pub preset: &'static str,
    /// Standard nominal flow at 6 -> 5 bar gauge, l/min (DIN 1343), tolerance ±10 %.
    pub nominal_flow_l_min: f64,
    /// Maximum mid-position leakage, l/min.
    pub max_leakage_l_min: f64,
    /// Limit frequency (-3 dB at max stroke), Hz.
    pub limit_frequency_hz: f64,
    /// Maximum hysteresis, % of the maximum spool stroke.
    pub max_hysteresis_percent: f64,
}

pub const CATALOGUE: &[Catalogue] = &[
    cat("mpye_5_m5", 100.0, 7.0, 115.0),
    cat("mpye_5_1_8_lf", 350.0, 20.0, 95.0),
    cat("mpye_5_1_8_hf", 700.0, 25.0, 95.0),
    cat("mpye_5_1_4", 1400.0, 30.0, 80.0),
    cat("mpye_5_3_8", 2000.0, 35.0, 70.0),
];

const fn cat(preset: &'static str, q: f64, leak: f64, f: f64) -> Catalogue {
    Catalogue {
        preset,
        nominal_flow_l_min: q,
        max_leakage_l_min: leak,
        limit_frequency_hz: f,
        max_hysteresis_percent: 0.4,
    }
}

/// Festo's normalised standard nominal flow (6 -> 5 bar) against the setpoint, the 5 -> 10 V
/// branch (V, % of the maximum); the 0 -> 5 V branch mirrors it about 5 V. The curve reaches
/// 100 % just before 10 V.
pub const FESTO_FLOW_CHARACTERISTIC: [(f64, f64); 4] =
    [(5.36, 1.0), (6.20, 10.8), (7.12, 40.0), (8.16, 67.1)];

/// Catalogue figures of a preset (None for `paper`).
pub fn catalogue(preset: &str) -> Option<&'static Catalogue> {
    CATALOGUE.iter().find(|c| c.preset == preset)
}

/// The per-variant numbers an MPYE preset is built from.
struct Mpye {
    name: &'static str,
    /// Nominal size, m.
    size: f64,
    /// Drilled holes per metering edge and their diameter, m.
    holes: i64,
    hole_diameter: f64,
    mu: f64,
    sonic_conductance: f64,
    spool_mass: f64,
    natural_frequency_hz: f64,
    leak_fraction: f64,
    volume: f64,
    dead_volume: f64,
}

const MPYE: &[Mpye] = &[
    Mpye {
        name: "mpye_5_m5",
        size: 2.0e-3,
        holes: 4,
        hole_diameter: 0.9792e-3,
        mu: 0.5902,
        sonic_conductance: 4.46e-9,
        spool_mass: 0.02,
        natural_frequency_hz: 115.0,
        leak_fraction: 0.0204,
        volume: 10.0e-6,
        dead_volume: 2.0e-6,
    },
    Mpye {
        name: "mpye_5_1_8_lf",
        size: 4.0e-3,
        holes: 6,
        hole_diameter: 1.4864e-3,
        mu: 0.6024,
        sonic_conductance: 15.6e-9,
        spool_mass: 0.03,
        natural_frequency_hz: 95.0,
        leak_fraction: 0.0192,
        volume: 50.0e-6,
        dead_volume: 5.0e-6,
    },
    Mpye {
        name: "mpye_5_1_8_hf",
        size: 6.0e-3,
        holes: 8,
        hole_diameter: 1.8193e-3,
        mu: 0.6115,
        sonic_conductance: 31.2e-9,
        spool_mass: 0.04,
        natural_frequency_hz: 95.0,
        leak_fraction: 0.0131,
        volume: 100.0e-6,
        dead_volume: 5.0e-6,
    },
    Mpye {
        name: "mpye_5_1_4",
        size: 8.0e-3,
        holes: 8,
        hole_diameter: 2.5995e-3,
        mu: 0.6049,
        sonic_conductance: 62.5e-9,
        spool_mass: 0.05,
        natural_frequency_hz: 80.0,
        leak_fraction: 0.0083,
        volume: 200.0e-6,
        dead_volume: 10.0e-6,
    },
    Mpye {
        name: "mpye_5_3_8",
        size: 10.0e-3,
        holes: 10,
        hole_diameter: 2.7681e-3,
        mu: 0.6111,
        sonic_conductance: 89.3e-9,
        spool_mass: 0.06,
        natural_frequency_hz: 70.0,
        leak_fraction: 0.0073,
        volume: 400.0e-6,
        dead_volume: 10.0e-6,
    },
];

/// Hole diameter over x_max: the holes are fully uncovered just before the end stop.
const MPYE_HOLE_FRACTION: f64 = 0.90;
/// Overlap over x_max (Festo's dead band: about 1 % of the flow at 7 % of the stroke).
const MPYE_OVERLAP_FRACTION: f64 = 0.10;
/// Constant flow coefficient of the holes (series model's mu1).
const MPYE_MU1: f64 = 0.7;
/// Throttle 2 (the channel's exit) over the full hole area.
const MPYE_THROTTLE2_RATIO: f64 = 1.5;
/// Damping ratio of the MPYE's position loop.
const MPYE_DAMPING_RATIO: f64 = 0.7;
/// Breakaway friction as a fraction of x_max * k_sp (hysteresis 0.32-0.37 % with the loop).
const MPYE_FRICTION_FRACTION: f64 = 0.0047;
/// Integral time of the position loop times omega_n (integral corner at omega_n / 20).
const MPYE_INTEGRAL_PERIODS: f64 = 20.0;
/// Spool position at 10 V over x_max: the loop's full-scale setpoint lies just inside the stop.
const MPYE_SETPOINT_SPAN: f64 = 0.995;
/// Drive-force limit over k_sp x_max (the open loop's largest in-stroke force).
const MPYE_FORCE_LIMIT: f64 = 2.0;
/// cos(69 deg): the paper's n_c + cos(theta) = 0.465.
const N_C: f64 = 0.465 - 0.358_367_949_545_300_4;

fn mpye(v: &Mpye) -> ValveParams {
    let w = 2.0 * PI * v.natural_frequency_hz;
    let k = v.spool_mass * w * w;
    let x_max = v.hole_diameter / MPYE_HOLE_FRACTION;
    let friction = MPYE_FRICTION_FRACTION * x_max * k;
    ValveParams {
        preset: v.name.to_string(),
        flow_model: FlowModel::Series,
        thermo_process: ThermoProcess::Isothermal,
        friction_model: FrictionModel::Karnopp,
        gas_dynamic_forces: true,
        chambers: 1,
        rate_hz: 1000.0,
        substeps: 4,
        supply_pressure: 6.0e5 + P_ATM,
        exhaust_pressure: P_ATM,
        supply_temperature: 293.15,
        ambient_temperature: 293.15,
        volume_a: v.volume,
        volume_b: v.volume,
        dead_volume_a: v.dead_volume,
        dead_volume_b: v.dead_volume,
        polytropic_exponent: 1.2,
        heat_transfer: 0.0,
        k_em: k * MPYE_SETPOINT_SPAN * x_max / 5.0,
        t_em: 2.0e-4,
        spool_drive: SpoolDrive::PositionLoop,
        loop_integral_time: MPYE_INTEGRAL_PERIODS / w,
        drive_force_max: MPYE_FORCE_LIMIT * k * x_max,
        spool_mass: v.spool_mass,
        spring_stiffness: k,
        viscous_friction: 2.0 * MPYE_DAMPING_RATIO * v.spool_mass * w,
        coulomb_friction: friction,
        static_friction: friction,
        stribeck_velocity: 1.0e-3,
        stick_velocity: 1.0e-5,
        x_max,
        overlap: MPYE_OVERLAP_FRACTION * x_max,
        leak_opening: v.leak_fraction * x_max,
        seal_length: 0.03 * x_max,
        port_width: PI * v.size,
        port_shape: PortShape::RoundHoles,
        port_holes: v.holes,
        hole_diameter: v.hole_diameter,
        throttle2_area_ratio: MPYE_THROTTLE2_RATIO,
        flow_force_model: FlowForceModel::VenaContracta,
        mu: v.mu,
        mu1_closed: MPYE_MU1,
        mu1_open: MPYE_MU1,
        mu2: 1.0,
        channel_loss: 0.5,
        channel_area: 0.25 * PI * v.size * v.size,
        sonic_conductance: v.sonic_conductance,
        critical_ratio: 0.23,
        iso_exponent: 0.5,
        laminar_ratio: 0.999,
        jet_angle_deg: 69.0,
        momentum_coefficient: N_C,
        jet_length: 0.5 * v.size,
        control: ControlMode::Voltage,
        pressure_gain: PRESSURE_GAIN,
        pressure_integral_gain: PRESSURE_INTEGRAL_GAIN,
        deadband_compensation: MPYE_OVERLAP_FRACTION * 5.0,
    }
}

fn paper() -> ValveParams {
    let mut p = mpye(&MPYE[1]);
    p.preset = "paper".to_string();
    p.spool_drive = SpoolDrive::OpenLoop;
    p.friction_model = FrictionModel::None;
    p.coulomb_friction = 0.0;
    p.static_friction = 0.0;
    p.t_em = 0.0;
    p.supply_pressure = 5.0e5;
    p.mu = 0.7;
    p.spool_mass = 1.064_912;
    p.spring_stiffness = 420_410.3;
    p.viscous_friction = 334.5519;
    p.jet_length = 0.109_564;
    // The paper's annulus geometry (its eqs. 5-7 and 12): the 1/8-LF with a port of width
    // pi * 4 mm, x_max sized for the catalogue's 350 l/min through the paper's series model
    // (mu1 1 -> 0.6 as the paper states, throttle 2 = b x_max), 3 % overlap.
    p.port_shape = PortShape::Annulus;
    p.port_holes = 1;
    p.hole_diameter = PAPER_X_MAX;
    p.throttle2_area_ratio = 1.0;
    p.flow_force_model = FlowForceModel::Paper;
    p.mu1_closed = 1.0;
    p.mu1_open = 0.6;
    p.x_max = PAPER_X_MAX;
    p.overlap = 0.03 * PAPER_X_MAX;
    p.leak_opening = 0.0104 * PAPER_X_MAX;
    p.seal_length = 0.03 * PAPER_X_MAX;
    p.k_em = p.spring_stiffness * p.x_max / 5.0;
    p
}

/// Spool travel of the `paper` preset, m.
const PAPER_X_MAX: f64 = 1.047e-3;

impl ValveParams {
    /// A preset by name (one of [`PRESETS`]; calibration: the module docs).
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        let p =
            if name == "paper" {
                paper()
            } else {
                mpye(MPYE.iter().find(|v| v.name == name).ok_or_else(|| {
                    ConfigError::UnknownPreset(name.to_string(), PRESETS.join(", "))
                })?)
            };
        p.validate()?;
        Ok(p)
    }
}
