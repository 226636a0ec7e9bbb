//! The start record of a split run's file (`record::split`): where in its run the file
//! starts and, from the second file on, the model's full dynamic state there, as exact bit
//! patterns (docs/recording-format.md, "Split recordings").

use std::collections::BTreeMap;

use crate::model::{BankState, ValveState, STATE_WORDS};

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
                let w = [q, qd].map(|x| word(x.to_bits())).join(",");
                m.insert(format!("joint.{j}"), w);
            }
        }
        m
    }

    /// Parse a [`START_STATE`] record.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self, Error> {
        let get = |k: &str| {
            m.get(k)
                .ok_or_else(|| Error::StartRecord(format!("it has no `{k}`")))
        };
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
                ..BankState::default()
            }),
        };
        let back = Start::from_metadata(&start.to_metadata()).unwrap();
        let bits = |s: &Start| {
            let st = s.state.as_ref().unwrap();
            let v: Vec<u64> = st.valves[0].integrator.map(f64::to_bits).to_vec();
            (v, st.joints[0].1.to_bits())
        };
        assert_eq!(bits(&back), bits(&start));
        assert_eq!(back, start);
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
