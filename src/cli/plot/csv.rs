//! `valve_sim plot csv`: a CSV that `valve_sim simulate --out` wrote, over time: every valve's
//! setpoint, spool position and chamber A pressure, one line per valve (a terminal's `valve`
//! column; a single valve's CSV has one), and the joints' positions (a panel per unit, m and
//! rad, from the columns of [`CSV_JOINT_COLUMNS`]). The columns are found by the names
//! `simulate` gives them ([`CSV_HEADER`]), so any run's CSV plots, whatever else it carries.
//!
//! [`CSV_HEADER`]: crate::cli::simulate::CSV_HEADER

use std::path::{Path, PathBuf};

use crate::cli::simulate::CSV_JOINT_COLUMNS;
use crate::model::Motion;

use super::canvas::{render, time_panels, ImageArgs, Series, PALETTE};
use super::Error;

/// Arguments of `valve_sim plot csv`.
#[derive(Debug, clap::Args)]
pub struct CsvArgs {
    /// A CSV of `valve_sim simulate --out` (one valve's, or a terminal's with its `valve`
    /// column).
    #[arg(value_name = "FILE.csv")]
    pub csv: PathBuf,
    #[command(flatten)]
    pub image: ImageArgs,
}

/// A CSV that is not one `simulate` wrote.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    #[error("`{path}`: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("`{path}` line {line}: {why}")]
    Bad {
        path: PathBuf,
        line: usize,
        why: String,
    },
}

/// The valve columns the plot draws, by their `CSV_HEADER` names.
const TIME: &str = "time_s";
const SETPOINT: &str = "applied_voltage_v";
const SPOOL: &str = "spool_position_m";
const PRESSURE_A: &str = "pressure_a_pa";
const DRAWN: [&str; 4] = [TIME, SETPOINT, SPOOL, PRESSURE_A];

/// Points per line at most (every k-th tick of a longer run).
const MAX_POINTS: usize = 4000;

/// One valve's rows: time (ms), setpoint (V), spool (mm), pressure A (bar), and its joint's
/// position per [`CSV_JOINT_COLUMNS`] group (NaN where it has none).
#[derive(Default)]
struct Valve {
    name: String,
    rows: Vec<[f64; 4]>,
    joint: Vec<Vec<f64>>,
}

/// The valves of the CSV at `path` and the joint groups it has, in file order.
fn read(path: &Path) -> Result<(Vec<Valve>, Vec<Motion>), CsvError> {
    let text = std::fs::read_to_string(path).map_err(|source| CsvError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |line: usize, why: String| CsvError::Bad {
        path: path.to_path_buf(),
        line,
        why,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name);
    let drawn = DRAWN.map(|name| at(name).ok_or(name));
    if let Some(Err(name)) = drawn.iter().find(|c| c.is_err()) {
        let why = format!("no column `{name}`: not a CSV of `valve_sim simulate --out`");
        return Err(bad(1, why));
    }
    let drawn = drawn.map(|c| c.expect("checked above"));
    let valve_column = at("valve").filter(|&i| i == 0);
    let groups: Vec<(Motion, usize)> = (CSV_JOINT_COLUMNS.iter())
        .filter_map(|(m, names, _)| at(names[0]).map(|i| (*m, i)))
        .collect();
    let mut valves: Vec<Valve> = Vec::new();
    for (n, line) in lines.enumerate() {
        let line_no = n + 2;
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != header.len() {
            let why = format!("{} fields, the header has {}", fields.len(), header.len());
            return Err(bad(line_no, why));
        }
        let number = |i: usize| {
            fields[i].parse::<f64>().map_err(|_| {
                let why = format!("`{}` = `{}` is not a number", header[i], fields[i]);
                bad(line_no, why)
            })
        };
        let name = valve_column.map_or("", |i| fields[i]);
        let k = match valves.iter().position(|v| v.name == name) {
            Some(k) => k,
            None => {
                valves.push(Valve {
                    name: name.to_string(),
                    joint: vec![Vec::new(); groups.len()],
                    ..Valve::default()
                });
                valves.len() - 1
            }
        };
        let [t, u, x, p] = drawn.map(number);
        valves[k].rows.push([t? * 1e3, u?, x? * 1e3, p? * 1e-5]);
        for (g, &(_, i)) in groups.iter().enumerate() {
            // Empty where the valve's joint is of another unit, or it has none.
            let q = if fields[i].is_empty() {
                Ok(f64::NAN)
            } else {
                number(i)
            };
            valves[k].joint[g].push(q?);
        }
    }
    if valves.is_empty() {
        return Err(bad(2, "no rows".to_string()));
    }
    Ok((valves, groups.into_iter().map(|(m, _)| m).collect()))
}

/// Draws the CSV of `a` into `--out`.
pub(super) fn csv_plot(a: &CsvArgs) -> Result<(), Error> {
    let (valves, groups) = read(&a.csv)?;
    let every = valves[0].rows.len().div_ceil(MAX_POINTS).max(1);
    let names: Vec<&str> = (valves.iter())
        .map(|v| {
            if v.name.is_empty() {
                "valve"
            } else {
                v.name.as_str()
            }
        })
        .collect();
    let column = |col: usize| -> Vec<Series> {
        (valves.iter().zip(&names).enumerate())
            .map(|(k, (v, name))| {
                let pts = v
                    .rows
                    .iter()
                    .step_by(every)
                    .map(|r| (r[0], r[col]))
                    .collect();
                (*name, PALETTE[k % PALETTE.len()], pts)
            })
            .collect()
    };
    // A joint's line once, labelled with its valves (a muscle pair's two carry the same).
    let joints: Vec<Vec<JointLine>> = (0..groups.len())
        .map(|g| {
            let mut lines: Vec<JointLine> = Vec::new();
            for (k, v) in valves.iter().enumerate() {
                let q = &v.joint[g];
                if !q.iter().any(|x| x.is_finite()) {
                    continue;
                }
                let points: Vec<(f64, f64)> = (v.rows.iter().zip(q).step_by(every))
                    .map(|(r, &x)| (r[0], x))
                    .collect();
                match lines.iter_mut().find(|l| same(&l.points, &points)) {
                    Some(l) => l.label = format!("{}, {}", l.label, names[k]),
                    None => lines.push(JointLine {
                        valve: k,
                        label: names[k].to_string(),
                        points,
                    }),
                }
            }
            lines
        })
        .collect();
    let mut content: Vec<(&str, Vec<Series>)> = vec![
        ("setpoint / V", column(1)),
        ("spool position / mm", column(2)),
        ("pressure A / bar abs", column(3)),
    ];
    for (g, motion) in groups.iter().enumerate() {
        let y = match motion {
            Motion::Linear => "joint position / m",
            Motion::Revolute => "joint position / rad",
        };
        let lines = (joints[g].iter())
            .map(|l| {
                let colour = PALETTE[l.valve % PALETTE.len()];
                (l.label.as_str(), colour, l.points.clone())
            })
            .collect();
        content.push((y, lines));
    }
    let t_end = valves[0].rows.last().map_or(1.0, |r| r[0]);
    let file = a
        .csv
        .file_name()
        .map_or(String::new(), |f| f.to_string_lossy().into_owned());
    let title = match valves.len() {
        1 => format!("{file}: one valve, {} s", t_end * 1e-3),
        n => format!("{file}: {n} valves, {} s", t_end * 1e-3),
    };
    Ok(render(&a.image, |img| {
        time_panels(img, &title, t_end, &content)
    })?)
}

/// A joint's line: the first of its valves (its colour), their names, its points.
struct JointLine {
    valve: usize,
    label: String,
    points: Vec<(f64, f64)>,
}

/// The same points, bit for bit.
fn same(a: &[(f64, f64)], b: &[(f64, f64)]) -> bool {
    a.len() == b.len() && (a.iter().zip(b)).all(|(p, q)| p.1.to_bits() == q.1.to_bits())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::simulate::CSV_HEADER;

    #[test]
    fn the_drawn_columns_are_columns_of_the_simulate_csv() {
        for name in DRAWN {
            assert!(CSV_HEADER.contains(&name), "{name}");
        }
    }
}
