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
//! The paper neglects dry friction and the solenoid lag, so does the preset (t_em = 0).
//!
//! # MPYE-5 presets
//! Calibrated to the figures of the Festo MPYE-5 catalogue ([`CATALOGUE`]: standard nominal
//! flow, maximum mid-position leakage, limit frequency, maximum hysteresis per variant):
//! * Geometry: port width b = pi * nominal size; x_max chosen so that the default `series`
//!   model gives the catalogue nominal flow at 6 -> 5 bar gauge; the `simple` model's mu and
//!   the `iso6358` sonic conductance are calibrated to the same figure (b_c = 0.23, the value
//!   the catalogue gives for the 1/4 valve, is used for all sizes), so every flow model meets
//!   the catalogue.
//! * Spool: the MPYE spool is position-controlled, so m_v, k_sp and f_fr are the effective
//!   closed-loop values: damping ratio 0.7 (no resonance peak), a 0.2 ms solenoid lag, and the
//!   natural frequency calibrated so that the simulated -3 dB frequency at full stroke is the
//!   catalogue limit frequency.
//! * Overlap 3 % of x_max (the low-flow zone around 5 V); the leakage opening gives about 40 %
//!   of the catalogue's maximum mid-position leakage.
//! * Karnopp friction with breakaway force 0.0033 x_max k_sp: a quasi-static band of 0.33 % of
//!   the stroke, plus the rate-dependent lag of the hysteresis ramp gives just under the
//!   catalogue's 0.4 %.
//!
//! * Integration: 1 kHz output with 4 RK4 substeps (h = 0.25 ms). Against a run with 10x finer
//!   steps, a 2 s sine-driven run differs by < 5e-5 x_max in spool position and < 1e-5
//!   relative in chamber pressure for every flow model (well inside the 0.1 % goal).
//!
//! The calibration is checked by tests that compute every figure with [`super::analysis`].

use std::f64::consts::PI;

use super::gas::{ThermoProcess, P_ATM};
use super::params::{ConfigError, FlowModel, FrictionModel, ValveParams};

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

/// Catalogue figures of a preset (None for `paper`).
pub fn catalogue(preset: &str) -> Option<&'static Catalogue> {
    CATALOGUE.iter().find(|c| c.preset == preset)
}

/// The per-variant numbers an MPYE preset is built from.
struct Mpye {
    name: &'static str,
    /// Nominal size, m.
    size: f64,
    x_max: f64,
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
        x_max: 0.612e-3,
        mu: 0.4889,
        sonic_conductance: 4.46e-9,
        spool_mass: 0.02,
        natural_frequency_hz: 115.0,
        leak_fraction: 0.0121,
        volume: 10.0e-6,
        dead_volume: 2.0e-6,
    },
    Mpye {
        name: "mpye_5_1_8_lf",
        size: 4.0e-3,
        x_max: 1.047e-3,
        mu: 0.4998,
        sonic_conductance: 15.6e-9,
        spool_mass: 0.04,
        natural_frequency_hz: 95.0,
        leak_fraction: 0.0104,
        volume: 50.0e-6,
        dead_volume: 5.0e-6,
    },
    Mpye {
        name: "mpye_5_1_8_hf",
        size: 6.0e-3,
        x_max: 1.379e-3,
        mu: 0.5061,
        sonic_conductance: 31.2e-9,
        spool_mass: 0.06,
        natural_frequency_hz: 95.0,
        leak_fraction: 0.0067,
        volume: 100.0e-6,
        dead_volume: 5.0e-6,
    },
    Mpye {
        name: "mpye_5_1_4",
        size: 8.0e-3,
        x_max: 2.095e-3,
        mu: 0.4998,
        sonic_conductance: 62.5e-9,
        spool_mass: 0.1,
        natural_frequency_hz: 80.0,
        leak_fraction: 0.0039,
        volume: 200.0e-6,
        dead_volume: 10.0e-6,
    },
    Mpye {
        name: "mpye_5_3_8",
        size: 10.0e-3,
        x_max: 2.367e-3,
        mu: 0.5055,
        sonic_conductance: 89.3e-9,
        spool_mass: 0.15,
        natural_frequency_hz: 70.0,
        leak_fraction: 0.0033,
        volume: 400.0e-6,
        dead_volume: 10.0e-6,
    },
];

/// Effective damping ratio of the position-controlled MPYE spool.
const MPYE_DAMPING_RATIO: f64 = 0.7;
/// Breakaway friction as a fraction of x_max * k_sp (hysteresis just under 0.4 %).
const MPYE_FRICTION_FRACTION: f64 = 0.0033;
/// cos(69 deg): the paper's n_c + cos(theta) = 0.465.
const N_C: f64 = 0.465 - 0.358_367_949_545_300_4;

fn mpye(v: &Mpye) -> ValveParams {
    let w = 2.0 * PI * v.natural_frequency_hz;
    let k = v.spool_mass * w * w;
    let friction = MPYE_FRICTION_FRACTION * v.x_max * k;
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
        k_em: k * v.x_max / 5.0,
        t_em: 2.0e-4,
        spool_mass: v.spool_mass,
        spring_stiffness: k,
        viscous_friction: 2.0 * MPYE_DAMPING_RATIO * v.spool_mass * w,
        coulomb_friction: friction,
        static_friction: friction,
        stribeck_velocity: 1.0e-3,
        stick_velocity: 1.0e-5,
        x_max: v.x_max,
        overlap: 0.03 * v.x_max,
        leak_opening: v.leak_fraction * v.x_max,
        seal_length: 0.03 * v.x_max,
        port_width: PI * v.size,
        mu: v.mu,
        mu1_closed: 1.0,
        mu1_open: 0.6,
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
    }
}

fn paper() -> ValveParams {
    let mut p = mpye(&MPYE[1]);
    p.preset = "paper".to_string();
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
    p.k_em = p.spring_stiffness * p.x_max / 5.0;
    p
}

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
