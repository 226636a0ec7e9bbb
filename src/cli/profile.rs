//! Setpoint input profiles for `simulate` and `plot`: a function of time `v(t)` in the unit of
//! the input it drives: volts for a valve in `voltage` control (the default, and what the
//! table below shows), Pa absolute for a valve in `pressure` control (its chamber A pressure
//! setpoint), m or rad for a joint in `position` control (its target position).
//!
//! Syntax of `--input` (keys in any order; keys in brackets are optional, defaults shown for
//! volts; [`Profile::parse_in`] gives the defaults of another unit, its input's rest value):
//!
//! | profile | syntax | voltage at time `t` |
//! |---|---|---|
//! | step  | `step:to=V[,from=5][,at=0]` | `from` before `at`, `to` from `at` on |
//! | ramp  | `ramp:to=V,end=T[,from=5][,start=0]` | `from` until `start`, linear to `to` at `end`, then `to` |
//! | sine  | `sine:amplitude=A,freq=F[,offset=5][,phase=0]` | `offset + A sin(2 pi F t + phase)` (phase in rad) |
//! | chirp | `chirp:amplitude=A,f0=F0,f1=F1,end=T[,offset=5]` | linear sweep `offset + A sin(2 pi (F0 t + (F1-F0) t^2 / (2T)))` for `t < T`, `offset` after |
//! | table | `csv:PATH` or any `PATH` ending in `.csv` | zero-order hold of `(t, voltage)` rows, 5 V (the rest value) before the first row |
//!
//! Times in seconds, voltages in volts, frequencies in hertz. 5 V is the valve's closed centre.
//!
//! The CSV table is read as a list of command events: at time `t` the setpoint becomes `voltage`
//! and stays there until the next row (zero-order hold, like a stream of ROS `command_voltage`
//! messages; interpolating would invent commands nobody sent, and replaying a recorded command
//! stream must give the same setpoints). Before the first row the valve holds its initial 5 V.
//! Rows are `t,voltage`; blank lines and lines starting with `#` are skipped, and a first line
//! that is not numeric is taken as a header. Times must be finite, non-negative and strictly
//! increasing; voltages finite. Voltages outside 0-10 V are allowed on purpose: the model clamps
//! and counts them, which is behaviour worth simulating.

use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

use crate::model::CENTRE_VOLTAGE;

/// A validated setpoint profile.
#[derive(Debug, Clone, PartialEq)]
pub enum Profile {
    Step {
        from: f64,
        to: f64,
        at: f64,
    },
    Ramp {
        from: f64,
        to: f64,
        start: f64,
        end: f64,
    },
    Sine {
        offset: f64,
        amplitude: f64,
        freq: f64,
        phase: f64,
    },
    Chirp {
        offset: f64,
        amplitude: f64,
        f0: f64,
        f1: f64,
        end: f64,
    },
    /// Command events `(t, voltage)`, strictly increasing in `t`, held until the next one.
    Table(Vec<(f64, f64)>),
}

/// Why a profile was rejected; always names the field (or CSV line and column) and the value.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ProfileError {
    #[error(
        "unknown profile `{0}`: expected step:..., ramp:..., sine:..., chirp:..., csv:PATH or a PATH ending in .csv"
    )]
    UnknownKind(String),
    #[error("{kind} profile: missing required key `{key}` (syntax: {syntax})")]
    Missing {
        kind: &'static str,
        key: &'static str,
        syntax: &'static str,
    },
    #[error("{kind} profile: unknown key `{key}` (syntax: {syntax})")]
    UnknownKey {
        kind: &'static str,
        key: String,
        syntax: &'static str,
    },
    #[error("{kind} profile: `{item}` is not of the form key=value (syntax: {syntax})")]
    Syntax {
        kind: &'static str,
        item: String,
        syntax: &'static str,
    },
    #[error("{kind} profile: key `{key}` given twice")]
    Duplicate { kind: &'static str, key: String },
    #[error("{kind} profile: `{key}` = `{value}` is invalid: allowed {allowed}")]
    Value {
        kind: &'static str,
        key: &'static str,
        value: String,
        allowed: &'static str,
    },
    #[error("input file `{path}`: {message}")]
    Io { path: PathBuf, message: String },
    #[error("input file `{path}` line {line}, column `{column}`: `{value}` is invalid: allowed {allowed}")]
    Csv {
        path: PathBuf,
        line: usize,
        column: &'static str,
        value: String,
        allowed: String,
    },
    #[error("input file `{path}` line {line}: expected 2 columns `t,voltage`, found {found}")]
    Columns {
        path: PathBuf,
        line: usize,
        found: usize,
    },
    #[error("input file `{path}`: no (t, voltage) rows")]
    Empty { path: PathBuf },
}

struct Kind {
    name: &'static str,
    syntax: &'static str,
    keys: &'static [&'static str],
}

const STEP: Kind = Kind {
    name: "step",
    syntax: "step:to=V[,from=5][,at=0]",
    keys: &["to", "from", "at"],
};
const RAMP: Kind = Kind {
    name: "ramp",
    syntax: "ramp:to=V,end=T[,from=5][,start=0]",
    keys: &["to", "end", "from", "start"],
};
const SINE: Kind = Kind {
    name: "sine",
    syntax: "sine:amplitude=A,freq=F[,offset=5][,phase=0]",
    keys: &["amplitude", "freq", "offset", "phase"],
};
const CHIRP: Kind = Kind {
    name: "chirp",
    syntax: "chirp:amplitude=A,f0=F0,f1=F1,end=T[,offset=5]",
    keys: &["amplitude", "f0", "f1", "end", "offset"],
};

const FINITE: &str = "a finite number";
const TIME: &str = "a finite time >= 0 s";
const FREQ: &str = "a finite frequency > 0 Hz";

/// The `key=value` list of an analytic profile, checked against the kind's keys.
struct Keys {
    kind: &'static Kind,
    values: Vec<(&'static str, f64)>,
}

impl Keys {
    fn parse(kind: &'static Kind, body: &str) -> Result<Self, ProfileError> {
        let mut values: Vec<(&'static str, f64)> = Vec::new();
        for item in body.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (key, value) = item.split_once('=').ok_or_else(|| ProfileError::Syntax {
                kind: kind.name,
                item: item.to_string(),
                syntax: kind.syntax,
            })?;
            let key = key.trim();
            let known =
                *kind
                    .keys
                    .iter()
                    .find(|k| **k == key)
                    .ok_or_else(|| ProfileError::UnknownKey {
                        kind: kind.name,
                        key: key.to_string(),
                        syntax: kind.syntax,
                    })?;
            if values.iter().any(|(k, _)| *k == known) {
                return Err(ProfileError::Duplicate {
                    kind: kind.name,
                    key: key.to_string(),
                });
            }
            let value = value.trim();
            let number = value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| ProfileError::Value {
                    kind: kind.name,
                    key: known,
                    value: value.to_string(),
                    allowed: FINITE,
                })?;
            values.push((known, number));
        }
        Ok(Keys { kind, values })
    }

    fn optional(&self, key: &'static str) -> Option<f64> {
        self.values.iter().find(|(k, _)| *k == key).map(|(_, v)| *v)
    }

    fn required(&self, key: &'static str) -> Result<f64, ProfileError> {
        self.optional(key).ok_or(ProfileError::Missing {
            kind: self.kind.name,
            key,
            syntax: self.kind.syntax,
        })
    }

    /// A required or defaulted value that must satisfy `ok`.
    fn checked(
        &self,
        key: &'static str,
        default: Option<f64>,
        ok: fn(f64) -> bool,
        allowed: &'static str,
    ) -> Result<f64, ProfileError> {
        let v = match default {
            Some(d) => self.optional(key).unwrap_or(d),
            None => self.required(key)?,
        };
        if ok(v) {
            Ok(v)
        } else {
            Err(ProfileError::Value {
                kind: self.kind.name,
                key,
                value: v.to_string(),
                allowed,
            })
        }
    }

    fn time(&self, key: &'static str, default: Option<f64>) -> Result<f64, ProfileError> {
        self.checked(key, default, |t| t >= 0.0, TIME)
    }

    fn freq(&self, key: &'static str) -> Result<f64, ProfileError> {
        self.checked(key, None, |f| f > 0.0, FREQ)
    }
}

impl std::str::FromStr for Profile {
    type Err = ProfileError;

    /// A profile in volts: `from` and `offset` default to the closed centre, 5 V.
    fn from_str(spec: &str) -> Result<Self, ProfileError> {
        Profile::parse_in(spec, CENTRE_VOLTAGE)
    }
}

impl Profile {
    /// Parses `spec` for an input that rests at `rest` (5 V for a voltage, the exhaust pressure
    /// for a pressure setpoint, 0 for a joint's target): `rest` is the default of `from` and
    /// `offset`, and what a table holds before its first row.
    pub fn parse_in(spec: &str, rest: f64) -> Result<Self, ProfileError> {
        let spec = spec.trim();
        let path = (spec.strip_prefix("csv:"))
            .or_else(|| spec.to_ascii_lowercase().ends_with(".csv").then_some(spec));
        if let Some(path) = path {
            let Profile::Table(mut rows) = Profile::from_csv_file(Path::new(path))? else {
                unreachable!("a file is a table");
            };
            if rows[0].0 > 0.0 {
                rows.insert(0, (0.0, rest));
            }
            return Ok(Profile::Table(rows));
        }
        let (name, body) = spec.split_once(':').unwrap_or((spec, ""));
        match name {
            "step" => {
                let k = Keys::parse(&STEP, body)?;
                Ok(Profile::Step {
                    to: k.required("to")?,
                    from: k.optional("from").unwrap_or(rest),
                    at: k.time("at", Some(0.0))?,
                })
            }
            "ramp" => {
                let k = Keys::parse(&RAMP, body)?;
                let start = k.time("start", Some(0.0))?;
                let end = k.time("end", None)?;
                if end <= start {
                    return Err(ProfileError::Value {
                        kind: RAMP.name,
                        key: "end",
                        value: end.to_string(),
                        allowed: "a time after `start`",
                    });
                }
                Ok(Profile::Ramp {
                    to: k.required("to")?,
                    from: k.optional("from").unwrap_or(rest),
                    start,
                    end,
                })
            }
            "sine" => {
                let k = Keys::parse(&SINE, body)?;
                Ok(Profile::Sine {
                    amplitude: k.required("amplitude")?,
                    freq: k.freq("freq")?,
                    offset: k.optional("offset").unwrap_or(rest),
                    phase: k.optional("phase").unwrap_or(0.0),
                })
            }
            "chirp" => {
                let k = Keys::parse(&CHIRP, body)?;
                Ok(Profile::Chirp {
                    amplitude: k.required("amplitude")?,
                    f0: k.freq("f0")?,
                    f1: k.freq("f1")?,
                    end: k.checked("end", None, |t| t > 0.0, "a finite time > 0 s")?,
                    offset: k.optional("offset").unwrap_or(rest),
                })
            }
            _ => Err(ProfileError::UnknownKind(spec.to_string())),
        }
    }

    /// The least and greatest value the profile takes.
    pub fn range(&self) -> (f64, f64) {
        let span = |a: f64, b: f64| (a.min(b), a.max(b));
        match *self {
            Profile::Step { from, to, .. } | Profile::Ramp { from, to, .. } => span(from, to),
            Profile::Sine {
                offset, amplitude, ..
            }
            | Profile::Chirp {
                offset, amplitude, ..
            } => span(offset - amplitude, offset + amplitude),
            Profile::Table(ref rows) => {
                let first = if rows.first().is_some_and(|r| r.0 > 0.0) {
                    CENTRE_VOLTAGE
                } else {
                    rows[0].1
                };
                (rows.iter()).fold((first, first), |(lo, hi), r| (lo.min(r.1), hi.max(r.1)))
            }
        }
    }

    /// Reads a `(t, voltage)` CSV file; see the module docs for the format.
    pub fn from_csv_file(path: &Path) -> Result<Self, ProfileError> {
        let text = std::fs::read_to_string(path).map_err(|e| ProfileError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Profile::from_csv(path, &text)
    }

    /// Parses CSV text; `path` only names the source in errors.
    pub fn from_csv(path: &Path, text: &str) -> Result<Self, ProfileError> {
        let mut rows: Vec<(f64, f64)> = Vec::new();
        let mut seen_line = false;
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let first_line = !seen_line;
            seen_line = true;
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if first_line && fields.iter().any(|f| f.parse::<f64>().is_err()) {
                continue; // header
            }
            let lineno = i + 1;
            if fields.len() != 2 {
                return Err(ProfileError::Columns {
                    path: path.to_path_buf(),
                    line: lineno,
                    found: fields.len(),
                });
            }
            let bad = |column: &'static str, value: &str, allowed: String| ProfileError::Csv {
                path: path.to_path_buf(),
                line: lineno,
                column,
                value: value.to_string(),
                allowed,
            };
            let t = fields[0]
                .parse::<f64>()
                .ok()
                .filter(|t| t.is_finite() && *t >= 0.0)
                .ok_or_else(|| bad("t", fields[0], TIME.to_string()))?;
            if let Some(&(prev, _)) = rows.last() {
                if t <= prev {
                    return Err(bad(
                        "t",
                        fields[0],
                        format!("a time after the previous row's {prev} s (strictly increasing)"),
                    ));
                }
            }
            let v = fields[1]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad("voltage", fields[1], FINITE.to_string()))?;
            rows.push((t, v));
        }
        if rows.is_empty() {
            return Err(ProfileError::Empty {
                path: path.to_path_buf(),
            });
        }
        Ok(Profile::Table(rows))
    }

    /// The setpoint at time `t` (s), in the profile's unit (V for a voltage).
    pub fn voltage_at(&self, t: f64) -> f64 {
        match *self {
            Profile::Step { from, to, at } => {
                if t >= at {
                    to
                } else {
                    from
                }
            }
            Profile::Ramp {
                from,
                to,
                start,
                end,
            } => {
                if t <= start {
                    from
                } else if t >= end {
                    to
                } else {
                    from + (to - from) * (t - start) / (end - start)
                }
            }
            Profile::Sine {
                offset,
                amplitude,
                freq,
                phase,
            } => offset + amplitude * (TAU * freq * t + phase).sin(),
            Profile::Chirp {
                offset,
                amplitude,
                f0,
                f1,
                end,
            } => {
                if t < end {
                    offset + amplitude * (TAU * (f0 * t + (f1 - f0) * t * t / (2.0 * end))).sin()
                } else {
                    offset
                }
            }
            Profile::Table(ref rows) => match rows.partition_point(|&(rt, _)| rt <= t) {
                0 => CENTRE_VOLTAGE,
                n => rows[n - 1].1,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Profile {
        s.parse().unwrap()
    }

    fn err(s: &str) -> String {
        s.parse::<Profile>().unwrap_err().to_string()
    }

    #[test]
    fn step_switches_at_its_time() {
        let s = p("step:from=5,to=7.5,at=0.01");
        assert_eq!(s.voltage_at(0.0), 5.0);
        assert_eq!(s.voltage_at(0.009_999), 5.0);
        assert_eq!(s.voltage_at(0.01), 7.5);
        assert_eq!(s.voltage_at(10.0), 7.5);
        // defaults: from the closed centre, at t = 0
        let d = p("step:to=2.5");
        assert_eq!(d.voltage_at(0.0), 2.5);
        assert_eq!(p("step: at=1 , to=0").voltage_at(0.5), CENTRE_VOLTAGE);
    }

    #[test]
    fn ramp_is_linear_between_start_and_end() {
        let r = p("ramp:from=0,to=10,start=1,end=3");
        assert_eq!(r.voltage_at(0.5), 0.0);
        assert_eq!(r.voltage_at(1.0), 0.0);
        assert!((r.voltage_at(2.0) - 5.0).abs() < 1e-12);
        assert!((r.voltage_at(2.5) - 7.5).abs() < 1e-12);
        assert_eq!(r.voltage_at(3.0), 10.0);
        assert_eq!(r.voltage_at(99.0), 10.0);
    }

    #[test]
    fn sine_has_offset_amplitude_and_period() {
        let s = p("sine:amplitude=2,freq=10");
        assert!((s.voltage_at(0.0) - 5.0).abs() < 1e-12);
        assert!((s.voltage_at(0.025) - 7.0).abs() < 1e-12); // quarter period
        assert!((s.voltage_at(0.075) - 3.0).abs() < 1e-12);
        let c = p("sine:amplitude=1,freq=1,offset=6,phase=1.5707963267948966");
        assert!((c.voltage_at(0.0) - 7.0).abs() < 1e-12);
    }

    #[test]
    fn chirp_sweeps_linearly_then_rests_at_offset() {
        let c = p("chirp:amplitude=1,f0=1,f1=3,end=2");
        // phase = 2 pi (t + t^2/2): at t = 0.5 it is 2 pi * 0.625
        let expect = 5.0 + (TAU * 0.625).sin();
        assert!((c.voltage_at(0.5) - expect).abs() < 1e-12);
        // instantaneous frequency f0 + (f1-f0) t / end reaches f1 at the end: phase 2 pi * 4
        assert!((c.voltage_at(2.0 - 1e-9) - 5.0).abs() < 1e-6);
        assert_eq!(c.voltage_at(2.0), 5.0);
        assert_eq!(c.voltage_at(5.0), 5.0);
    }

    #[test]
    fn table_holds_each_row_until_the_next() {
        let t = Profile::from_csv(
            Path::new("x.csv"),
            "# comment\nt_s,voltage_v\n0.1,6\n\n0.2, 8.5\n0.5,-3\n",
        )
        .unwrap();
        assert_eq!(t.voltage_at(0.0), CENTRE_VOLTAGE);
        assert_eq!(t.voltage_at(0.099), CENTRE_VOLTAGE);
        assert_eq!(t.voltage_at(0.1), 6.0);
        assert_eq!(t.voltage_at(0.15), 6.0);
        assert_eq!(t.voltage_at(0.2), 8.5);
        assert_eq!(t.voltage_at(0.49), 8.5);
        assert_eq!(t.voltage_at(7.0), -3.0);
    }

    #[test]
    fn another_unit_rests_at_its_own_value_and_a_profile_knows_its_range() {
        let exhaust = 1.01325e5;
        let s = Profile::parse_in("step:to=5e5,at=0.1", exhaust).unwrap();
        assert_eq!((s.voltage_at(0.0), s.voltage_at(0.1)), (exhaust, 5e5));
        assert_eq!(s.range(), (exhaust, 5e5));
        let sine = Profile::parse_in("sine:amplitude=0.2,freq=1", 0.0).unwrap();
        assert_eq!(sine.range(), (-0.2, 0.2));
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("targets.csv");
        std::fs::write(&file, "t,position\n0.1,0.5\n0.2,-0.25\n").unwrap();
        let t = Profile::parse_in(file.to_str().unwrap(), 0.0).unwrap();
        assert_eq!((t.voltage_at(0.05), t.voltage_at(0.15)), (0.0, 0.5));
        assert_eq!(t.range(), (-0.25, 0.5));
        // in volts a table rests at the closed centre, and its range holds it
        let v = Profile::from_csv(Path::new("v.csv"), "0.1,7\n").unwrap();
        assert_eq!(v.range(), (CENTRE_VOLTAGE, 7.0));
        assert_eq!(p("ramp:to=2,end=1").range(), (2.0, CENTRE_VOLTAGE));
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let e = |text: &str| {
            Profile::from_csv(Path::new("in.csv"), text)
                .unwrap_err()
                .to_string()
        };
        let m = e("t,v\n0,5\n0.2,6\n0.1,7\n");
        assert!(
            m.contains("line 4") && m.contains("`t`") && m.contains("0.1"),
            "{m}"
        );
        assert!(m.contains("strictly increasing"), "{m}");
        let m = e("0,5\n0.1,NaN\n");
        assert!(
            m.contains("line 2") && m.contains("`voltage`") && m.contains("NaN"),
            "{m}"
        );
        let m = e("0,5\n0.1,inf\n");
        assert!(m.contains("line 2") && m.contains("`voltage`"), "{m}");
        let m = e("0,5\n-1,5\n");
        assert!(m.contains("line 2") && m.contains(">= 0"), "{m}");
        let m = e("0,5\n0.1,5,3\n");
        assert!(m.contains("line 2") && m.contains("found 3"), "{m}");
        let m = e("0,5\n0.1\n");
        assert!(m.contains("found 1"), "{m}");
        let m = e("# only a comment\nt,v\n");
        assert!(m.contains("no (t, voltage) rows"), "{m}");
        // the header is only accepted as the first non-comment line
        let m = e("0,5\nt,v\n");
        assert!(m.contains("line 2") && m.contains("`t`"), "{m}");
    }

    #[test]
    fn missing_file_is_named() {
        let m = err("csv:/nonexistent/profile.csv");
        assert!(m.contains("/nonexistent/profile.csv"), "{m}");
    }

    #[test]
    fn bad_specs_name_the_key_value_and_range() {
        let m = err("stp:to=1");
        assert!(m.contains("unknown profile `stp:to=1`"), "{m}");
        let m = err("step:from=5");
        assert!(m.contains("missing required key `to`"), "{m}");
        let m = err("step:to=nan");
        assert!(m.contains("`to` = `nan`") && m.contains("finite"), "{m}");
        let m = err("step:to=5,at=-1");
        assert!(m.contains("`at` = `-1`") && m.contains(">= 0"), "{m}");
        let m = err("step:to=5,when=1");
        assert!(m.contains("unknown key `when`"), "{m}");
        let m = err("step:to=5,to=6");
        assert!(m.contains("`to` given twice"), "{m}");
        let m = err("step:to");
        assert!(m.contains("`to` is not of the form key=value"), "{m}");
        let m = err("sine:amplitude=1,freq=0");
        assert!(m.contains("`freq` = `0`") && m.contains("> 0 Hz"), "{m}");
        let m = err("ramp:to=1,start=2,end=1");
        assert!(
            m.contains("`end` = `1`") && m.contains("after `start`"),
            "{m}"
        );
        let m = err("chirp:amplitude=1,f0=1,f1=2,end=0");
        assert!(m.contains("`end` = `0`"), "{m}");
    }
}
