//! The valve: solenoid, spool, four metering edges and one or two chambers, integrated with
//! fixed-step RK4.
//!
//! # Ports and edges (5/3-way, closed centre)
//! Edge 0 supply -> A and edge 3 B -> exhaust open for x > overlap (setpoint above 5 V);
//! edge 1 A -> exhaust and edge 2 supply -> B open for x < -overlap (below 5 V). With one
//! chamber port B is plugged: edges 2 and 3 carry no flow and `pressure_b` reports the exhaust
//! pressure.
//!
//! # Integration
//! Classical RK4 with `substeps` fixed steps per output tick. Why RK4 and not an adaptive or
//! implicit method: the output is on a fixed tick, the work per tick must be bounded and
//! allocation-free, and results must be bit-for-bit reproducible (replay); with the laminar
//! region of the flow functions the system is not stiff at the preset step sizes, and the
//! stability bound below is checked up front. The state is `[x, x', F_c, m_A, p_A, m_B, p_B, z]`
//! with z the position loop's integral state ([`super::drive`]; 0 in open loop).
//! End stops and sticking are applied between steps (see [`super::spool`]).
//!
//! # Stability
//! [`check_stability`] rejects a parameter set whose fastest mode the step cannot resolve:
//! `h |lambda| <= 2.5` for the spool (with the largest gas-dynamic stiffness and damping, at
//! full opening and choked supply flow) and for the solenoid lag, and `h lambda <= 1` for each
//! chamber, where `lambda = n R T / V * dG/dp` with the steepest (laminar) slope of the flow
//! function at full opening. The stricter chamber bound keeps RK4 monotone, so a pressure never
//! overshoots the pressure it approaches: every pressure stays within [exhaust, supply].
//!
//! # Commands
//! `command()` is an event that takes effect at the next `step()`. A setpoint outside
//! [0, 10] V is clamped and counted; a non-finite one is rejected (the previous one is held)
//! and counted.

use super::chamber::{Chamber, Geometry, Inflow};
use super::drive::Drive;
use super::gas::{RHO_NORMAL, R_AIR};
pub use super::orifice::FlowRegime;
use super::orifice::{EdgeFlow, Jet, Orifice, Thermal};
use super::params::{ConfigError, ValveParams};
use super::solenoid::{Solenoid, CENTRE_VOLTAGE, VOLTAGE_RANGE};
use super::spool::{EdgeForce, Spool};

/// What happened to a setpoint command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandOutcome {
    Accepted,
    Clamped,
    Rejected,
}

/// Everything the valve outputs at one tick. SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Output {
    pub tick: u64,
    pub time_s: f64,
    /// Last finite setpoint received, V.
    pub command_voltage: f64,
    /// Setpoint after clamping to [0, 10] V, V.
    pub applied_voltage: f64,
    /// The solenoid's force on the spool, N: F_c (open loop, against the spring) or the
    /// position loop's clamped drive force (see [`super::drive`]).
    pub control_force: f64,
    pub spool_position: f64,
    pub spool_velocity: f64,
    /// spool_position / x_max, in [-1, 1].
    pub opening: f64,
    /// kg/s through supply->A, A->exhaust, supply->B, B->exhaust (positive in that direction).
    pub edge_mass_flow: [f64; 4],
    /// kg/s net into chamber A.
    pub mass_flow: f64,
    /// Net volume flow into A at chamber A's state, m^3/s (eq. 2).
    pub volume_flow: f64,
    /// Net volume flow into A at DIN 1343 normal conditions, m^3/s.
    pub standard_volume_flow: f64,
    pub pressure_a: f64,
    pub pressure_b: f64,
    pub supply_pressure: f64,
    pub exhaust_pressure: f64,
    pub flow_regime: FlowRegime,
    /// Gas-dynamic force, N, positive when it acts towards the centre (closing).
    pub gas_dynamic_force: f64,
    pub clamped_commands: u64,
    pub rejected_commands: u64,
}

const X: usize = 0;
const V: usize = 1;
const F: usize = 2;
const MA: usize = 3;
const PA: usize = 4;
const MB: usize = 5;
const PB: usize = 6;
/// Index of the position loop's integral state in [`State`] (0 in open loop).
const Z: usize = 7;
pub(crate) const N: usize = 8;
/// Index of the spool position in [`State`].
pub(crate) const SPOOL_POSITION: usize = X;
/// Index of the spool velocity in [`State`].
pub(crate) const SPOOL_VELOCITY: usize = V;
/// Index of the solenoid force lag state in [`State`].
pub(crate) const SOLENOID_FORCE: usize = F;
/// `[x, x', F_c, m_A, p_A, m_B, p_B, z]`.
pub(crate) type State = [f64; N];
/// Indices of chamber A's and B's `(m, p)` in [`State`].
pub(crate) const CHAMBER_STATE: [(usize, usize); 2] = [(MA, PA), (MB, PB)];

/// One classical RK4 step of size `h` of `dy/dt = f(y)`.
pub(crate) fn rk4_step<const M: usize>(
    y: &mut [f64; M],
    h: f64,
    f: impl Fn(&[f64; M]) -> [f64; M],
) {
    let k1 = f(y);
    rk4_step_from(y, h, k1, f);
}

/// [`rk4_step`] with its first stage `k1 = f(y)` given (the same bits when it is).
pub(crate) fn rk4_step_from<const M: usize>(
    y: &mut [f64; M],
    h: f64,
    k1: [f64; M],
    f: impl Fn(&[f64; M]) -> [f64; M],
) {
    let add = |y: &[f64; M], k: &[f64; M], c: f64| -> [f64; M] {
        let mut r = *y;
        for i in 0..M {
            r[i] += c * k[i];
        }
        r
    };
    let k2 = f(&add(y, &k1, 0.5 * h));
    let k3 = f(&add(y, &k2, 0.5 * h));
    let k4 = f(&add(y, &k3, h));
    for i in 0..M {
        y[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    }
}

/// Everything derived from the parameters that the step needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Model {
    orifice: Orifice,
    spool: Spool,
    drive: Drive,
    solenoid: Solenoid,
    chambers: [Chamber; 2],
    /// The fixed chambers' geometry ([`Chamber::fixed_geometry`]), computed once.
    geometry: [Geometry; 2],
    two_chambers: bool,
    supply_pressure: f64,
    exhaust_pressure: f64,
    supply_temperature: f64,
    ambient_temperature: f64,
    /// The flow's temperature terms of the supply and of the exhaust (at ambient temperature),
    /// computed once ([`Orifice::at_temperature`]).
    supply_thermal: Thermal,
    exhaust_thermal: Thermal,
    h: f64,
    substeps: u32,
    rate_hz: f64,
}

/// What the rates take from [`Aux`] besides the setpoint force: the edges' mass flows, kg/s, and
/// the gas-dynamic force, N. Both depend on the state only, not on the setpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Forcing {
    mass_flow: [f64; 4],
    gas_dynamic_force: f64,
}

impl Aux {
    fn forcing(&self) -> Forcing {
        Forcing {
            mass_flow: self.edges.map(|e| e.mass_flow),
            gas_dynamic_force: self.gas_dynamic_force,
        }
    }
}

/// Which of the two distinct openings each edge has: edges 0 and 3 open with the spool
/// (x - o), edges 1 and 2 against it (-x - o); see [`Model::openings`].
const EDGE_SIDE: [usize; 4] = [0, 1, 1, 0];

/// Instantaneous flows and forces at one state.
#[derive(Debug, Clone, Copy)]
struct Aux {
    edges: [EdgeFlow; 4],
    openings: [f64; 4],
    gas_dynamic_force: f64,
    /// Setpoint force F_c (eq. 1).
    setpoint_force: f64,
}

const NO_FLOW: EdgeFlow = EdgeFlow {
    mass_flow: 0.0,
    regime: FlowRegime::Closed,
    upstream_pressure: 0.0,
    upstream_temperature: 0.0,
    jet: Jet {
        upstream_pressure: 0.0,
        pressure_ratio: 0.0,
        effective_area: 0.0,
    },
};

impl Model {
    fn new(p: &ValveParams) -> Self {
        let chamber = |b: bool| Chamber {
            volume: p.chamber_volume(b),
            process: p.thermo_process,
            polytropic_exponent: p.polytropic_exponent,
            ambient_temperature: p.ambient_temperature,
            heat_transfer: p.heat_transfer,
        };
        let chambers = [chamber(false), chamber(true)];
        let orifice = Orifice::new(p, p.flow_model);
        Model {
            orifice,
            spool: Spool::new(p),
            drive: Drive::new(p),
            solenoid: Solenoid {
                k_em: p.k_em,
                t_em: p.t_em,
            },
            chambers,
            geometry: chambers.map(|c| c.fixed_geometry()),
            two_chambers: p.chambers == 2,
            supply_pressure: p.supply_pressure,
            exhaust_pressure: p.exhaust_pressure,
            supply_temperature: p.supply_temperature,
            ambient_temperature: p.ambient_temperature,
            supply_thermal: orifice.at_temperature(p.supply_temperature),
            exhaust_thermal: orifice.at_temperature(p.ambient_temperature),
            h: p.step_size(),
            substeps: p.substeps as u32,
            rate_hz: p.rate_hz,
        }
    }

    /// Geometric openings of the four edges at spool position x: `[x - o, -x - o, -x - o, x - o]`
    /// (edge i has the opening of [`EDGE_SIDE`]`[i]`).
    fn openings(&self, x: f64) -> [f64; 4] {
        let x = x.clamp(-self.spool.x_max, self.spool.x_max);
        let o = self.orifice.port.overlap;
        [x - o, -x - o, -x - o, x - o]
    }

    /// Geometry of the two fixed chambers.
    pub(crate) fn fixed_geometry(&self) -> [Geometry; 2] {
        self.geometry
    }

    /// Temperatures of chambers A and B at state y and geometry `geo`, K.
    pub(crate) fn temperatures(&self, y: &State, geo: &[Geometry; 2]) -> [f64; 2] {
        [0, 1].map(|i| {
            let (m, p) = CHAMBER_STATE[i];
            self.chambers[i].temperature(y[p], y[m], geo[i].volume)
        })
    }

    /// The flow's temperature terms of a chamber at temperature `t`: the exhaust's when `t`
    /// has their bits (an isothermal chamber is at ambient temperature), else computed.
    fn chamber_thermal(&self, t: f64) -> Thermal {
        if t.to_bits() == self.exhaust_thermal.temperature.to_bits() {
            self.exhaust_thermal
        } else {
            self.orifice.at_temperature(t)
        }
    }

    /// Flows and forces at state y with applied voltage u.
    fn aux(&self, y: &State, u: f64, geo: &[Geometry; 2]) -> Aux {
        let s = self.openings(y[X]);
        let port = &self.orifice.port;
        // Edges 0 and 3 have one opening, edges 1 and 2 the other: each port area and effective
        // opening once.
        let side = [port.uncovered(s[0]), port.uncovered(s[1])];
        let side_xe = side.map(|u| port.effective_uncovered(u));
        let uncovered = EDGE_SIDE.map(|i| side[i]);
        let xe = EDGE_SIDE.map(|i| side_xe[i]);
        let (ps, ts) = (self.supply_pressure, &self.supply_thermal);
        let (pe, te) = (self.exhaust_pressure, &self.exhaust_thermal);
        let [ta, tb] = self.temperatures(y, geo);
        let ta = self.chamber_thermal(ta);
        let o = &self.orifice;
        let mut edges = [
            o.flow_at(xe[0], ps, ts, y[PA], &ta),
            o.flow_at(xe[1], y[PA], &ta, pe, te),
            NO_FLOW,
            NO_FLOW,
        ];
        if self.two_chambers {
            let tb = self.chamber_thermal(tb);
            edges[2] = o.flow_at(xe[2], ps, ts, y[PB], &tb);
            edges[3] = o.flow_at(xe[3], y[PB], &tb, pe, te);
        }
        let mut forces = [EdgeForce::default(); 4];
        for i in 0..4 {
            forces[i] = self.spool.edge_force(uncovered[i], xe[i], &edges[i]);
        }
        Aux {
            edges,
            openings: s,
            gas_dynamic_force: self.spool.gas_dynamic_force(y[X], y[V], &forces),
            setpoint_force: self.solenoid.force(u, y[F]),
        }
    }

    /// dy/dt with chamber geometry `geo`.
    pub(crate) fn rates(&self, y: &State, u: f64, geo: &[Geometry; 2]) -> State {
        self.rates_from(y, u, geo, &self.aux(y, u, geo))
    }

    /// dy/dt from the flows and forces `a` at state y ([`Model::aux`]).
    fn rates_from(&self, y: &State, u: f64, geo: &[Geometry; 2], a: &Aux) -> State {
        self.rates_with(y, u, geo, &a.forcing(), a.setpoint_force)
    }

    /// dy/dt from the edge flows and gas-dynamic force `w` and the setpoint force `f_c` at y.
    fn rates_with(&self, y: &State, u: f64, geo: &[Geometry; 2], w: &Forcing, f_c: f64) -> State {
        let g = w.mass_flow;
        let (ts, te) = (self.supply_temperature, self.ambient_temperature);
        let mut d = [0.0; N];
        d[X] = y[V];
        let drive = self.drive.net_force(y[X], y[V], f_c, y[Z]);
        d[V] = self.spool.acceleration(y[V], drive, w.gas_dynamic_force);
        d[F] = self.solenoid.force_rate(u, y[F]);
        d[Z] = self.drive.integral_rate(y[X], y[V], f_c, y[Z]);
        let inflow = |g_supply: f64, g_exhaust: f64| {
            [
                Inflow {
                    mass_flow: g_supply,
                    temperature: ts,
                },
                Inflow {
                    mass_flow: -g_exhaust,
                    temperature: te,
                },
            ]
        };
        (d[MA], d[PA]) = self.chambers[0].rates(y[PA], y[MA], &inflow(g[0], g[1]), &geo[0]);
        if self.two_chambers {
            (d[MB], d[PB]) = self.chambers[1].rates(y[PB], y[MB], &inflow(g[2], g[3]), &geo[1]);
        }
        d
    }

    /// One RK4 step of size h of the fixed chambers, then end stops and sticking. `at_y`: the
    /// edge flows and gas-dynamic force at y, if known.
    fn rk4(&self, y: &mut State, u: f64, at_y: Option<&Forcing>) {
        let geo = self.fixed_geometry();
        let v_before = y[V];
        let rates = |y: &State| self.rates(y, u, &geo);
        match at_y {
            Some(w) => {
                let k1 = self.rates_with(y, u, &geo, w, self.solenoid.force(u, y[F]));
                rk4_step_from(y, self.h, k1, rates);
            }
            None => rk4_step(y, self.h, rates),
        }
        self.settle(y, v_before, u, &geo);
    }

    /// After a step: the spool's end stops and sticking (spool velocity `v_before` at the
    /// start of the step).
    pub(crate) fn settle(&self, y: &mut State, v_before: f64, u: f64, geo: &[Geometry; 2]) {
        let (mut x, mut v) = (y[X], y[V]);
        self.spool.end_stops(&mut x, &mut v);
        (y[X], y[V]) = (x, v);
        if self.spool.may_stick(y[V], v_before) {
            let mut rest = *y;
            rest[V] = 0.0;
            let a = self.aux(&rest, u, geo);
            let drive = self
                .drive
                .net_force(rest[X], 0.0, a.setpoint_force, rest[Z]);
            let applied = self.spool.applied_force(drive, a.gas_dynamic_force);
            if self.spool.sticks(applied) {
                y[V] = 0.0;
            }
        }
    }

    /// Initial state: spool centred at rest, force at the centre demand, chambers at exhaust
    /// pressure and ambient temperature.
    pub(crate) fn initial_state(&self, geo: &[Geometry; 2]) -> State {
        self.state_at([self.exhaust_pressure; 2], geo)
    }

    /// Spool centred at rest, force at the centre demand, chambers A and B at `pressures` (Pa)
    /// and ambient temperature.
    pub(crate) fn state_at(&self, pressures: [f64; 2], geo: &[Geometry; 2]) -> State {
        let mut y = [0.0; N];
        y[F] = self.solenoid.demand(CENTRE_VOLTAGE);
        for (i, (m, p)) in CHAMBER_STATE.into_iter().enumerate() {
            y[p] = pressures[i];
            y[m] = self.chambers[i].mass(pressures[i], self.ambient_temperature, geo[i].volume);
        }
        y
    }

    /// A typical magnitude of each state variable (its unit), for relative perturbations:
    /// x_max, x_max / T_m (the spool's velocity scale), the full-scale force k_em 5 V, the
    /// chambers' mass and pressure at supply. A state without an entry here gets 1.
    pub(crate) fn state_scale(&self, geo: &[Geometry; 2]) -> State {
        let mut s = [1.0; N];
        s[X] = self.spool.x_max;
        s[V] = self.spool.x_max * (self.drive.stiffness / self.spool.mass).sqrt();
        s[F] = self.solenoid.k_em * CENTRE_VOLTAGE;
        // the loop's integral of the force error, N s (its time constant times the force scale)
        s[Z] = s[F] * self.drive.integral_time.max(self.h);
        for (i, (m, p)) in CHAMBER_STATE.into_iter().enumerate() {
            s[p] = self.supply_pressure;
            s[m] = self.chambers[i].mass(
                self.supply_pressure,
                self.ambient_temperature,
                geo[i].volume,
            );
        }
        s
    }

    /// Spool travel to either end stop, m.
    pub(crate) fn x_max(&self) -> f64 {
        self.spool.x_max
    }

    /// Step size of one RK4 step, s, and RK4 steps per output tick.
    pub(crate) fn step_size(&self) -> (f64, u32) {
        (self.h, self.substeps)
    }

    /// Applies the end-of-tick rule of a lag-free solenoid (its force is the demand).
    pub(crate) fn end_tick(&self, y: &mut State, u: f64) {
        if self.solenoid.t_em == 0.0 {
            y[F] = self.solenoid.demand(u);
        }
    }
}

/// Checks that RK4 with the step `1/(rate_hz substeps)` is stable for this parameter set.
pub fn check_stability(p: &ValveParams) -> Result<(), ConfigError> {
    check_stability_at(p, [p.chamber_volume(false), p.chamber_volume(true)])
}

/// [`check_stability`] with the chamber volumes `volumes` (A, B) in place of the fixed ones:
/// a moving chamber is checked at its smallest volume, where its pressure mode is fastest.
pub fn check_stability_at(p: &ValveParams, volumes: [f64; 2]) -> Result<(), ConfigError> {
    p.validate()?;
    let m = Model::new(p);
    let h = m.h;
    let need = |what: &str, rate: f64, limit: f64| -> Result<(), ConfigError> {
        if h * rate <= limit {
            return Ok(());
        }
        let substeps = (rate * limit.recip() / p.rate_hz).ceil();
        Err(ConfigError::Unstable(format!(
            "{what}: fastest mode {rate:.4e} 1/s needs a step <= {:.3e} s, have {h:.3e} s \
             (rate_hz {}, substeps {}); use substeps >= {substeps} or change the parameters",
            limit / rate,
            p.rate_hz,
            p.substeps
        )))
    };
    // Full-opening edge with choked supply flow: largest gas-dynamic coefficients and flows.
    let s_full = p.x_max - p.overlap;
    let x_full = m.orifice.port.effective(s_full);
    let open_edges = if p.chambers == 2 { 2.0 } else { 1.0 };
    let choked = m.orifice.flow(
        x_full,
        p.supply_pressure,
        p.supply_temperature,
        0.1 * p.supply_pressure,
        p.supply_temperature,
    );
    let f = m
        .spool
        .edge_force(m.orifice.port.uncovered(s_full), x_full, &choked);
    let stiffness = p.spring_stiffness + open_edges * f.stiffness;
    let damping = p.viscous_friction + open_edges * f.damping;
    let disc = damping * damping - 4.0 * p.spool_mass * stiffness;
    let spool_rate = if disc >= 0.0 {
        (damping + disc.sqrt()) / (2.0 * p.spool_mass)
    } else {
        (stiffness / p.spool_mass).sqrt()
    };
    need("spool (mass, stiffness, damping)", spool_rate, 2.5)?;
    if p.t_em > 0.0 {
        need("solenoid lag t_em", 1.0 / p.t_em, 2.5)?;
    }
    // Steepest slope dG/dp of the flow function: the laminar region at full opening.
    let dp = 0.5 * (1.0 - p.laminar_ratio) * p.supply_pressure;
    let t_max = p.supply_temperature.max(p.ambient_temperature);
    let laminar = m.orifice.flow(
        x_full,
        p.supply_pressure,
        t_max,
        p.supply_pressure - dp,
        t_max,
    );
    let slope = laminar.mass_flow / dp * (1.0 + p.leak_opening / x_full);
    for (i, c) in m.chambers.iter().enumerate().take(p.chambers as usize) {
        let heat = c.exponent() * c.exponent();
        let rate = heat * R_AIR * t_max / volumes[i] * slope;
        let what = match (i, volumes[i] == p.chamber_volume(i == 1)) {
            (0, true) => "chamber A (volume_a + dead_volume_a vs. valve flow)",
            (_, true) => "chamber B (volume_b + dead_volume_b vs. valve flow)",
            (0, false) => "chamber A (the actuator's smallest volume vs. valve flow)",
            _ => "chamber B (the actuator's smallest volume vs. valve flow)",
        };
        need(what, rate, 1.0)?;
    }
    Ok(())
}

/// Numbers in a valve's integrator state ([`ValveState::integrator`]).
pub const STATE_LEN: usize = N;

/// A valve's dynamic state at a tick boundary: everything [`Valve::step`] reads besides the
/// parameters. A valve restored from it ([`Valve::restore`]) steps to the same bits as the one
/// it was taken from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ValveState {
    /// `[x, x', F_c, m_A, p_A, m_B, p_B, z]`: spool position and velocity, the solenoid's force
    /// lag, chamber A's and B's gas mass and pressure, the position loop's integral.
    pub integrator: [f64; STATE_LEN],
    /// The setpoint as commanded and as applied (clamped), V.
    pub command_voltage: f64,
    pub applied_voltage: f64,
    /// Output ticks since start or reset, and the clamped and rejected setpoints counted.
    pub tick: u64,
    pub clamped: u64,
    pub rejected: u64,
}

/// Words in [`ValveState::words`].
pub const STATE_WORDS: usize = STATE_LEN + 5;

impl ValveState {
    /// Every field as its bits, in declaration order: the integrator, the two setpoints, the
    /// three counters. Two states with the same words step the same.
    pub fn words(&self) -> [u64; STATE_WORDS] {
        let mut w = [0; STATE_WORDS];
        let floats = self
            .integrator
            .iter()
            .chain([&self.command_voltage, &self.applied_voltage]);
        for (w, x) in w.iter_mut().zip(floats) {
            *w = x.to_bits();
        }
        w[STATE_LEN + 2..].copy_from_slice(&[self.tick, self.clamped, self.rejected]);
        w
    }

    /// The state of [`ValveState::words`].
    pub fn from_words(w: &[u64; STATE_WORDS]) -> Self {
        let mut integrator = [0.0; STATE_LEN];
        for (x, w) in integrator.iter_mut().zip(w) {
            *x = f64::from_bits(*w);
        }
        ValveState {
            integrator,
            command_voltage: f64::from_bits(w[STATE_LEN]),
            applied_voltage: f64::from_bits(w[STATE_LEN + 1]),
            tick: w[STATE_LEN + 2],
            clamped: w[STATE_LEN + 3],
            rejected: w[STATE_LEN + 4],
        }
    }
}

/// The simulated valve.
#[derive(Debug, Clone)]
pub struct Valve {
    params: ValveParams,
    model: Model,
    y: State,
    /// The edge flows and gas-dynamic force the last output was computed from, with the state
    /// they are at: the next tick's first RK4 stage is at that state and reuses them (the same
    /// bits; a state changed in between, by `reset` or an actuator, does not match).
    last_forcing: Option<(State, Forcing)>,
    command_voltage: f64,
    applied_voltage: f64,
    tick: u64,
    clamped: u64,
    rejected: u64,
}

impl Valve {
    /// A valve at rest (spool centred, chambers at exhaust pressure). Rejects a parameter set
    /// that is invalid or cannot be integrated stably.
    pub fn new(params: ValveParams) -> Result<Self, ConfigError> {
        check_stability(&params)?;
        let model = Model::new(&params);
        let mut v = Valve {
            params,
            model,
            y: model.initial_state(&model.fixed_geometry()),
            last_forcing: None,
            command_voltage: CENTRE_VOLTAGE,
            applied_voltage: CENTRE_VOLTAGE,
            tick: 0,
            clamped: 0,
            rejected: 0,
        };
        v.reset();
        Ok(v)
    }

    pub fn params(&self) -> &ValveParams {
        &self.params
    }

    /// New parameters, effective from the next step; the state is kept (a volume change keeps
    /// pressure and temperature). Rejected (nothing changes) if invalid or unstable.
    pub fn update_params(&mut self, params: ValveParams) -> Result<(), ConfigError> {
        check_stability(&params)?;
        let model = Model::new(&params);
        let (old, new) = (self.model.fixed_geometry(), model.fixed_geometry());
        self.replace_model(model, params, &old, &new);
        Ok(())
    }

    /// [`Valve::update_params`] with the chambers' geometry before (`old`) and after (`new`)
    /// given by the caller (an actuator's), parameters already checked: each chamber keeps its
    /// pressure and temperature, its gas mass follows the new volume.
    pub(crate) fn update_params_at(
        &mut self,
        params: ValveParams,
        old: &[Geometry; 2],
        new: &[Geometry; 2],
    ) {
        self.replace_model(Model::new(&params), params, old, new);
    }

    fn replace_model(
        &mut self,
        model: Model,
        params: ValveParams,
        old: &[Geometry; 2],
        new: &[Geometry; 2],
    ) {
        let t = self.model.temperatures(&self.y, old);
        for (i, (m, p)) in CHAMBER_STATE.into_iter().enumerate() {
            self.y[m] = model.chambers[i].mass(self.y[p], t[i], new[i].volume);
        }
        if model.solenoid.t_em == 0.0 {
            self.y[F] = model.solenoid.demand(self.applied_voltage);
        }
        self.model = model;
        self.params = params;
        self.last_forcing = None;
    }

    /// Back to the initial state: spool centred, chambers at exhaust, 5 V, counters zero.
    pub fn reset(&mut self) {
        self.y = self.model.initial_state(&self.model.fixed_geometry());
        self.command_voltage = CENTRE_VOLTAGE;
        self.applied_voltage = CENTRE_VOLTAGE;
        self.tick = 0;
        self.clamped = 0;
        self.rejected = 0;
    }

    /// A new setpoint, V; takes effect at the next step.
    pub fn command(&mut self, setpoint_v: f64) -> CommandOutcome {
        if !setpoint_v.is_finite() {
            self.rejected += 1;
            return CommandOutcome::Rejected;
        }
        self.command_voltage = setpoint_v;
        self.applied_voltage = setpoint_v.clamp(VOLTAGE_RANGE.0, VOLTAGE_RANGE.1);
        if self.applied_voltage != setpoint_v {
            self.clamped += 1;
            CommandOutcome::Clamped
        } else {
            CommandOutcome::Accepted
        }
    }

    /// Advances one output tick (`substeps` RK4 steps) and returns the state at its end.
    pub fn step(&mut self) -> Output {
        let u = self.applied_voltage;
        let same_state =
            |(y, _): &(State, Forcing)| y.map(f64::to_bits) == self.y.map(f64::to_bits);
        let mut at_y = self.last_forcing.take().filter(same_state).map(|(_, w)| w);
        for _ in 0..self.model.substeps {
            self.model.rk4(&mut self.y, u, at_y.take().as_ref());
        }
        self.model.end_tick(&mut self.y, u);
        self.tick += 1;
        let geo = self.model.fixed_geometry();
        let a = self.model.aux(&self.y, u, &geo);
        self.last_forcing = Some((self.y, a.forcing()));
        self.output_from(&geo, &a)
    }

    /// The output at the current state (what the last `step` returned).
    pub fn output(&self) -> Output {
        self.output_at(&self.model.fixed_geometry())
    }

    /// The output at the current state with chamber geometry `geo`.
    pub(crate) fn output_at(&self, geo: &[Geometry; 2]) -> Output {
        let a = self.model.aux(&self.y, self.applied_voltage, geo);
        self.output_from(geo, &a)
    }

    /// The output at the current state from its flows and forces `a`.
    fn output_from(&self, geo: &[Geometry; 2], a: &Aux) -> Output {
        let m = &self.model;
        let y = &self.y;
        let g = a.edges.map(|e| e.mass_flow);
        let mass_flow = g[0] - g[1];
        let t_a = m.temperatures(y, geo)[0];
        let regime = if a.openings[0] > 0.0 {
            a.edges[0].regime
        } else if a.openings[1] > 0.0 {
            a.edges[1].regime
        } else {
            FlowRegime::Closed
        };
        Output {
            tick: self.tick,
            time_s: self.tick as f64 / m.rate_hz,
            command_voltage: self.command_voltage,
            applied_voltage: self.applied_voltage,
            control_force: m.drive.solenoid_force(y[X], y[V], a.setpoint_force, y[Z]),
            spool_position: y[X],
            spool_velocity: y[V],
            opening: y[X] / m.spool.x_max,
            edge_mass_flow: g,
            mass_flow,
            volume_flow: mass_flow * R_AIR * t_a / y[PA],
            standard_volume_flow: mass_flow / RHO_NORMAL,
            pressure_a: y[PA],
            pressure_b: if m.two_chambers {
                y[PB]
            } else {
                m.exhaust_pressure
            },
            supply_pressure: m.supply_pressure,
            exhaust_pressure: m.exhaust_pressure,
            flow_regime: regime,
            gas_dynamic_force: a.gas_dynamic_force * y[X].signum() * f64::from(y[X] != 0.0),
            clamped_commands: self.clamped,
            rejected_commands: self.rejected,
        }
    }

    /// The dynamic state now (see [`ValveState`]).
    pub fn snapshot(&self) -> ValveState {
        ValveState {
            integrator: self.y,
            command_voltage: self.command_voltage,
            applied_voltage: self.applied_voltage,
            tick: self.tick,
            clamped: self.clamped,
            rejected: self.rejected,
        }
    }

    /// Puts back a state taken at a tick boundary by [`Valve::snapshot`] of a valve with the
    /// same parameters; the next step continues as that valve's would have (the flows of the
    /// last output, which the next tick's first RK4 stage reuses, are recomputed from it).
    pub fn restore(&mut self, s: &ValveState) {
        self.y = s.integrator;
        self.command_voltage = s.command_voltage;
        self.applied_voltage = s.applied_voltage;
        self.tick = s.tick;
        self.clamped = s.clamped;
        self.rejected = s.rejected;
        let geo = self.model.fixed_geometry();
        let a = self.model.aux(&self.y, self.applied_voltage, &geo);
        self.last_forcing = Some((self.y, a.forcing()));
    }

    /// Gas mass in chambers A and B, kg.
    pub fn chamber_masses(&self) -> [f64; 2] {
        [self.y[MA], self.y[MB]]
    }

    /// Chamber temperatures A and B, K.
    pub fn chamber_temperatures(&self) -> [f64; 2] {
        self.model
            .temperatures(&self.y, &self.model.fixed_geometry())
    }

    /// The model, for a system that integrates the valve together with an actuator.
    pub(crate) fn model(&self) -> &Model {
        &self.model
    }

    /// The applied (clamped) setpoint, V.
    pub(crate) fn applied(&self) -> f64 {
        self.applied_voltage
    }

    /// The state, for a system that integrates the valve together with an actuator.
    pub(crate) fn state(&self) -> &State {
        &self.y
    }

    /// The state, mutable (see [`Valve::state`]).
    pub(crate) fn state_mut(&mut self) -> &mut State {
        &mut self.y
    }

    /// Counts one output tick of a system that advanced the state itself.
    pub(crate) fn count_tick(&mut self) {
        self.tick += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(o: &Output) -> Vec<u64> {
        let g = o.edge_mass_flow;
        [
            o.control_force,
            o.spool_position,
            o.spool_velocity,
            o.mass_flow,
        ]
        .into_iter()
        .chain(g)
        .chain([o.pressure_a, o.pressure_b, o.gas_dynamic_force])
        .map(f64::to_bits)
        .collect()
    }

    /// The first RK4 stage of a tick reuses the flows of the last output (`last_forcing`):
    /// every tick must give the bits of a valve that computes them afresh, also after a
    /// parameter change, a reset and a state changed from outside (as an actuator does).
    #[test]
    fn reusing_the_last_outputs_flows_gives_the_bits_of_computing_them_again() {
        let p = ValveParams::preset(super::super::DEFAULT_PRESET).expect("preset");
        let mut valve = Valve::new(p.clone()).expect("valve");
        let mut reused = 0;
        for tick in 0..400u32 {
            valve.command(5.0 + 4.0 * (f64::from(tick) * 0.05).sin());
            match tick {
                100 => {
                    let mut q = p.clone();
                    q.supply_pressure *= 0.8;
                    valve.update_params(q).expect("params");
                    // the state may keep its bits across a parameter change; the flows do not
                    assert!(
                        valve.last_forcing.is_none(),
                        "flows kept across new parameters"
                    );
                }
                200 => valve.reset(),
                300 => valve.state_mut()[PA] *= 1.01,
                _ => {}
            }
            let mut fresh = valve.clone();
            fresh.last_forcing = None;
            reused += u32::from(valve.last_forcing.is_some_and(|(y, _)| y == valve.y));
            assert_eq!(bits(&valve.step()), bits(&fresh.step()), "tick {tick}");
        }
        assert!(reused >= 396, "reused on {reused} of 400 ticks");
    }

    /// The edge flows take a chamber's temperature terms from the exhaust's when its
    /// temperature has their bits (an isothermal chamber) and compute them otherwise; the
    /// supply's and the exhaust's are computed once: every flow must have the bits of
    /// `Orifice::flow`, which computes them from the temperatures afresh.
    #[test]
    fn the_flows_temperature_terms_are_those_of_each_sides_temperature() {
        use super::super::gas::ThermoProcess;
        let mut p = ValveParams::preset(super::super::DEFAULT_PRESET).expect("preset");
        p.chambers = 2;
        p.supply_temperature = p.ambient_temperature + 20.0;
        for process in [ThermoProcess::Isothermal, ThermoProcess::Adiabatic] {
            p.thermo_process = process;
            let m = Model::new(&p);
            let geo = m.fixed_geometry();
            let mut y = m.state_at([3.0e5, 5.5e5], &geo);
            // adiabatic: chamber A warmer, B colder than ambient
            (y[MA], y[MB]) = (0.9 * y[MA], 1.1 * y[MB]);
            let [ta, tb] = m.temperatures(&y, &geo);
            assert_eq!(
                ta == p.ambient_temperature,
                process == ThermoProcess::Isothermal
            );
            let (ps, ts, pe, te) = (
                p.supply_pressure,
                p.supply_temperature,
                p.exhaust_pressure,
                p.ambient_temperature,
            );
            for f in [-0.8, -0.1, -0.02, 0.0, 0.02, 0.1, 0.8] {
                y[X] = f * m.x_max();
                let a = m.aux(&y, 5.0, &geo);
                let xe = a.openings.map(|s| m.orifice.port.effective(s));
                let o = &m.orifice;
                let fresh = [
                    o.flow(xe[0], ps, ts, y[PA], ta),
                    o.flow(xe[1], y[PA], ta, pe, te),
                    o.flow(xe[2], ps, ts, y[PB], tb),
                    o.flow(xe[3], y[PB], tb, pe, te),
                ];
                for (i, (e, want)) in a.edges.iter().zip(&fresh).enumerate() {
                    let what = format!("{process:?} x {f} x_max edge {i}");
                    assert_eq!(e.mass_flow.to_bits(), want.mass_flow.to_bits(), "{what}");
                    assert_eq!(e, want, "{what}");
                }
            }
        }
    }
}
