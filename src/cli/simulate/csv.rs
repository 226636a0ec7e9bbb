//! The CSV output of `simulate` (`--out`): [`CsvSink`] writes one row per tick, floats in
//! shortest round-trip form through a per-column cache of their texts; [`open_csv`] opens the
//! file or standard output, its errors naming it ([`Named`]) and a closed pipe ending it
//! quietly ([`UntilClosed`]).

use std::fmt;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::PathBuf;

use super::ticks::{ProfileCommand, Setpoints, TickSink};
use super::Error;
use crate::model::{JointState, Motion, Output};

/// CSV column names with units, in the order [`CsvSink`] writes them. Names follow
/// `msg/ValveState.msg`; counts, codes and the normalized opening are dimensionless.
pub const CSV_HEADER: [&str; 23] = [
    "tick",
    "time_s",
    "command_voltage_v",
    "applied_voltage_v",
    "control_force_n",
    "spool_position_m",
    "spool_velocity_m_per_s",
    "normalized_opening",
    "mass_flow_supply_to_a_kg_per_s",
    "mass_flow_a_to_exhaust_kg_per_s",
    "mass_flow_supply_to_b_kg_per_s",
    "mass_flow_b_to_exhaust_kg_per_s",
    "mass_flow_kg_per_s",
    "volume_flow_m3_per_s",
    "standard_volume_flow_m3_per_s",
    "pressure_a_pa",
    "pressure_b_pa",
    "supply_pressure_pa",
    "exhaust_pressure_pa",
    "flow_regime",
    "gas_dynamic_force_n",
    "clamped_commands",
    "rejected_commands",
];

/// The columns an actuated run appends, by the unit of its joints' states (see
/// `sensor_msgs/JointState` in docs/actuators.md): a linear joint's (a cylinder's piston, a
/// muscle's contraction) in m, m/s and N, a revolute one's (a muscle pair) in rad, rad/s and
/// N m; and the target of a joint in `position` control, in the position's unit. A run has
/// the groups of the joints it has, in this order; a group is its position, its target (when
/// a joint of the group is in `position` control), velocity and effort. A row fills its
/// joint's group and leaves the others empty.
pub const CSV_JOINT_COLUMNS: [(Motion, [&str; 3], &str); 2] = [
    (
        Motion::Linear,
        [
            "joint_position_m",
            "joint_velocity_m_per_s",
            "joint_effort_n",
        ],
        "joint_target_m",
    ),
    (
        Motion::Revolute,
        [
            "joint_position_rad",
            "joint_velocity_rad_per_s",
            "joint_effort_n_m",
        ],
        "joint_target_rad",
    ),
];

/// The column of a valve's pressure setpoint in force (Pa absolute), after the
/// [`CSV_HEADER`] columns: written when a valve of the run holds one (`pressure` control, or
/// `position` control of a muscle pair), empty on the rows of the other valves.
pub const CSV_PRESSURE_SETPOINT: &str = "pressure_setpoint_pa";

/// The joint columns of `motion`: position, velocity, effort; and its target.
fn group(motion: Motion) -> ([&'static str; 3], &'static str) {
    let (_, names, target) = CSV_JOINT_COLUMNS
        .iter()
        .find(|(m, _, _)| *m == motion)
        .expect("every motion has its columns");
    (*names, target)
}

/// The joint columns of `motion`: position, velocity, effort.
pub fn joint_columns(motion: Motion) -> [&'static str; 3] {
    group(motion).0
}

/// The target column of `motion`.
pub fn target_column(motion: Motion) -> &'static str {
    group(motion).1
}

/// What a valve's rows carry besides its output: its joint's state (how the joint moves), its
/// pressure setpoint, its joint's target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RowColumns {
    pub motion: Option<Motion>,
    pub pressure_setpoint: bool,
    pub target: bool,
}

/// Float columns of a CSV row (without the joint's).
const VALVE_FLOAT_COLUMNS: usize = 18;
/// Float columns of a CSV row with the joint's, then the pressure setpoint and the target.
const FLOAT_COLUMNS: usize = VALVE_FLOAT_COLUMNS + 5;
/// The pressure setpoint's float column.
const PRESSURE_SETPOINT: usize = VALVE_FLOAT_COLUMNS + 3;
/// The target's float column.
const TARGET: usize = VALVE_FLOAT_COLUMNS + 4;

/// The shortest round-trip text of the last value formatted in each float column: a value with
/// the same bits as the column's last one, or as the column before it in the same row, reuses
/// that text instead of formatting it again (the text is a function of the bits, so the bytes
/// are the same; the supply and exhaust pressures, an idle port's flow and the applied voltage,
/// equal to the command, repeat).
struct FloatColumns {
    floats: ryu::Buffer,
    bits: [u64; FLOAT_COLUMNS],
    len: [u8; FLOAT_COLUMNS],
    text: [[u8; 24]; FLOAT_COLUMNS],
}

impl FloatColumns {
    fn new() -> Self {
        let mut c = FloatColumns {
            floats: ryu::Buffer::new(),
            bits: [0; FLOAT_COLUMNS],
            len: [0; FLOAT_COLUMNS],
            text: [[0; 24]; FLOAT_COLUMNS],
        };
        for col in 0..FLOAT_COLUMNS {
            c.store(col, 0.0);
        }
        c
    }

    /// Formats `v` into column `col`'s text.
    fn store(&mut self, col: usize, v: f64) {
        let t = self.floats.format(v).as_bytes();
        self.text[col][..t.len()].copy_from_slice(t);
        self.len[col] = t.len() as u8;
        self.bits[col] = v.to_bits();
    }

    /// The text of `v` in column `col`.
    fn text(&mut self, col: usize, v: f64) -> &[u8] {
        let bits = v.to_bits();
        if bits != self.bits[col] {
            if col > 0 && bits == self.bits[col - 1] {
                (self.bits[col], self.len[col]) = (bits, self.len[col - 1]);
                self.text[col] = self.text[col - 1];
            } else {
                self.store(col, v);
            }
        }
        &self.text[col][..self.len[col] as usize]
    }
}

/// Writes one CSV row per tick: every [`Output`] field, floats in shortest round-trip form
/// (so the CSV holds the exact `f64` values), with no allocation per row.
pub struct CsvSink<W: Write> {
    w: W,
    floats: FloatColumns,
    ints: itoa::Buffer,
    /// A terminal's valve names (empty: no `valve` column) and the valve of the next row.
    names: Vec<String>,
    next: usize,
    /// What each valve's rows carry, in row order.
    rows: Vec<RowColumns>,
    /// Whether the run has the [`CSV_PRESSURE_SETPOINT`] column.
    pressure_column: bool,
    /// The joint column groups of the run ([`CSV_JOINT_COLUMNS`] with a joint), each with
    /// whether it has its target column.
    groups: Vec<(Motion, bool)>,
    /// The state for the next row (`None`: its valve drives no joint).
    joint: Option<JointState>,
    /// The setpoints for the next row.
    setpoints: Setpoints,
}

impl<W: Write> CsvSink<W> {
    /// Wraps `w` (give it a buffered writer) and writes the header line.
    pub fn new(w: W) -> io::Result<Self> {
        Self::with_valve_column(w, Vec::new(), vec![RowColumns::default()])
    }

    /// As [`Self::new`], with a leading `valve` column for a valve terminal (`names` not
    /// empty): the ticks come valve by valve, in the order of `names` (ROS name tokens: no
    /// quoting needed). `rows`: what each valve's rows carry, one per valve; with any pressure
    /// setpoint the rows have [`CSV_PRESSURE_SETPOINT`], with any joint they end with the
    /// [`CSV_JOINT_COLUMNS`] of the run's joints.
    pub fn with_valve_column(
        mut w: W,
        names: Vec<String>,
        rows: Vec<RowColumns>,
    ) -> io::Result<Self> {
        if !names.is_empty() {
            w.write_all(b"valve,")?;
        }
        w.write_all(CSV_HEADER.join(",").as_bytes())?;
        let pressure_column = rows.iter().any(|r| r.pressure_setpoint);
        if pressure_column {
            w.write_all(b",")?;
            w.write_all(CSV_PRESSURE_SETPOINT.as_bytes())?;
        }
        let groups: Vec<(Motion, bool)> = (CSV_JOINT_COLUMNS.iter())
            .map(|(m, _, _)| *m)
            .filter(|m| rows.iter().any(|r| r.motion == Some(*m)))
            .map(|m| (m, rows.iter().any(|r| r.motion == Some(m) && r.target)))
            .collect();
        for &(m, target) in &groups {
            let ([position, velocity, effort], target_name) = group(m);
            let names = [position]
                .into_iter()
                .chain(target.then_some(target_name))
                .chain([velocity, effort]);
            for name in names {
                w.write_all(b",")?;
                w.write_all(name.as_bytes())?;
            }
        }
        w.write_all(b"\n")?;
        Ok(CsvSink {
            w,
            floats: FloatColumns::new(),
            ints: itoa::Buffer::new(),
            names,
            next: 0,
            rows,
            pressure_column,
            groups,
            joint: None,
            setpoints: Setpoints::default(),
        })
    }

    /// Writes `,` and `v`'s text in float column `col`, or only `,` for `None`.
    fn optional(&mut self, col: usize, v: Option<f64>) -> io::Result<()> {
        self.w.write_all(b",")?;
        match v {
            Some(v) => self.w.write_all(self.floats.text(col, v)),
            None => Ok(()),
        }
    }

    /// Writes float column `col` (of [`FLOAT_COLUMNS`]) and a comma.
    fn f(&mut self, col: usize, v: f64) -> io::Result<()> {
        self.w.write_all(self.floats.text(col, v))?;
        self.w.write_all(b",")
    }

    fn u(&mut self, v: u64) -> io::Result<()> {
        self.w.write_all(self.ints.format(v).as_bytes())
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.w
    }
}

impl<W: Write> TickSink for CsvSink<W> {
    fn tick(&mut self, _command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        // Exhaustive destructuring: a new Output field fails to compile here until it has a
        // column (and a CSV_HEADER entry, checked by the column-count test).
        let Output {
            tick,
            time_s,
            command_voltage,
            applied_voltage,
            control_force,
            spool_position,
            spool_velocity,
            opening,
            edge_mass_flow,
            mass_flow,
            volume_flow,
            standard_volume_flow,
            pressure_a,
            pressure_b,
            supply_pressure,
            exhaust_pressure,
            flow_regime,
            gas_dynamic_force,
            clamped_commands,
            rejected_commands,
        } = *out;
        let row = self.next;
        if let Some(name) = self.names.get(row) {
            self.w.write_all(name.as_bytes())?;
            self.w.write_all(b",")?;
        }
        self.next = (row + 1) % self.rows.len().max(1);
        self.u(tick)?;
        self.w.write_all(b",")?;
        for (col, v) in [
            time_s,
            command_voltage,
            applied_voltage,
            control_force,
            spool_position,
            spool_velocity,
            opening,
        ]
        .into_iter()
        .chain(edge_mass_flow)
        .chain([
            mass_flow,
            volume_flow,
            standard_volume_flow,
            pressure_a,
            pressure_b,
            supply_pressure,
            exhaust_pressure,
        ])
        .enumerate()
        {
            self.f(col, v)?;
        }
        self.u(flow_regime as u64)?;
        self.w.write_all(b",")?;
        self.f(VALVE_FLOAT_COLUMNS - 1, gas_dynamic_force)?;
        self.u(clamped_commands)?;
        self.w.write_all(b",")?;
        self.u(rejected_commands)?;
        let columns = self.rows.get(row).copied().unwrap_or_default();
        if self.pressure_column {
            let p = self
                .setpoints
                .pressure
                .filter(|_| columns.pressure_setpoint);
            self.optional(PRESSURE_SETPOINT, p)?;
        }
        for g in 0..self.groups.len() {
            let (motion, target_column) = self.groups[g];
            match self.joint {
                Some(j) if columns.motion == Some(motion) => {
                    self.optional(VALVE_FLOAT_COLUMNS, Some(j.position))?;
                    if target_column {
                        let target = self.setpoints.target.filter(|_| columns.target);
                        self.optional(TARGET, target)?;
                    }
                    self.optional(VALVE_FLOAT_COLUMNS + 1, Some(j.velocity))?;
                    self.optional(VALVE_FLOAT_COLUMNS + 2, Some(j.effort))?;
                }
                _ => {
                    self.w.write_all(b",,,")?;
                    if target_column {
                        self.w.write_all(b",")?;
                    }
                }
            }
        }
        self.w.write_all(b"\n")
    }

    fn finish(&mut self) -> io::Result<()> {
        self.w.flush()
    }

    fn joint(&mut self, state: Option<&JointState>) {
        self.joint = state.copied();
    }

    fn setpoints(&mut self, setpoints: Setpoints) {
        self.setpoints = setpoints;
    }
}

/// A sink whose I/O errors name what failed (e.g. `--out `run.csv``).
pub struct Named<S> {
    pub name: String,
    pub sink: S,
}

/// `e`, prefixed with what failed.
fn named(name: &str, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{name}: {e}"))
}

impl<S: TickSink> TickSink for Named<S> {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        self.sink
            .tick(command, out)
            .map_err(|e| named(&self.name, e))
    }
    fn finish(&mut self) -> io::Result<()> {
        self.sink.finish().map_err(|e| named(&self.name, e))
    }
    fn joint(&mut self, state: Option<&JointState>) {
        self.sink.joint(state);
    }
    fn setpoints(&mut self, setpoints: Setpoints) {
        self.sink.setpoints(setpoints);
    }
}

/// A sink that a closed pipe ends quietly: once its reader is gone (`--out - | head`), the
/// reader has what it wanted, so the rest of the run (and its recording) goes on without it and
/// the exit code stays 0. Other errors pass through.
pub struct UntilClosed<S> {
    sink: S,
    closed: bool,
}

impl<S: TickSink> UntilClosed<S> {
    pub fn new(sink: S) -> Self {
        UntilClosed {
            sink,
            closed: false,
        }
    }

    fn unless_closed(&mut self, r: io::Result<()>) -> io::Result<()> {
        match r {
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
                self.closed = true;
                Ok(())
            }
            r => r,
        }
    }
}

impl<S: TickSink> TickSink for UntilClosed<S> {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        if self.closed {
            return Ok(());
        }
        let r = self.sink.tick(command, out);
        self.unless_closed(r)
    }
    fn finish(&mut self) -> io::Result<()> {
        if self.closed {
            return Ok(());
        }
        let r = self.sink.finish();
        self.unless_closed(r)
    }
    fn joint(&mut self, state: Option<&JointState>) {
        self.sink.joint(state);
    }
    fn setpoints(&mut self, setpoints: Setpoints) {
        self.sink.setpoints(setpoints);
    }
}

/// The CSV writer of `--out`.
pub type CsvFile = CsvSink<BufWriter<Box<dyn Write>>>;

/// The CSV output of `--out` (`header` writes its header line), and its name for messages.
pub fn open_csv(
    out: &PathBuf,
    header: impl FnOnce(BufWriter<Box<dyn Write>>) -> io::Result<CsvFile>,
) -> Result<(UntilClosed<Named<CsvFile>>, String), Error> {
    let target = if out.as_os_str() == "-" {
        OutPath::Stdout
    } else {
        OutPath::File(out)
    };
    let writer: Box<dyn Write> = match target {
        OutPath::Stdout => Box::new(io::stdout().lock()),
        OutPath::File(path) => Box::new(File::create(path).map_err(|source| Error::Create {
            path: path.clone(),
            source,
        })?),
    };
    let name = format!("--out `{target}`");
    let csv = header(BufWriter::with_capacity(1 << 16, writer))
        .map_err(|e| Error::Write(named(&name, e)))?;
    Ok((
        UntilClosed::new(Named { name, sink: csv }),
        target.to_string(),
    ))
}

/// Where the CSV goes.
enum OutPath<'a> {
    Stdout,
    File(&'a PathBuf),
}

impl fmt::Display for OutPath<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutPath::Stdout => f.write_str("standard output"),
            OutPath::File(p) => write!(f, "{}", p.display()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reused_float_text_is_the_text_of_formatting_each_value() {
        // Rows that repeat a column's value, repeat the previous column's value, and change
        // between values that compare equal with different bits (0 and -0) or are NaN: every
        // text must be what ryu gives for the value itself.
        let values = [
            0.0,
            -0.0,
            -0.0,
            0.0,
            1.5,
            1.5,
            f64::NAN,
            f64::NAN,
            0.1 + 0.2,
            0.3,
            f64::INFINITY,
            -7.25e-9,
        ];
        let mut columns = FloatColumns::new();
        let mut fresh = ryu::Buffer::new();
        let n = values.len();
        for row in 0..2 * n {
            for col in 0..FLOAT_COLUMNS {
                // columns 0-1, 4-5, ... hold the same value (the previous column's); the row
                // after holds the next value of the list (which repeats some)
                let v = if col % 4 < 2 {
                    values[(row + col / 2) % n]
                } else {
                    values[(row + col) % n]
                };
                let text = columns.text(col, v).to_vec();
                assert_eq!(
                    text,
                    fresh.format(v).as_bytes(),
                    "row {row} col {col}: {v:e}"
                );
            }
        }
    }
}
