//! What a run gives: its recording, the values read after initialization and
//! its log, or the failure that stopped it.

use crate::{Error, LogMessage, Value};

use super::state::Inputs;

/// The values recorded at every communication point, row by row.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// `component.variable`, one per column of `values`.
    pub columns: Vec<String>,
    pub time: Vec<f64>,
    /// Row-major: row i holds the values at `time[i]`.
    pub values: Vec<f64>,
}

impl Recording {
    pub fn rows(&self) -> usize {
        self.time.len()
    }

    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.columns.iter().position(|c| c == name)?;
        let n = self.columns.len();
        Some(self.values.chunks_exact(n).map(|row| row[j]).collect())
    }

    /// The last recorded value of `name` (None: not recorded, or no row).
    pub fn last(&self, name: &str) -> Option<f64> {
        let j = self.columns.iter().position(|c| c == name)?;
        let start = self.values.len().checked_sub(self.columns.len())?;
        Some(self.values[start + j])
    }

    /// CSV with a `time` column first; values in their shortest exact form.
    pub fn write_csv(&self, out: impl std::io::Write) -> std::io::Result<()> {
        self.write_csv_typed(out, &vec![false; self.columns.len()])
    }

    /// The CSV with the columns flagged in `whole` (Integer, Boolean, Enumeration variables)
    /// written as whole numbers (`1`, not `1.0`); the values are exact in f64.
    pub fn write_csv_typed(
        &self,
        mut out: impl std::io::Write,
        whole: &[bool],
    ) -> std::io::Result<()> {
        writeln!(out, "time,{}", self.columns.join(","))?;
        let n = self.columns.len();
        for (i, t) in self.time.iter().enumerate() {
            write!(out, "{t:?}")?;
            for (v, whole) in self.values[i * n..(i + 1) * n].iter().zip(whole) {
                if *whole {
                    write!(out, ",{}", *v as i64)?;
                } else {
                    write!(out, ",{v:?}")?;
                }
            }
            writeln!(out)?;
        }
        Ok(())
    }
}

/// A completed run.
#[derive(Clone, Debug, Default)]
pub struct Run {
    pub recording: Recording,
    /// The variables read after initialization (`component.variable`, value).
    pub after_init: Vec<(String, Value)>,
    /// The variables read once after the last step (`component.variable`, value).
    pub at_end: Vec<(String, Value)>,
    /// Every message the FMUs logged during the run.
    pub log: Vec<LogMessage>,
    /// The connector values each step started with (for [`System::fmus_alone`]).
    pub(crate) inputs: Option<Inputs>,
}

/// A run that stopped: the error names the component and carries its
/// messages; `partial` keeps what was recorded until then (None when it
/// stopped before the first communication point).
#[derive(Debug)]
pub struct Failure {
    pub error: Error,
    pub partial: Option<Box<Run>>,
}

impl From<Error> for Failure {
    fn from(error: Error) -> Failure {
        Failure {
            error,
            partial: None,
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.error.fmt(f)
    }
}

impl std::error::Error for Failure {}
