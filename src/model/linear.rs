//! The small-signal view: the full valve model linearised at an operating point, its poles and
//! its frequency response.
//!
//! Units: SI (m, m/s, N, kg, Pa, V, s); frequencies in Hz where the name says so.
//!
//! ```text
//! dy/dt = f(y, u)                        the valve's state derivative (`valve::Model::rates`)
//! A = df/dy,  B = df/du                  at the operating point (y0, u0)
//! out = C dy + D du                      out = [spool position x, net mass flow into A]
//! G(jw) = C (jw I - A)^-1 B + D          per output, setpoint u -> out
//! ```
//!
//! # Operating point
//! A setpoint u0 and the chamber pressures (A, B; ambient temperature). The chambers are held
//! there while the spool settles: the RK4 of the valve runs [`SETTLE_S`] with the chamber rows
//! frozen, then Newton steps polish the non-chamber states to the equilibrium (residual below
//! [`SETTLE_TOLERANCE`] of each state's scale per step). The chambers themselves are only at
//! rest if no net flow enters them; otherwise the linearisation is about a point that drifts
//! at the chamber's filling rate, valid for times short against it (a large chamber, or the
//! choked flow of the default point, where dG/dp = 0).
//!
//! # Jacobians
//! Central differences, `df/dy_j ~ (f(y + d e_j) - f(y - d e_j)) / (2 d)` with
//! `d = RELATIVE_STEP max(|y_j|, s_j)`, s_j the state's typical magnitude
//! (`valve::Model::state_scale`) and [`RELATIVE_STEP`] = 6e-6 ~ eps^(1/3), which balances the
//! O(d^2) truncation against the O(eps / d) rounding; for B the step is `RELATIVE_STEP 10 V`.
//! The output rows: `C = [e_x; A row of m_A]`, `D = [0; B entry of m_A]` (the net mass flow
//! into A is dm_A/dt).
//!
//! The linearisation is generic over the model's state: it uses only `valve::State`, `N`,
//! `Model::rates` and the indices of the spool position, velocity, solenoid force and chamber
//! states, so a new state variable enters A, the poles and G(jw) by itself (it should add its
//! scale to `Model::state_scale`).
//!
//! # Inert states and the poles
//! A state the model does not integrate at this parameter set (the solenoid force when
//! T_em = 0, chamber B with one chamber) has a zero row, column and B entry: it is reported as
//! inert and the smallest-magnitude eigenvalue is dropped for each. The poles are the
//! eigenvalues of A (nalgebra's real Schur form). Modes, by the diagonal block of A they belong
//! to (the pole nearest that block's eigenvalues):
//! * spool: the (x, x') block; `omega_n = sqrt(lambda_1 lambda_2)`,
//!   `zeta = -(lambda_1 + lambda_2) / (2 omega_n)` (a pair or two real poles);
//! * solenoid: the pole nearest `A[F, F] = -1 / T_em`, time constant `-1 / lambda`;
//! * chamber i: the pole nearest `A[p_i, p_i]` (the pressure's own rate), time constant
//!   `-1 / lambda` (long while the supply flow is choked: then only the exhaust edge's leakage
//!   depends on the chamber pressure). An isothermal chamber also has an exact zero pole: its
//!   `(m, p)` state is redundant (p = m R T / V), and the zero is listed with the poles.
//!
//! # Table 1 from the poles ([`table1_from_poles`])
//! With the simple flow model and choked supply flow (chamber A at the exhaust pressure) the
//! gas-dynamic stiffness and damping of the open edge are exactly eq. (12)/(13)'s maximal
//! values, so the spool mode is that of eq. (14): `T_m = 1 / omega_n`, `xi = 2 zeta` (the
//! paper's xi convention, [`super::spool`]), with and without gas-dynamic forces.
//!
//! # Assumptions, departures
//! Dry friction is switched off for the linearisation (its stick zone has no small-signal
//! model; the linear model is the sliding spool with viscous friction). End stops are not
//! linearised: an operating point whose spool rests on a stop is refused. Everything here is
//! pure and deterministic; evaluating G(jw) allocates nothing (nalgebra static matrices).

pub use nalgebra::Complex;
use nalgebra::{SMatrix, SVector};

use super::chamber::Geometry;
use super::params::{ConfigError, FlowModel, FrictionModel, ValveParams};
use super::solenoid::VOLTAGE_RANGE;
use super::valve::{
    rk4_step, Model, State, Valve, CHAMBER_STATE, N, SOLENOID_FORCE, SPOOL_POSITION, SPOOL_VELOCITY,
};

/// The state matrix A.
pub type StateMatrix = SMatrix<f64, N, N>;
/// A state-sized column (B, the settled state).
pub type StateVector = SVector<f64, N>;
/// Number of outputs: spool position, net mass flow into A.
pub const OUTPUTS: usize = 2;
/// Output index of the spool position, m.
pub const OUT_POSITION: usize = 0;
/// Output index of the net mass flow into chamber A, kg/s.
pub const OUT_MASS_FLOW: usize = 1;
/// Relative step of the central differences (about the cube root of the machine epsilon).
pub const RELATIVE_STEP: f64 = 6.0e-6;
/// Simulated time the spool settles with the chambers held, s.
pub const SETTLE_S: f64 = 0.5;
/// Largest residual of the settled spool states, relative to the state's scale per step.
pub const SETTLE_TOLERANCE: f64 = 1.0e-9;
/// Setpoint of the Table 1 cross-check, V (mid-way to full opening).
pub const TABLE1_SETPOINT: f64 = 7.5;

/// Where the model is linearised.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OperatingPoint {
    pub setpoint_v: f64,
    /// Chamber A pressure, Pa absolute.
    pub pressure_a_pa: f64,
    /// Chamber B pressure, Pa absolute (ignored with one chamber).
    pub pressure_b_pa: f64,
}

/// Why a linearisation is refused.
#[derive(Debug, thiserror::Error)]
pub enum LinearError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("operating point `{field}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        field: &'static str,
        value: f64,
        allowed: String,
    },
    #[error(
        "at setpoint {setpoint_v} V the spool does not settle (residual {residual:.3e} of its \
         scale per step, allowed {SETTLE_TOLERANCE:e}): no equilibrium to linearise about"
    )]
    NotSettled { setpoint_v: f64, residual: f64 },
    #[error(
        "at setpoint {setpoint_v} V the spool rests on its end stop (x = {x:.6e} m): the stop \
         has no small-signal model; use a setpoint nearer 5 V"
    )]
    EndStop { setpoint_v: f64, x: f64 },
}

/// The linearised model at one operating point.
#[derive(Debug, Clone, PartialEq)]
pub struct Linear {
    pub point: OperatingPoint,
    /// The settled state y0.
    pub state: StateVector,
    pub a: StateMatrix,
    pub b: StateVector,
    pub c: SMatrix<f64, OUTPUTS, N>,
    pub d: SVector<f64, OUTPUTS>,
    /// States the model does not integrate here (zero row, column and input).
    pub inert: [bool; N],
}

/// The poles of A without the inert states' zeros, in the order nalgebra returns them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poles {
    values: [Complex<f64>; N],
    len: usize,
}

impl Poles {
    pub fn as_slice(&self) -> &[Complex<f64>] {
        &self.values[..self.len]
    }
}

/// The spool's mode: its two poles, natural frequency and damping ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpoolMode {
    pub poles: [Complex<f64>; 2],
    pub natural_frequency_hz: f64,
    /// zeta of `s^2 + 2 zeta omega_n s + omega_n^2` (the paper's xi is 2 zeta).
    pub damping_ratio: f64,
}

/// The named modes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Modes {
    pub spool: SpoolMode,
    /// The solenoid lag's pole (None if T_em = 0).
    pub solenoid: Option<Complex<f64>>,
    /// Chamber A's and B's pressure pole (None for an inert chamber).
    pub chambers: [Option<Complex<f64>>; 2],
}

/// Linearises the valve `p` at `point` (dry friction off, see the module docs).
pub fn linearise(p: &ValveParams, point: OperatingPoint) -> Result<Linear, LinearError> {
    check_point(p, &point)?;
    let mut q = p.clone();
    q.friction_model = FrictionModel::None;
    let valve = Valve::new(q)?;
    let m = *valve.model();
    let geo = m.fixed_geometry();
    let u = point.setpoint_v;
    let y = settle(&m, &point, &geo)?;
    let (a, b) = jacobians(&|y, u| m.rates(y, u, &geo), &y, u, &m.state_scale(&geo));
    let mass_a = CHAMBER_STATE[0].0;
    let mut c = SMatrix::<f64, OUTPUTS, N>::zeros();
    c[(OUT_POSITION, SPOOL_POSITION)] = 1.0;
    c.set_row(OUT_MASS_FLOW, &a.row(mass_a));
    let d = SVector::<f64, OUTPUTS>::new(0.0, b[mass_a]);
    let inert = std::array::from_fn(|i| {
        b[i] == 0.0 && a.row(i).iter().all(|&v| v == 0.0) && a.column(i).iter().all(|&v| v == 0.0)
    });
    Ok(Linear {
        point,
        state: StateVector::from(y),
        a,
        b,
        c,
        d,
        inert,
    })
}

fn check_point(p: &ValveParams, point: &OperatingPoint) -> Result<(), LinearError> {
    let (lo, hi) = VOLTAGE_RANGE;
    let range = |field, value: f64, lo: f64, hi: f64, unit| {
        if value.is_finite() && (lo..=hi).contains(&value) {
            Ok(())
        } else {
            Err(LinearError::OutOfRange {
                field,
                value,
                allowed: format!("[{lo}, {hi}] {unit}"),
            })
        }
    };
    range("setpoint", point.setpoint_v, lo, hi, "V")?;
    let (pe, ps) = (p.exhaust_pressure, p.supply_pressure);
    range(
        "pressure_a",
        point.pressure_a_pa,
        pe,
        ps,
        "Pa (exhaust..supply)",
    )?;
    range(
        "pressure_b",
        point.pressure_b_pa,
        pe,
        ps,
        "Pa (exhaust..supply)",
    )
}

/// The state with the chambers at the operating point and the spool settled there.
fn settle(m: &Model, point: &OperatingPoint, geo: &[Geometry; 2]) -> Result<State, LinearError> {
    let u = point.setpoint_v;
    let held = |y: &State, u: f64| {
        let mut d = m.rates(y, u, geo);
        for (mi, pi) in CHAMBER_STATE {
            (d[mi], d[pi]) = (0.0, 0.0);
        }
        d
    };
    let mut y = m.state_at([point.pressure_a_pa, point.pressure_b_pa], geo);
    let (h, _) = m.step_size();
    for _ in 0..(SETTLE_S / h).ceil() as usize {
        let v_before = y[SPOOL_VELOCITY];
        rk4_step(&mut y, h, |y| held(y, u));
        m.settle(&mut y, v_before, u, geo);
        m.end_tick(&mut y, u);
    }
    let scale = m.state_scale(geo);
    let end_stop = |y: &State| {
        let x = y[SPOOL_POSITION];
        (x.abs() >= m.x_max()).then_some(LinearError::EndStop { setpoint_v: u, x })
    };
    if let Some(e) = end_stop(&y) {
        return Err(e);
    }
    for _ in 0..3 {
        let (mut j, _) = jacobians(&held, &y, u, &scale);
        let r = StateVector::from(held(&y, u));
        for i in 0..N {
            if j.row(i).iter().all(|&v| v == 0.0) {
                j[(i, i)] = 1.0;
            }
        }
        if let Some(dy) = j.lu().solve(&r) {
            for i in 0..N {
                y[i] -= dy[i];
            }
        }
    }
    let r = held(&y, u);
    let residual = (0..N)
        .map(|i| (r[i] * h / scale[i]).abs())
        .fold(0.0, f64::max);
    if let Some(e) = end_stop(&y) {
        return Err(e);
    }
    if residual.is_nan() || residual > SETTLE_TOLERANCE {
        return Err(LinearError::NotSettled {
            setpoint_v: u,
            residual,
        });
    }
    Ok(y)
}

/// A = df/dy and B = df/du at (y, u) by central differences (module docs).
fn jacobians(
    f: &dyn Fn(&State, f64) -> State,
    y: &State,
    u: f64,
    scale: &State,
) -> (StateMatrix, StateVector) {
    let mut a = StateMatrix::zeros();
    for j in 0..N {
        let d = RELATIVE_STEP * y[j].abs().max(scale[j]);
        let (mut hi, mut lo) = (*y, *y);
        hi[j] += d;
        lo[j] -= d;
        let (fh, fl) = (f(&hi, u), f(&lo, u));
        for i in 0..N {
            a[(i, j)] = (fh[i] - fl[i]) / (hi[j] - lo[j]);
        }
    }
    let du = RELATIVE_STEP * (VOLTAGE_RANGE.1 - VOLTAGE_RANGE.0);
    let (fh, fl) = (f(y, u + du), f(y, u - du));
    let b = StateVector::from_fn(|i, _| (fh[i] - fl[i]) / ((u + du) - (u - du)));
    (a, b)
}

impl Linear {
    /// The poles (eigenvalues of A), 1/s, without one zero per inert state.
    pub fn poles(&self) -> Poles {
        let eig = self.a.complex_eigenvalues();
        let mut keep = [true; N];
        for _ in self.inert.iter().filter(|&&i| i) {
            let smallest = (0..N)
                .filter(|&k| keep[k])
                .min_by(|&i, &j| eig[i].norm().total_cmp(&eig[j].norm()));
            if let Some(k) = smallest {
                keep[k] = false;
            }
        }
        let mut values = [Complex::new(0.0, 0.0); N];
        let mut len = 0;
        for k in (0..N).filter(|&k| keep[k]) {
            values[len] = eig[k];
            len += 1;
        }
        Poles { values, len }
    }

    /// The spool, solenoid and chamber modes (module docs).
    pub fn modes(&self) -> Modes {
        let poles = self.poles();
        let all = poles.as_slice();
        let nearest = |target: Complex<f64>, except: Option<usize>| -> usize {
            (0..all.len())
                .filter(|&k| Some(k) != except)
                .min_by(|&i, &j| {
                    (all[i] - target)
                        .norm()
                        .total_cmp(&(all[j] - target).norm())
                })
                .expect("the spool's two states are never inert")
        };
        let (x, v) = (SPOOL_POSITION, SPOOL_VELOCITY);
        let block = SMatrix::<f64, 2, 2>::new(
            self.a[(x, x)],
            self.a[(x, v)],
            self.a[(v, x)],
            self.a[(v, v)],
        );
        let target = block.complex_eigenvalues();
        let first = nearest(target[0], None);
        let second = nearest(target[1], Some(first));
        let (l1, l2) = (all[first], all[second]);
        let omega = (l1 * l2).norm().sqrt();
        let own = |i: usize| -> Option<Complex<f64>> {
            (!self.inert[i]).then(|| all[nearest(Complex::new(self.a[(i, i)], 0.0), None)])
        };
        Modes {
            spool: SpoolMode {
                poles: [l1, l2],
                natural_frequency_hz: omega / (2.0 * std::f64::consts::PI),
                damping_ratio: -(l1 + l2).re / (2.0 * omega),
            },
            solenoid: own(SOLENOID_FORCE),
            chambers: CHAMBER_STATE.map(|(_, p)| own(p)),
        }
    }

    /// G(jw) of both outputs at `freq_hz` (> 0); None if jw is a pole.
    pub fn frequency_response(&self, freq_hz: f64) -> Option<SVector<Complex<f64>, OUTPUTS>> {
        let jw = Complex::new(0.0, 2.0 * std::f64::consts::PI * freq_hz);
        let m = SMatrix::<Complex<f64>, N, N>::from_fn(|i, j| {
            let diag = if i == j { jw } else { Complex::new(0.0, 0.0) };
            diag - self.a[(i, j)]
        });
        let b = self.b.map(|v| Complex::new(v, 0.0));
        let z = m.lu().solve(&b)?;
        let c = self.c.map(|v| Complex::new(v, 0.0));
        Some(c * z + self.d.map(|v| Complex::new(v, 0.0)))
    }
}

/// Reference frequency of the small-signal -3 dB point, Hz (the 2 Hz of
/// [`super::analysis::limit_frequency_hz`]).
pub const REFERENCE_HZ: f64 = 2.0;

impl Linear {
    /// Small-signal -3 dB frequency of `output`: where |G(jw)| first falls below
    /// 1/sqrt(2) of |G| at [`REFERENCE_HZ`] (scanned in 2 % steps up to 10 kHz, then bisected
    /// to 1e-6), Hz; None if it does not fall that far.
    pub fn minus_3db_hz(&self, output: usize) -> Option<f64> {
        let gain = |f: f64| self.frequency_response(f).map(|g| g[output].norm());
        let target = gain(REFERENCE_HZ)? * std::f64::consts::FRAC_1_SQRT_2;
        let (mut lo, mut hi) = (REFERENCE_HZ, REFERENCE_HZ);
        while gain(hi)? >= target {
            lo = hi;
            hi *= 1.02;
            if hi > 1.0e4 {
                return None;
            }
        }
        while hi - lo > 1e-6 * hi {
            let mid = 0.5 * (lo + hi);
            if gain(mid)? >= target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
    }
}

/// Table 1's figures from the spool mode (module docs): T_m = 1 / omega_n and xi = 2 zeta.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Table1FromPoles {
    pub t_m_s: f64,
    pub xi: f64,
    pub t_m_gd_s: f64,
    pub xi_gd: f64,
}

/// [`Table1FromPoles`] of `p` with the simple flow model, at [`TABLE1_SETPOINT`] with chamber
/// A at the exhaust pressure (choked supply flow), with and without gas-dynamic forces.
pub fn table1_from_poles(p: &ValveParams) -> Result<Table1FromPoles, LinearError> {
    let mut q = p.clone();
    q.flow_model = FlowModel::Simple;
    let point = OperatingPoint {
        setpoint_v: TABLE1_SETPOINT,
        pressure_a_pa: q.exhaust_pressure,
        pressure_b_pa: q.exhaust_pressure,
    };
    let figures = |q: &ValveParams| -> Result<(f64, f64), LinearError> {
        let s = linearise(q, point)?.modes().spool;
        let omega = 2.0 * std::f64::consts::PI * s.natural_frequency_hz;
        Ok((1.0 / omega, 2.0 * s.damping_ratio))
    };
    let (t_m_gd_s, xi_gd) = figures(&q)?;
    q.gas_dynamic_forces = false;
    let (t_m_s, xi) = figures(&q)?;
    Ok(Table1FromPoles {
        t_m_s,
        xi,
        t_m_gd_s,
        xi_gd,
    })
}
