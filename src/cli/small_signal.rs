//! The small-signal part of `analyze` and `plot bode`: the operating point flags and the
//! report of the linearised model ([`crate::model::linear`]): poles, the spool mode, the
//! solenoid's and chambers' time constants, the small-signal -3 dB frequency and, for the
//! `paper` preset, Table 1 from the poles.

use std::fmt::{self, Write as _};

use serde::Serialize;

use crate::model::linear::{
    self, linearise, Linear, LinearError, OperatingPoint, Table1FromPoles, OUT_POSITION,
    REFERENCE_HZ, TABLE1_SETPOINT,
};
use crate::model::ValveParams;

/// Where the model is linearised.
#[derive(Debug, Clone, clap::Args)]
pub struct PointArgs {
    /// Setpoint of the small-signal operating point, V.
    #[arg(long, value_name = "V", default_value_t = TABLE1_SETPOINT)]
    pub setpoint: f64,
    /// Chamber pressure(s) of the operating point, Pa absolute (default: the exhaust pressure,
    /// choked supply flow).
    #[arg(long, value_name = "PA")]
    pub chamber_pressure: Option<f64>,
}

impl PointArgs {
    /// The operating point for `p`.
    pub fn point(&self, p: &ValveParams) -> OperatingPoint {
        let pressure = self.chamber_pressure.unwrap_or(p.exhaust_pressure);
        OperatingPoint {
            setpoint_v: self.setpoint,
            pressure_a_pa: pressure,
            pressure_b_pa: pressure,
        }
    }
}

/// A pole, 1/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pole {
    pub re: f64,
    pub im: f64,
}

impl From<linear::Complex<f64>> for Pole {
    fn from(c: linear::Complex<f64>) -> Self {
        Pole { re: c.re, im: c.im }
    }
}

/// The spool mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpoolMode {
    pub natural_frequency_hz: f64,
    pub damping_ratio: f64,
    pub poles: [Pole; 2],
}

/// What `analyze` reports of the linearised model.
#[derive(Debug, Clone, Serialize)]
pub struct SmallSignal {
    pub operating_point: OperatingPoint,
    /// Every pole of A, 1/s (inert states dropped).
    pub poles: Vec<Pole>,
    pub spool: SpoolMode,
    /// T_em from the solenoid's pole, s (null if the solenoid has no lag).
    pub solenoid_time_constant_s: Option<f64>,
    /// -1 / pole of chamber A's and B's pressure, s (null for an absent chamber).
    pub chamber_time_constants_s: [Option<f64>; 2],
    /// -3 dB of setpoint -> spool position relative to 2 Hz, Hz (null if beyond 10 kHz).
    pub position_minus_3db_hz: Option<f64>,
    /// For the `paper` preset: Table 1's figures from the spool mode.
    pub table1_from_poles: Option<Table1FromPoles>,
}

impl SmallSignal {
    /// Linearises `p` at `point` and collects the report.
    pub fn of(p: &ValveParams, point: OperatingPoint) -> Result<Self, LinearError> {
        let l: Linear = linearise(p, point)?;
        let modes = l.modes();
        let time_constant = |pole: Option<linear::Complex<f64>>| pole.map(|c| -1.0 / c.re);
        Ok(SmallSignal {
            operating_point: point,
            poles: l.poles().as_slice().iter().map(|&c| c.into()).collect(),
            spool: SpoolMode {
                natural_frequency_hz: modes.spool.natural_frequency_hz,
                damping_ratio: modes.spool.damping_ratio,
                poles: modes.spool.poles.map(Pole::from),
            },
            solenoid_time_constant_s: time_constant(modes.solenoid),
            chamber_time_constants_s: modes.chambers.map(time_constant),
            position_minus_3db_hz: l.minus_3db_hz(OUT_POSITION),
            table1_from_poles: if p.preset == "paper" {
                Some(linear::table1_from_poles(p)?)
            } else {
                None
            },
        })
    }

    /// The text report; `table1` is the parameter set's Table 1 (T_m, xi, T_m,gd, xi,gd) for
    /// the comparison.
    pub fn print(&self, o: &mut String, table1: [f64; 4]) -> fmt::Result {
        let op = &self.operating_point;
        writeln!(
            o,
            "\nSmall signal at {} V, chambers at {:.0} Pa (dry friction off; poles in 1/s)",
            op.setpoint_v, op.pressure_a_pa
        )?;
        let s = &self.spool;
        writeln!(
            o,
            "  spool mode        f_n {:.3} Hz   zeta {:.4}   poles {:.2} +/- {:.2}i",
            s.natural_frequency_hz,
            s.damping_ratio,
            s.poles[0].re,
            s.poles[0].im.abs()
        )?;
        let t = |v: Option<f64>| v.map_or("-".to_string(), |t| format!("{t:.4e} s"));
        writeln!(
            o,
            "  solenoid          T {}",
            t(self.solenoid_time_constant_s)
        )?;
        for (name, tc) in ["A", "B"].iter().zip(self.chamber_time_constants_s) {
            writeln!(o, "  chamber {name}         T {}", t(tc))?;
        }
        let f3 = self
            .position_minus_3db_hz
            .map_or("-".to_string(), |f| format!("{f:.2} Hz"));
        writeln!(
            o,
            "  -3 dB of setpoint -> x (small signal, re {REFERENCE_HZ} Hz)  {f3}"
        )?;
        write!(o, "  poles")?;
        for p in &self.poles {
            write!(o, "  {:.4e}{:+.4e}i", p.re, p.im)?;
        }
        writeln!(o)?;
        if let Some(c) = &self.table1_from_poles {
            writeln!(
                o,
                "  Table 1 from the poles (simple flow model, {TABLE1_SETPOINT} V, choked; T_m = 1/omega_n, xi = 2 zeta)"
            )?;
            let rows = [
                ("T_m, s", c.t_m_s),
                ("xi", c.xi),
                ("T_m,gd, s", c.t_m_gd_s),
                ("xi,gd", c.xi_gd),
            ];
            for ((name, v), table) in rows.iter().zip(table1) {
                writeln!(o, "    {name:<10} {v:.6e}   Table 1 {table:.6e}")?;
            }
        }
        Ok(())
    }
}
