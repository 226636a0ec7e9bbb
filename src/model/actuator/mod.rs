//! Actuators on the valve's ports, coupled both ways: the actuator's volumes and their rates
//! enter the chamber equations (the p dV work, [`super::chamber`]), the chamber pressures drive
//! the actuator. One module per physical part:
//! - [`cylinder`]: double-acting cylinder on ports A and B (Festo DSNU-25 preset).
//! - [`muscle`]: fluidic muscle (Festo DMSP-10/-20/-40, Tondu-Lopez fitted to the catalogue)
//!   and a single muscle lifting a load on port A.
//! - [`joint`]: an antagonistic muscle pair on a pulley driving a revolute joint, two valves.
//! - [`contact`]: the end stops (penalty contact with Hunt-Crossley damping).
//!
//! `fixed` ([`Actuator::Fixed`]) is the valve's own fixed chambers and the default: its
//! [`Actuated`] steps the [`Valve`] itself, so its output bits are the valve's.
//!
//! # Integration
//! [`Actuated`] advances its one or two valves and the mechanism in the same classical RK4
//! step: the state is `[valve 0 (7), valve 1 (7), q, q']`, q the mechanism's coordinate (m or
//! rad). Deterministic and allocation-free per step. A step over which the mechanism enters or
//! leaves an end stop is redone as two steps split at the contact instant (event location,
//! [`contact`]). The spool's own end stops and sticking act after each step, as in the valve.
//!
//! # Stability
//! [`Actuated::new`] checks every valve at its chambers' smallest volumes
//! ([`super::valve::check_stability_at`]: the chamber mode is fastest there) and the
//! mechanism's fastest modes (stop contact, regularised friction) against the step.
//!
//! Units: SI throughout (m, rad, N, N m, Pa absolute, kg, s).

pub mod contact;
pub mod cylinder;
pub mod joint;
pub mod muscle;
pub mod table;

use thiserror::Error;

use self::contact::Stop;
use self::cylinder::Cylinder;
use self::joint::MusclePair;
use self::muscle::MuscleLoad;
use super::chamber::Geometry;
use super::params::{ConfigError, ValveParams};
use super::valve::{
    check_stability_at, rk4_step, CommandOutcome, Output, Valve, ValveState, CHAMBER_STATE, N,
    SPOOL_VELOCITY,
};

/// An invalid actuator or actuator-valve combination.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ActuatorError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("actuator parameter `{name}` = {value} is out of range: allowed [{min:e}, {max:e}]")]
    OutOfRange {
        name: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error(
        "the {actuator} actuator needs {needed} valve(s) with `chambers` = {chambers}, got {got}"
    )]
    Valves {
        actuator: &'static str,
        needed: usize,
        chambers: i64,
        got: String,
    },
    #[error(
        "valve {index}: `{name}` = {value} differs from valve 0's {first}: the valves of one \
         actuator share one integration step"
    )]
    Mismatch {
        index: usize,
        name: &'static str,
        value: f64,
        first: f64,
    },
    #[error("a running {had} actuator cannot become a {got} actuator")]
    Kind {
        had: &'static str,
        got: &'static str,
    },
}

/// What the valve(s) drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuator {
    /// The valve's own fixed chamber(s) of `volume_a` / `volume_b` (the default).
    Fixed,
    Cylinder(Cylinder),
    Muscle(MuscleLoad),
    MusclePair(MusclePair),
}

/// How a joint moves, which sets the units of its [`JointState`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// A cylinder's piston, a muscle's contraction: m, m/s, N.
    Linear,
    /// A muscle pair's pulley: rad, rad/s, N m.
    Revolute,
}

impl Motion {
    /// The units of position, velocity and effort.
    pub fn units(self) -> [&'static str; 3] {
        match self {
            Motion::Linear => ["m", "m/s", "N"],
            Motion::Revolute => ["rad", "rad/s", "N m"],
        }
    }
}

/// The mechanism's coordinate, its rate and its effort (force, N, or torque, N m: the pressures'
/// net force on the cylinder's piston, the muscle's tension, the pair's net torque).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    pub position: f64,
    pub velocity: f64,
    pub effort: f64,
}

/// One tick of an actuated system. Valve 1's output is the default for a one-valve system.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatedOutput {
    pub valves: [Output; 2],
    /// `None` for [`Actuator::Fixed`].
    pub joint: Option<JointState>,
    /// Volumes (m^3), temperatures (K) and gas masses (kg) of chambers [valve][A, B].
    pub volumes: [[f64; 2]; 2],
    pub temperatures: [[f64; 2]; 2],
    pub masses: [[f64; 2]; 2],
}

/// A field's range: its model name, value, min and max.
type Range = (&'static str, f64, f64, f64);

/// Indices of q and q' in the combined state.
const Q: usize = 2 * N;
const QD: usize = 2 * N + 1;
type Combined = [f64; 2 * N + 2];

impl Actuator {
    /// Name (as the future `actuator` parameter).
    pub fn name(&self) -> &'static str {
        match self {
            Actuator::Fixed => "fixed",
            Actuator::Cylinder(_) => "cylinder",
            Actuator::Muscle(_) => "muscle",
            Actuator::MusclePair(_) => "muscle_pair",
        }
    }

    /// How its joint moves (`None`: fixed chambers, no joint).
    pub fn motion(&self) -> Option<Motion> {
        match self {
            Actuator::Fixed => None,
            Actuator::Cylinder(_) | Actuator::Muscle(_) => Some(Motion::Linear),
            Actuator::MusclePair(_) => Some(Motion::Revolute),
        }
    }

    /// Valves driving it and the `chambers` each must have (None: any).
    pub fn valves(&self) -> (usize, Option<i64>) {
        match self {
            Actuator::Fixed => (1, None),
            Actuator::Cylinder(_) => (1, Some(2)),
            Actuator::Muscle(_) => (1, Some(1)),
            Actuator::MusclePair(_) => (2, Some(1)),
        }
    }

    /// The first of the actuator's ranges that `pred` picks: (model field name, value, min,
    /// max), every field's in turn. Some bounds follow other fields (a cylinder's rod below
    /// its bore). No allocation: a load set while running is checked here.
    fn find_range(&self, pred: impl FnMut(&&Range) -> bool) -> Option<Range> {
        let (cylinder, muscle, load, pair);
        let (first, second): (&[Range], &[Range]) = match self {
            Actuator::Fixed => (&[], &[]),
            Actuator::Cylinder(c) => {
                cylinder = c.ranges();
                (&cylinder, &[])
            }
            Actuator::Muscle(m) => {
                muscle = m.muscle.ranges();
                load = [
                    ("mass", m.mass, 1e-4, 1e4),
                    ("load_force", m.load_force, -1e6, 1e6),
                    ("load_stiffness", m.load_stiffness, 0.0, 1e6),
                    ("damping", m.damping, 0.0, 1e6),
                    ("stop_stiffness", m.stop_stiffness, 1e3, 1e10),
                    ("stop_damping", m.stop_damping, 0.0, 100.0),
                ];
                (&muscle, &load)
            }
            Actuator::MusclePair(j) => {
                muscle = j.muscle.ranges();
                pair = j.ranges();
                (&muscle, &pair)
            }
        };
        first.iter().chain(second).find(pred).copied()
    }

    /// The allowed range `[min, max]` of the model field `model` (as
    /// [`ActuatorError::OutOfRange`] names it), the one [`Actuated::new`] checks.
    pub fn range(&self, model: &str) -> Option<(f64, f64)> {
        self.find_range(|r| r.0 == model)
            .map(|(_, _, min, max)| (min, max))
    }

    fn check_ranges(&self) -> Result<(), ActuatorError> {
        let outside =
            |&&(_, value, min, max): &&Range| !(value.is_finite() && (min..=max).contains(&value));
        match self.find_range(outside) {
            Some((name, value, min, max)) => Err(ActuatorError::OutOfRange {
                name,
                value,
                min,
                max,
            }),
            None => Ok(()),
        }
    }

    /// The joint's range between its end stops, `(lo, hi)` (m or rad; `None`: fixed chambers).
    pub fn limits(&self) -> Option<(f64, f64)> {
        self.stop().map(|s| (s.lo, s.hi))
    }

    /// Whether it has a position servo (`control` = `position`): a cylinder or a muscle pair.
    pub fn has_servo(&self) -> bool {
        matches!(self, Actuator::Cylinder(_) | Actuator::MusclePair(_))
    }

    /// The end stops.
    fn stop(&self) -> Option<Stop> {
        match self {
            Actuator::Fixed => None,
            Actuator::Cylinder(c) => Some(c.stop()),
            Actuator::Muscle(m) => Some(m.stop()),
            Actuator::MusclePair(j) => Some(j.stop()),
        }
    }

    /// Moving mass or inertia.
    fn mass(&self) -> f64 {
        match self {
            Actuator::Fixed => 1.0,
            Actuator::Cylinder(c) => c.mass,
            Actuator::Muscle(m) => m.mass,
            Actuator::MusclePair(j) => j.inertia,
        }
    }

    /// Chamber geometry [valve][A, B] at (q, q'); chambers the actuator does not use keep
    /// their entry of `fixed`.
    fn geometry(&self, q: f64, qd: f64, fixed: &[[Geometry; 2]; 2]) -> [[Geometry; 2]; 2] {
        let mut g = *fixed;
        match self {
            Actuator::Fixed => {}
            Actuator::Cylinder(c) => g[0] = c.geometry(q, qd),
            Actuator::Muscle(m) => {
                let l = m.muscle.length;
                g[0][0] = m.muscle.geometry(q / l, qd / l);
            }
            Actuator::MusclePair(j) => [g[0][0], g[1][0]] = j.geometry(q, qd),
        }
        g
    }

    /// Smallest volume of each used chamber [valve][A, B] (`fixed` where unused).
    fn min_volumes(&self, fixed: &[[Geometry; 2]; 2]) -> [[f64; 2]; 2] {
        let mut v = fixed.map(|g| g.map(|g| g.volume));
        match self {
            Actuator::Fixed => {}
            Actuator::Cylinder(c) => v[0] = c.min_volumes(),
            Actuator::Muscle(m) => v[0][0] = m.muscle.volume(0.0),
            Actuator::MusclePair(j) => {
                let lim = j.stop().hi * j.pulley_radius / j.muscle.length;
                let least = j.muscle.volume(j.pre_contraction - lim);
                (v[0][0], v[1][0]) = (least, least);
            }
        }
        v
    }

    /// q'' and the effort at (q, q') with chamber pressures [valve][A, B].
    fn dynamics(&self, q: f64, qd: f64, p: &[[f64; 2]; 2]) -> (f64, f64) {
        match self {
            Actuator::Fixed => (0.0, 0.0),
            Actuator::Cylinder(c) => (
                c.acceleration(q, qd, p[0][0], p[0][1]),
                c.pressure_force(p[0][0], p[0][1]),
            ),
            Actuator::Muscle(m) => (
                m.acceleration(q, qd, p[0][0]),
                m.muscle.force(p[0][0], q / m.muscle.length),
            ),
            Actuator::MusclePair(j) => (
                j.acceleration(q, qd, p[0][0], p[1][0]),
                j.torque(q, p[0][0], p[1][0]),
            ),
        }
    }

    /// The mechanism's fastest modes (name, rate 1/s, RK4 bound on h rate).
    fn fastest_modes(&self) -> [(&'static str, f64, f64); 2] {
        let stop = |s: Option<Stop>| {
            (
                "end stop (stop_stiffness vs. mass)",
                s.map_or(0.0, |s| s.rate(self.mass())),
                2.8,
            )
        };
        match self {
            Actuator::Cylinder(c) => c.fastest_modes(),
            _ => [stop(self.stop()), ("", 0.0, 1.0)],
        }
    }
}

/// One or two valves and their actuator, advanced together.
#[derive(Debug, Clone)]
pub struct Actuated {
    valves: Vec<Valve>,
    actuator: Actuator,
    fixed: [[Geometry; 2]; 2],
    q: f64,
    qd: f64,
}

impl Actuated {
    /// The valves (one per [`Actuator::valves`]) and their actuator at rest: chambers at
    /// exhaust pressure, the mechanism at q = 0 (cylinder retracted, muscle at its nominal
    /// length, joint centred). Rejects invalid or unstable combinations with the cause.
    pub fn new(params: &[ValveParams], actuator: Actuator) -> Result<Self, ActuatorError> {
        actuator.check_ranges()?;
        let (needed, chambers) = actuator.valves();
        if params.len() != needed
            || chambers.is_some_and(|c| params.iter().any(|p| p.chambers != c))
        {
            return Err(ActuatorError::Valves {
                actuator: actuator.name(),
                needed,
                chambers: chambers.unwrap_or(0),
                got: format!(
                    "{} with chambers {:?}",
                    params.len(),
                    params.iter().map(|p| p.chambers).collect::<Vec<_>>()
                ),
            });
        }
        for (index, p) in params.iter().enumerate().skip(1) {
            for (name, value, first) in [
                ("rate_hz", p.rate_hz, params[0].rate_hz),
                ("substeps", p.substeps as f64, params[0].substeps as f64),
            ] {
                if value != first {
                    return Err(ActuatorError::Mismatch {
                        index,
                        name,
                        value,
                        first,
                    });
                }
            }
        }
        let valves = params
            .iter()
            .map(|p| Valve::new(p.clone()))
            .collect::<Result<Vec<_>, _>>()?;
        let mut fixed = [valves[0].model().fixed_geometry(); 2];
        if let Some(v) = valves.get(1) {
            fixed[1] = v.model().fixed_geometry();
        }
        let least = actuator.min_volumes(&fixed);
        for (i, p) in params.iter().enumerate() {
            check_stability_at(p, least[i])?;
        }
        let h = params[0].step_size();
        for (what, rate, limit) in actuator.fastest_modes() {
            if h * rate > limit {
                return Err(ConfigError::Unstable(format!(
                    "{what}: fastest mode {rate:.4e} 1/s needs a step <= {:.3e} s, have {h:.3e} s; \
                     use substeps >= {}",
                    limit / rate,
                    (rate / limit / params[0].rate_hz).ceil()
                ))
                .into());
            }
        }
        let mut a = Actuated {
            valves,
            actuator,
            fixed,
            q: 0.0,
            qd: 0.0,
        };
        a.reset();
        Ok(a)
    }

    pub fn actuator(&self) -> &Actuator {
        &self.actuator
    }

    /// A new setpoint for valve `valve` (0 or 1), V; takes effect at the next step. `None`: no
    /// such valve.
    pub fn command(&mut self, valve: usize, setpoint_v: f64) -> Option<CommandOutcome> {
        self.valves.get_mut(valve).map(|v| v.command(setpoint_v))
    }

    /// Sets the external load (cylinder and muscle: N against extension / contraction; muscle
    /// pair: N m against positive theta), effective from the next step.
    pub fn set_load(&mut self, load: f64) -> Result<(), ActuatorError> {
        let mut next = self.actuator;
        match &mut next {
            Actuator::Fixed => {}
            Actuator::Cylinder(c) => c.load_force = load,
            Actuator::Muscle(m) => m.load_force = load,
            Actuator::MusclePair(j) => j.load_torque = load,
        }
        next.check_ranges()?;
        self.actuator = next;
        Ok(())
    }

    /// New valve parameters and actuator (the same kind), effective from the next step,
    /// checked as [`Actuated::new`] checks them (nothing changes if rejected). The mechanism
    /// keeps its state; each chamber its pressure and temperature, its gas mass follows the
    /// new volume.
    pub fn update(
        &mut self,
        params: &[ValveParams],
        actuator: Actuator,
    ) -> Result<(), ActuatorError> {
        let fresh = Actuated::new(params, actuator)?;
        if actuator.name() != self.actuator.name() {
            return Err(ActuatorError::Kind {
                had: self.actuator.name(),
                got: actuator.name(),
            });
        }
        let old = self.actuator.geometry(self.q, self.qd, &self.fixed);
        let new = actuator.geometry(self.q, self.qd, &fresh.fixed);
        for (i, (v, p)) in self.valves.iter_mut().zip(params).enumerate() {
            v.update_params_at(p.clone(), &old[i], &new[i]);
        }
        (self.actuator, self.fixed) = (actuator, fresh.fixed);
        Ok(())
    }

    /// Back to rest (see [`Actuated::new`]).
    pub fn reset(&mut self) {
        (self.q, self.qd) = (0.0, 0.0);
        let geo = self.actuator.geometry(0.0, 0.0, &self.fixed);
        for (i, v) in self.valves.iter_mut().enumerate() {
            v.reset();
            *v.state_mut() = v.model().initial_state(&geo[i]);
        }
    }

    /// Advances one output tick and returns the state at its end.
    pub fn step(&mut self) -> ActuatedOutput {
        if self.actuator == Actuator::Fixed {
            self.valves[0].step();
            return self.output();
        }
        let (h, substeps) = self.valves[0].model().step_size();
        let mut z = self.pack();
        for _ in 0..substeps {
            self.advance(&mut z, h);
        }
        for (i, v) in self.valves.iter_mut().enumerate() {
            let mut y = [0.0; N];
            y.copy_from_slice(&z[i * N..(i + 1) * N]);
            v.model().end_tick(&mut y, v.applied());
            *v.state_mut() = y;
            v.count_tick();
        }
        (self.q, self.qd) = (z[Q], z[QD]);
        self.output()
    }

    fn pack(&self) -> Combined {
        let mut z = [0.0; 2 * N + 2];
        for (i, v) in self.valves.iter().enumerate() {
            z[i * N..(i + 1) * N].copy_from_slice(v.state());
        }
        (z[Q], z[QD]) = (self.q, self.qd);
        z
    }

    fn pressures(z: &Combined) -> [[f64; 2]; 2] {
        [0, 1].map(|i| CHAMBER_STATE.map(|(_, p)| z[i * N + p]))
    }

    /// dz/dt.
    fn rates(&self, z: &Combined) -> Combined {
        let geo = self.actuator.geometry(z[Q], z[QD], &self.fixed);
        let mut d = [0.0; 2 * N + 2];
        for (i, v) in self.valves.iter().enumerate() {
            let mut y = [0.0; N];
            y.copy_from_slice(&z[i * N..(i + 1) * N]);
            let dy = v.model().rates(&y, v.applied(), &geo[i]);
            d[i * N..(i + 1) * N].copy_from_slice(&dy);
        }
        d[Q] = z[QD];
        d[QD] = self.actuator.dynamics(z[Q], z[QD], &Self::pressures(z)).0;
        d
    }

    /// One RK4 step of size h with event location at the end stops, then the spools' stops.
    fn advance(&self, z: &mut Combined, h: f64) {
        let start = *z;
        rk4_step(z, h, |z| self.rates(z));
        if let Some(stop) = self.actuator.stop() {
            let (g0, g1) = (stop.gap(start[Q]), stop.gap(z[Q]));
            if (g0 > 0.0) != (g1 > 0.0) {
                let s = (g0 / (g0 - g1)).clamp(0.0, 1.0);
                *z = start;
                rk4_step(z, s * h, |z| self.rates(z));
                rk4_step(z, (1.0 - s) * h, |z| self.rates(z));
            }
        }
        let geo = self.actuator.geometry(z[Q], z[QD], &self.fixed);
        for (i, v) in self.valves.iter().enumerate() {
            let mut y = [0.0; N];
            y.copy_from_slice(&z[i * N..(i + 1) * N]);
            v.model()
                .settle(&mut y, start[i * N + SPOOL_VELOCITY], v.applied(), &geo[i]);
            z[i * N..(i + 1) * N].copy_from_slice(&y);
        }
    }

    /// Chamber A's volume of valve `i` now, m^3.
    pub fn volume_a(&self, i: usize) -> f64 {
        self.actuator.geometry(self.q, self.qd, &self.fixed)[i][0].volume
    }

    /// The mechanism's state `(q, q')` (position and velocity: m and m/s, or rad and rad/s).
    pub fn mechanism(&self) -> (f64, f64) {
        (self.q, self.qd)
    }

    /// Valve `i` (in the actuator's order).
    pub fn valve(&self, i: usize) -> &Valve {
        &self.valves[i]
    }

    /// Puts back a state taken at a tick boundary: each valve's ([`Valve::restore`]) and the
    /// mechanism's `(q, q')` ([`Actuated::mechanism`]).
    pub fn restore(&mut self, valves: &[ValveState], (q, qd): (f64, f64)) {
        for (v, s) in self.valves.iter_mut().zip(valves) {
            v.restore(s);
        }
        (self.q, self.qd) = (q, qd);
    }

    /// The output at the current state.
    pub fn output(&self) -> ActuatedOutput {
        let geo = self.actuator.geometry(self.q, self.qd, &self.fixed);
        let mut o = ActuatedOutput::default();
        for (i, v) in self.valves.iter().enumerate() {
            o.valves[i] = v.output_at(&geo[i]);
            o.temperatures[i] = v.model().temperatures(v.state(), &geo[i]);
            o.masses[i] = CHAMBER_STATE.map(|(m, _)| v.state()[m]);
            o.volumes[i] = geo[i].map(|g| g.volume);
        }
        if self.actuator != Actuator::Fixed {
            let p = Self::pressures(&self.pack());
            o.joint = Some(JointState {
                position: self.q,
                velocity: self.qd,
                effort: self.actuator.dynamics(self.q, self.qd, &p).1,
            });
        }
        o
    }
}
