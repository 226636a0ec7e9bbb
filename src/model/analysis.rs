//! Pure analysis functions: the transfer-function view (Table 1), steady-state flow curves and
//! the catalogue figures (nominal flow, limit frequency, leakage, hysteresis).
//!
//! Units: SI unless the name says otherwise (`_l_min`: standard litres per minute at DIN 1343;
//! `_percent`: % of the maximum spool stroke 2 x_max). Pressures are absolute.
//!
//! Definitions:
//! * Table 1: T_m and xi of eq. (14)'s transfer function without and with the gas-dynamic
//!   coefficients c_gd (12) and k_in (13) at their "maximal" values (choked flow at the supply
//!   pressure), xi with the paper's convention (see [`super::spool`]); zeta = xi / 2.
//! * Edge flow at a normalized spool position: the edge opening is `x - overlap` (leakage
//!   included), between a fixed inlet and outlet pressure.
//! * Flow characteristic: at a setpoint, the static spool position from the force balance
//!   `k_em (u - 5) = k_sp x + c_gd s` (open loop; the position loop holds `x_set = k_em (u - 5)
//!   / k_sp` within its force limit; dry friction ignored: the centre of the hysteresis band);
//!   the signed flow is that of the supply -> A edge minus that of the A -> exhaust edge, each
//!   between the given inlet and outlet pressure (the catalogue's measurement: the flowing port
//!   at inlet pressure, the receiving one at outlet pressure).
//! * Nominal flow: one edge fully open (x = x_max) at 6 -> 5 bar gauge, standard l/min.
//! * Leakage: spool centred, supply at 6 bar gauge, working ports A and B plugged, total flow
//!   from supply through both paths supply -> port -> exhaust.
//! * Limit frequency: the -3 dB frequency of the fundamental of the spool position for a full
//!   stroke sine (5 ± 5 V), simulated with the full model, relative to a 2 Hz sine.
//! * Hysteresis: largest difference of the spool position at equal setpoint between a slow
//!   upward and downward ramp (10 s each way), over the stroke 2 x_max; gas-dynamic forces are
//!   switched off for it so that the chamber history does not enter.

use super::gas::{standard_l_min, P_ATM, R_AIR};
use super::orifice::{EdgeFlow, Orifice};
use super::params::{ConfigError, FlowModel, SpoolDrive, ValveParams};
use super::solenoid::CENTRE_VOLTAGE;
use super::spool::{paper_c_gd, paper_k_in, Spool};
use super::valve::Valve;

/// The paper's Fig. 5/6 case: 5 -> 3 bar (absolute).
pub const PAPER_INLET: f64 = 5.0e5;
pub const PAPER_OUTLET: f64 = 3.0e5;
/// The catalogue's nominal-flow condition: 6 -> 5 bar gauge.
pub const NOMINAL_INLET: f64 = 6.0e5 + P_ATM;
pub const NOMINAL_OUTLET: f64 = 5.0e5 + P_ATM;

/// The transfer-function view of Table 1.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Table1 {
    pub k_em: f64,
    pub t_em: f64,
    /// Static gain of the mechanical part 1/(k_sp), m/N, without and with gas-dynamic forces.
    pub k_m: f64,
    pub k_m_gd: f64,
    pub t_m_s: f64,
    pub xi: f64,
    pub zeta: f64,
    pub t_m_gd_s: f64,
    pub xi_gd: f64,
    pub zeta_gd: f64,
    /// Eq. (12) and (13) at choked flow and the supply pressure.
    pub c_gd: f64,
    pub k_in: f64,
    /// Volume flow coefficient Q/x at full opening for the given pressures, m^3/(s m).
    pub k_v: f64,
}

/// Table 1 for a parameter set; `k_v` with the set's flow model between `p_in` and `p_out`.
pub fn table1(p: &ValveParams, p_in: f64, p_out: f64) -> Table1 {
    let c = paper_c_gd(p, p.supply_pressure);
    let k_in = paper_k_in(p, p.supply_pressure, p.supply_temperature);
    let (m, k, f) = (p.spool_mass, p.spring_stiffness, p.viscous_friction);
    let xi = f / (m * k).sqrt();
    let xi_gd = (f + k_in) / (m * (k + c)).sqrt();
    let g = edge_flow(p, p.flow_model, 1.0, p_in, p_out).mass_flow;
    Table1 {
        k_em: p.k_em,
        t_em: p.t_em,
        k_m: 1.0 / k,
        k_m_gd: 1.0 / (k + c),
        t_m_s: (m / k).sqrt(),
        xi,
        zeta: xi / 2.0,
        t_m_gd_s: (m / (k + c)).sqrt(),
        xi_gd,
        zeta_gd: xi_gd / 2.0,
        c_gd: c,
        k_in,
        k_v: g * R_AIR * p.supply_temperature / p_out / p.x_max,
    }
}

/// Flow through one edge at normalized spool position `opening` (0..1 of x_max; the edge
/// opening is `opening x_max - overlap`, leakage included) from `p_in` to `p_out`, at the
/// supply temperature.
pub fn edge_flow(
    p: &ValveParams,
    model: FlowModel,
    opening: f64,
    p_in: f64,
    p_out: f64,
) -> EdgeFlow {
    let s = opening.clamp(-1.0, 1.0) * p.x_max - p.overlap;
    let orifice = Orifice::new(p, model);
    let t = p.supply_temperature;
    orifice.flow(orifice.port.effective(s), p_in, t, p_out, t)
}

/// One point of a steady-state flow curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CurvePoint {
    /// Normalized spool position x / x_max.
    pub opening: f64,
    /// Mass flow G, kg/s.
    pub mass_flow: f64,
    /// Volume flow Q = G R theta / p_out (eq. 2), m^3/s.
    pub volume_flow: f64,
    /// k_v = Q / x, m^3/(s m) (0 at x = 0).
    pub k_v: f64,
}

/// G(x) and k_v(x) of one edge for `points` openings from 0 to 1 (the paper's Fig. 5/6).
pub fn flow_curve(
    p: &ValveParams,
    model: FlowModel,
    p_in: f64,
    p_out: f64,
    points: usize,
) -> Vec<CurvePoint> {
    let n = points.max(2);
    (0..n)
        .map(|i| {
            let opening = i as f64 / (n - 1) as f64;
            let g = edge_flow(p, model, opening, p_in, p_out).mass_flow;
            let q = g * R_AIR * p.supply_temperature / p_out;
            let x = opening * p.x_max;
            CurvePoint {
                opening,
                mass_flow: g,
                volume_flow: q,
                k_v: if x > 0.0 { q / x } else { 0.0 },
            }
        })
        .collect()
}

/// Static spool position at setpoint `voltage` with the gas-dynamic stiffness of the flowing
/// edge between `p_in` and `p_out` (dry friction ignored), m. Open loop: where
/// `k_sp x + F_gd(x)` balances `k_em (u - 5)`. Position loop: the setpoint `x_set = k_em (u -
/// 5) / k_sp` (integral action), unless the flow force there exceeds the drive-force limit;
/// then where `F_gd(x) = F_max` below it.
pub fn steady_position(p: &ValveParams, voltage: f64, p_in: f64, p_out: f64) -> f64 {
    let demand = p.k_em * (voltage.clamp(0.0, 10.0) - CENTRE_VOLTAGE);
    let spool = Spool::new(p);
    let orifice = Orifice::new(p, p.flow_model);
    let t = p.supply_temperature;
    let flow_force = |x: f64| {
        let s = orifice.port.uncovered(x - p.overlap);
        let xe = orifice.port.effective(x - p.overlap);
        let e = spool.edge_force(s, xe, &orifice.flow(xe, p_in, t, p_out, t));
        e.stiffness * e.opening
    };
    // Net restoring force at |x| (monotone increasing in |x|), what it must not exceed, and
    // the largest |x|.
    let (restoring, target, x_end): (&dyn Fn(f64) -> f64, f64, f64) = match p.spool_drive {
        SpoolDrive::OpenLoop => (
            &|x| p.spring_stiffness * x + flow_force(x),
            demand.abs(),
            p.x_max,
        ),
        SpoolDrive::PositionLoop => (
            &flow_force,
            p.drive_force_max,
            (demand.abs() / p.spring_stiffness).min(p.x_max),
        ),
    };
    if restoring(x_end) <= target {
        return x_end.copysign(demand);
    }
    let (mut lo, mut hi) = (0.0, x_end);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if restoring(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (0.5 * (lo + hi)).copysign(demand)
}

/// Signed steady-state valve flow at a setpoint (supply -> A positive), kg/s.
pub fn valve_mass_flow(
    p: &ValveParams,
    model: FlowModel,
    voltage: f64,
    p_in: f64,
    p_out: f64,
) -> f64 {
    let o = steady_position(p, voltage, p_in, p_out) / p.x_max;
    edge_flow(p, model, o, p_in, p_out).mass_flow - edge_flow(p, model, -o, p_in, p_out).mass_flow
}

/// One point of the flow characteristic.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CharacteristicPoint {
    pub voltage: f64,
    pub flow_l_min: f64,
}

/// Flow characteristic 0..10 V in 0.1 V steps, standard l/min, supply -> A positive.
pub fn flow_characteristic(
    p: &ValveParams,
    model: FlowModel,
    p_in: f64,
    p_out: f64,
) -> Vec<CharacteristicPoint> {
    (0..=100)
        .map(|i| {
            let voltage = i as f64 / 10.0;
            CharacteristicPoint {
                voltage,
                flow_l_min: standard_l_min(valve_mass_flow(p, model, voltage, p_in, p_out)),
            }
        })
        .collect()
}

/// Standard nominal flow at 6 -> 5 bar gauge, full opening, l/min (DIN 1343).
pub fn nominal_flow_l_min(p: &ValveParams, model: FlowModel) -> f64 {
    standard_l_min(edge_flow(p, model, 1.0, NOMINAL_INLET, NOMINAL_OUTLET).mass_flow)
}

/// Mid-position leakage at 6 bar gauge supply, ports plugged, l/min (DIN 1343).
pub fn leakage_l_min(p: &ValveParams, model: FlowModel) -> f64 {
    let (ps, pe) = (NOMINAL_INLET, P_ATM);
    let path = |pa: f64| {
        (
            edge_flow(p, model, 0.0, ps, pa).mass_flow,
            edge_flow(p, model, 0.0, pa, pe).mass_flow,
        )
    };
    // The plugged port settles where inflow equals outflow (bisection: inflow - outflow
    // decreases with the port pressure).
    let (mut lo, mut hi) = (pe, ps);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        let (gin, gout) = path(mid);
        if gin > gout {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    2.0 * standard_l_min(path(0.5 * (lo + hi)).0)
}

/// Fundamental amplitude of the spool position for a sine setpoint 5 ± 5 V at `freq`, m.
fn sine_amplitude(p: &ValveParams, freq: f64) -> Result<f64, ConfigError> {
    const SAMPLES: usize = 64;
    let mut q = p.clone();
    q.rate_hz = freq * SAMPLES as f64;
    q.substeps = ((p.step_size() * q.rate_hz).recip().ceil() as i64).max(1);
    let mut valve = Valve::new(q)?;
    let settle = (0.05 * freq).ceil() as usize + 5;
    let measure = 5;
    let (mut a, mut b) = (0.0, 0.0);
    for k in 0..(settle + measure) * SAMPLES {
        let phase = 2.0 * std::f64::consts::PI * (k % SAMPLES) as f64 / SAMPLES as f64;
        valve.command(CENTRE_VOLTAGE + 5.0 * phase.sin());
        let x = valve.step().spool_position;
        if k >= settle * SAMPLES {
            // Output k is the state one tick after command k.
            let ph = phase + 2.0 * std::f64::consts::PI / SAMPLES as f64;
            a += x * ph.sin();
            b += x * ph.cos();
        }
    }
    let n = (measure * SAMPLES) as f64;
    Ok(2.0 / n * a.hypot(b))
}

/// Limit frequency: -3 dB of the spool's full-stroke sine response, Hz.
pub fn limit_frequency_hz(p: &ValveParams) -> Result<f64, ConfigError> {
    let reference = sine_amplitude(p, 2.0)?;
    let gain = |f: f64| -> Result<f64, ConfigError> { Ok(sine_amplitude(p, f)? / reference) };
    let target = std::f64::consts::FRAC_1_SQRT_2;
    let mut lo = 5.0;
    let mut hi = lo;
    while gain(hi)? >= target {
        lo = hi;
        hi *= 1.25;
        if hi > 1.5e3 {
            return Ok(f64::INFINITY);
        }
    }
    for _ in 0..14 {
        let mid = (lo * hi).sqrt();
        if gain(mid)? >= target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok((lo * hi).sqrt())
}

/// Duration of each direction of the hysteresis ramp, s.
pub const HYSTERESIS_RAMP_S: f64 = 10.0;

/// Hysteresis of the spool position, % of the stroke 2 x_max: largest position difference at
/// equal setpoint between a slow upward and downward ramp (0 -> 10 -> 0 V,
/// [`HYSTERESIS_RAMP_S`] each way; it includes the spool's small rate-dependent lag at that
/// speed, about 0.05 % for the MPYE presets).
pub fn hysteresis_percent(p: &ValveParams) -> Result<f64, ConfigError> {
    let mut q = p.clone();
    q.gas_dynamic_forces = false;
    let n = (HYSTERESIS_RAMP_S * q.rate_hz).ceil() as usize;
    let mut valve = Valve::new(q)?;
    let mut sweep = |voltage: &dyn Fn(usize) -> f64| -> Vec<f64> {
        (0..=n)
            .map(|i| {
                valve.command(voltage(i));
                valve.step().spool_position
            })
            .collect()
    };
    // settle at 0 V first, then up and down; outputs lag their command by one tick.
    sweep(&|_| 0.0);
    let up = sweep(&|i| 10.0 * i as f64 / n as f64);
    let down = sweep(&|i| 10.0 * (n - i) as f64 / n as f64);
    let width = up
        .iter()
        .zip(down.iter().rev())
        .map(|(u, d)| (u - d).abs())
        .fold(0.0, f64::max);
    Ok(100.0 * width / (2.0 * p.x_max))
}

/// The catalogue figures of a parameter set.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Datasheet {
    pub nominal_flow_l_min: f64,
    pub limit_frequency_hz: f64,
    pub leakage_l_min: f64,
    pub hysteresis_percent: f64,
}

/// Computes every catalogue figure with the set's flow model.
pub fn datasheet(p: &ValveParams) -> Result<Datasheet, ConfigError> {
    Ok(Datasheet {
        nominal_flow_l_min: nominal_flow_l_min(p, p.flow_model),
        limit_frequency_hz: limit_frequency_hz(p)?,
        leakage_l_min: leakage_l_min(p, p.flow_model),
        hysteresis_percent: hysteresis_percent(p)?,
    })
}
