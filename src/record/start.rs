//! The start record of a split run's file (`record::split`): where in its run the file
//! starts and, from the second file on, the model's full dynamic state there, as exact bit
//! patterns (docs/recording-format.md, "Split recordings").

use std::collections::BTreeMap;

use crate::model::control::pressure::PressureState;
use crate::model::control::servo::ServoState;
use crate::model::{BankState, JointTarget, ValveState, STATE_WORDS};

use super::Error;

/// Name of the metadata record that says where in its run a file of a split run starts.
pub const START_STATE: &str = "valve_sim.start_state";

/// Key of the final metadata record of a split run's file that is not its last: the name of
/// the next file.
pub const CONTINUES: &str = "continues";

/// Where a file of a split run starts: the [`START_STATE`] record.
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    /// The run's id: the stem its files are named after.
    pub run_id: String,
    pub index: u32,
    /// Steps completed before the file's first step.
    pub first_step: u64,
    /// The bank's dynamic state after `first_step` steps (`None` in the first file: at rest);
    /// its parameters and actuators are those of the file's `valve_sim` record.
    pub state: Option<BankState>,
}

/// One state word as text: the 16 hex digits of its bits.
fn word(bits: u64) -> String {
    format!("{bits:016x}")
}

/// Floats as a state entry: their bits, comma-separated.
fn float_words(xs: &[f64]) -> String {
    xs.iter()
        .map(|x| word(x.to_bits()))
        .collect::<Vec<_>>()
        .join(",")
}

/// `pressure_loop.<i>`: a valve's pressure loop (setpoint, integral).
pub fn loop_floats(p: &PressureState) -> [f64; 2] {
    [p.setpoint, p.integral]
}

/// `servo.<j>`: a joint's target (position, velocity, effort) and its servo's state
/// (integral, filtered force).
pub fn servo_floats((t, s): &(JointTarget, ServoState)) -> [f64; SERVO_WORDS] {
    [t.position, t.velocity, t.effort, s.integral, s.force]
}

/// The words of a `servo.<j>` entry.
const SERVO_WORDS: usize = 5;

/// `valve.<i>`: the integrator, the setpoints, the counters ([`ValveState::words`]).
fn valve_words(v: &ValveState) -> String {
    v.words().map(word).join(",")
}

fn parse_words(key: &str, text: &str, n: usize) -> Result<Vec<u64>, Error> {
    let bad = || {
        Error::StartRecord(format!(
            "`{key}` = `{text}` is not {n} comma-separated 16-digit hex words"
        ))
    };
    let words = (text.split(','))
        .map(|w| match w.len() {
            16 => u64::from_str_radix(w, 16).map_err(|_| bad()),
            _ => Err(bad()),
        })
        .collect::<Result<Vec<u64>, _>>()?;
    (words.len() == n).then_some(words).ok_or_else(bad)
}

impl Start {
    /// The [`START_STATE`] record.
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::from([
            ("run_id".to_string(), self.run_id.clone()),
            ("file_index".to_string(), self.index.to_string()),
            ("first_step".to_string(), self.first_step.to_string()),
        ]);
        if let Some(s) = &self.state {
            m.insert("valves".into(), s.valves.len().to_string());
            m.insert("joints".into(), s.joints.len().to_string());
            for (i, v) in s.valves.iter().enumerate() {
                m.insert(format!("valve.{i}"), valve_words(v));
            }
            for (j, (q, qd)) in s.joints.iter().enumerate() {
                m.insert(format!("joint.{j}"), float_words(&[*q, *qd]));
            }
            for (i, p) in s.pressure_loops.iter().enumerate() {
                m.insert(format!("pressure_loop.{i}"), float_words(&loop_floats(p)));
            }
            for (j, servo) in s.servos.iter().enumerate() {
                m.insert(format!("servo.{j}"), float_words(&servo_floats(servo)));
            }
        }
        m
    }

    /// Parse a [`START_STATE`] record.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self, Error> {
        let missing = |k: &str| Error::StartRecord(format!("it has no `{k}`"));
        let get = |k: &str| m.get(k).ok_or_else(|| missing(k));
        let number = |k: &str| -> Result<u64, Error> {
            let t = get(k)?;
            t.parse()
                .map_err(|_| Error::StartRecord(format!("`{k}` = `{t}` is not a whole number")))
        };
        let index = u32::try_from(number("file_index")?)
            .map_err(|_| Error::StartRecord("`file_index` is beyond 2^32".into()))?;
        let state = match m.contains_key("valves") {
            false => None,
            true => {
                let mut s = BankState::default();
                for i in 0..number("valves")? {
                    let key = format!("valve.{i}");
                    let w = parse_words(&key, get(&key)?, STATE_WORDS)?;
                    let w: [u64; STATE_WORDS] = w.try_into().expect("checked by parse_words");
                    s.valves.push(ValveState::from_words(&w));
                }
                for j in 0..number("joints")? {
                    let key = format!("joint.{j}");
                    let w = parse_words(&key, get(&key)?, 2)?;
                    s.joints.push((f64::from_bits(w[0]), f64::from_bits(w[1])));
                }
                // Optional (files recorded before the loops have neither): all or none.
                let floats = |key: &str, n| -> Result<Option<Vec<f64>>, Error> {
                    m.get(key)
                        .map(|t| Ok(parse_words(key, t, n)?.into_iter().map(f64::from_bits)))
                        .transpose()
                        .map(|w| w.map(Iterator::collect))
                };
                let mut loops = Vec::new();
                for i in 0..s.valves.len() {
                    match floats(&format!("pressure_loop.{i}"), 2)? {
                        Some(w) => loops.push(PressureState {
                            setpoint: w[0],
                            integral: w[1],
                        }),
                        None if i == 0 => break,
                        None => return Err(missing(&format!("pressure_loop.{i}"))),
                    }
                }
                s.pressure_loops = loops;
                let mut servos = Vec::new();
                for j in 0..s.joints.len() {
                    match floats(&format!("servo.{j}"), SERVO_WORDS)? {
                        Some(w) => {
                            let t = JointTarget {
                                position: w[0],
                                velocity: w[1],
                                effort: w[2],
                            };
                            let servo = ServoState {
                                integral: w[3],
                                force: w[4],
                            };
                            servos.push((t, servo));
                        }
                        None if j == 0 => break,
                        None => return Err(missing(&format!("servo.{j}"))),
                    }
                }
                s.servos = servos;
                Some(s)
            }
        };
        Ok(Start {
            run_id: get("run_id")?.clone(),
            index,
            first_step: number("first_step")?,
            state,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_start_state_reads_back_bit_for_bit() {
        let v = ValveState {
            integrator: [1e-3, -0.0, f64::MIN_POSITIVE, 1.5, 6e5, 2.5, 1e5, 3.0],
            command_voltage: 12.0,
            applied_voltage: 10.0,
            tick: 7,
            clamped: 1,
            rejected: u64::MAX,
        };
        let start = Start {
            run_id: "valve_sim_x".into(),
            index: 3,
            first_step: 12_345,
            state: Some(BankState {
                valves: vec![v, ValveState::default()],
                joints: vec![(0.1, -f64::EPSILON)],
                pressure_loops: vec![
                    PressureState {
                        setpoint: 3.5e5,
                        integral: -f64::MIN_POSITIVE,
                    },
                    PressureState::default(),
                ],
                servos: vec![(
                    JointTarget {
                        position: 0.1 + 0.2,
                        velocity: -0.0,
                        effort: 12.5,
                    },
                    ServoState {
                        integral: 1e-300,
                        force: -12.5,
                    },
                )],
                ..BankState::default()
            }),
        };
        let back = Start::from_metadata(&start.to_metadata()).unwrap();
        let st = back.state.as_ref().unwrap();
        let loop_bits = st.pressure_loops[0].integral.to_bits();
        assert_eq!(loop_bits, (-f64::MIN_POSITIVE).to_bits());
        assert_eq!(st.servos[0].0.velocity.to_bits(), (-0.0f64).to_bits());
        let bits = |s: &Start| {
            let st = s.state.as_ref().unwrap();
            let v: Vec<u64> = st.valves[0].integrator.map(f64::to_bits).to_vec();
            (v, st.joints[0].1.to_bits())
        };
        assert_eq!(bits(&back), bits(&start));
        assert_eq!(back, start);
    }

    #[test]
    fn a_start_record_without_the_loops_still_reads() {
        let start = Start {
            run_id: "r".into(),
            index: 1,
            first_step: 10,
            state: Some(BankState {
                valves: vec![ValveState::default()],
                joints: vec![(0.0, 0.0)],
                ..BankState::default()
            }),
        };
        let mut m = start.to_metadata();
        assert!(!m.contains_key("pressure_loop.0") && !m.contains_key("servo.0"));
        assert_eq!(Start::from_metadata(&m).unwrap(), start);
        m.insert("servo.0".into(), "00".into());
        let e = Start::from_metadata(&m).unwrap_err().to_string();
        assert!(e.contains("`servo.0` = `00` is not 5"), "{e}");
    }

    #[test]
    fn a_malformed_start_record_is_refused_naming_the_key() {
        let mut m = BTreeMap::from([
            ("run_id".to_string(), "r".to_string()),
            ("file_index".to_string(), "1".to_string()),
            ("first_step".to_string(), "10".to_string()),
            ("valves".to_string(), "1".to_string()),
            ("joints".to_string(), "0".to_string()),
            ("valve.0".to_string(), "00ff".to_string()),
        ]);
        let e = Start::from_metadata(&m).unwrap_err().to_string();
        assert!(e.contains("`valve.0` = `00ff` is not 13"), "{e}");
        m.remove("first_step");
        m.remove("valves");
        let e = Start::from_metadata(&m).unwrap_err().to_string();
        assert!(e.contains("no `first_step`"), "{e}");
    }
}
