//! PLACEHOLDER valve: second-order spool, one simple throttle edge per side, isothermal chamber.
//! Replaced by the real model (issue 2); kept only so the shells have something to drive.

use super::params::{ConfigError, ValveParams};

/// Flow regime of the edge that currently feeds or vents chamber A.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum FlowRegime {
    #[default]
    Closed = 0,
    Laminar = 1,
    Subsonic = 2,
    Choked = 3,
}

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
    pub command_voltage: f64,
    pub applied_voltage: f64,
    pub control_force: f64,
    pub spool_position: f64,
    pub spool_velocity: f64,
    pub opening: f64,
    /// kg/s through supply->A, A->exhaust, supply->B, B->exhaust.
    pub edge_mass_flow: [f64; 4],
    /// kg/s net into chamber A.
    pub mass_flow: f64,
    pub volume_flow: f64,
    pub standard_volume_flow: f64,
    pub pressure_a: f64,
    pub pressure_b: f64,
    pub supply_pressure: f64,
    pub exhaust_pressure: f64,
    pub flow_regime: FlowRegime,
    pub gas_dynamic_force: f64,
    pub clamped_commands: u64,
    pub rejected_commands: u64,
}

const R_AIR: f64 = 287.05;
const T_AIR: f64 = 293.15;

#[derive(Debug, Clone)]
pub struct Valve {
    params: ValveParams,
    x: f64,
    v: f64,
    mass_a: f64,
    setpoint: f64,
    last: Output,
}

impl Valve {
    pub fn new(params: ValveParams) -> Result<Self, ConfigError> {
        params.validate()?;
        let mut v = Valve {
            params,
            x: 0.0,
            v: 0.0,
            mass_a: 0.0,
            setpoint: 5.0,
            last: Output::default(),
        };
        v.reset();
        Ok(v)
    }

    pub fn params(&self) -> &ValveParams {
        &self.params
    }

    pub fn update_params(&mut self, params: ValveParams) -> Result<(), ConfigError> {
        params.validate()?;
        self.params = params;
        Ok(())
    }

    pub fn reset(&mut self) {
        self.x = 0.0;
        self.v = 0.0;
        self.setpoint = 5.0;
        self.mass_a = self.params.exhaust_pressure * self.params.volume_a / (R_AIR * T_AIR);
        self.last = Output {
            command_voltage: 5.0,
            applied_voltage: 5.0,
            ..Output::default()
        };
    }

    /// A setpoint command (V); takes effect at the next [`Valve::step`].
    pub fn command(&mut self, setpoint_v: f64) -> CommandOutcome {
        if !setpoint_v.is_finite() {
            self.last.rejected_commands += 1;
            return CommandOutcome::Rejected;
        }
        self.setpoint = setpoint_v;
        if (0.0..=10.0).contains(&setpoint_v) {
            CommandOutcome::Accepted
        } else {
            self.last.clamped_commands += 1;
            CommandOutcome::Clamped
        }
    }

    pub fn step(&mut self) -> Output {
        let p = &self.params;
        let mut out = self.last;
        out.command_voltage = self.setpoint;
        out.applied_voltage = out.command_voltage.clamp(0.0, 10.0);
        let target = (out.applied_voltage - 5.0) / 5.0 * p.x_max;
        let wn = 2.0 * std::f64::consts::PI * p.natural_frequency_hz;
        let h = 1.0 / p.rate_hz / p.substeps as f64;
        for _ in 0..p.substeps {
            let a = wn * wn * (target - self.x) - 2.0 * p.damping * wn * self.v;
            self.v += a * h;
            self.x = (self.x + self.v * h).clamp(-p.x_max, p.x_max);
            let pa = self.mass_a * R_AIR * T_AIR / p.volume_a;
            let (up, down) = if self.x >= 0.0 {
                (p.supply_pressure, pa)
            } else {
                (pa, p.exhaust_pressure)
            };
            let r = down / up;
            let f = if r > 0.528 {
                2.0 * ((1.0 - r) * r).sqrt()
            } else {
                1.0
            };
            let g = 0.0404 * 0.7 * p.orifice_width * up / T_AIR.sqrt() * self.x.abs() * f;
            let g_in = if self.x >= 0.0 { g } else { -g };
            self.mass_a += g_in * h;
            out.mass_flow = g_in;
            out.edge_mass_flow = if self.x >= 0.0 {
                [g, 0.0, 0.0, 0.0]
            } else {
                [0.0, g, 0.0, 0.0]
            };
        }
        out.tick += 1;
        out.time_s = out.tick as f64 / p.rate_hz;
        out.spool_position = self.x;
        out.spool_velocity = self.v;
        out.opening = self.x / p.x_max;
        out.pressure_a = self.mass_a * R_AIR * T_AIR / p.volume_a;
        out.volume_flow = out.mass_flow * R_AIR * T_AIR / out.pressure_a;
        out.standard_volume_flow = out.mass_flow * R_AIR * 273.15 / 101_325.0;
        out.supply_pressure = p.supply_pressure;
        out.exhaust_pressure = p.exhaust_pressure;
        self.last = out;
        out
    }
}
