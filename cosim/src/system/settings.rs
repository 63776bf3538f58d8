//! One run's settings: the time grid, the ordering, the parameters, what is
//! recorded, and the set-point steps the master applies itself.

use std::str::FromStr;

use crate::{Error, Parameter};

/// The most communication steps a run may take: a sanity bound on the time grid (the
/// recording of 10^12 points would not fit in memory anyway).
const MAX_STEPS: f64 = 1e12;

/// How a communication step is ordered (the module docs of [`super`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ordering {
    GaussSeidel,
    Jacobi,
    JacobiIvp,
}

impl Ordering {
    pub const ALL: [Ordering; 3] = [Ordering::GaussSeidel, Ordering::Jacobi, Ordering::JacobiIvp];

    pub fn name(self) -> &'static str {
        match self {
            Ordering::GaussSeidel => "gauss-seidel",
            Ordering::Jacobi => "jacobi",
            Ordering::JacobiIvp => "jacobi-ivp",
        }
    }
}

impl FromStr for Ordering {
    type Err = Error;
    fn from_str(s: &str) -> Result<Ordering, Error> {
        Ordering::ALL
            .into_iter()
            .find(|o| o.name() == s)
            .ok_or_else(|| {
                Error::Settings(format!(
                    "ordering {s:?}: must be one of gauss-seidel, jacobi, jacobi-ivp"
                ))
            })
    }
}

impl std::fmt::Display for Ordering {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One run's settings; [`RunSettings::new`] gives every variable of every
/// output recorded and every calculated parameter read after initialization.
#[derive(Clone, Debug)]
pub struct RunSettings {
    pub start_time: f64,
    pub stop_time: f64,
    pub step: f64,
    pub ordering: Ordering,
    /// Applied after the system's own (the SSP's parameter sets), in order.
    pub parameters: Vec<Parameter>,
    /// `component.variable` names to record; None: every output. Here and
    /// in the two lists below, a String variable is refused (a run's values
    /// are numbers).
    pub record: Option<Vec<String>>,
    /// `component.variable` names read once after initialization; None:
    /// every calculated parameter that is a number.
    pub after_init: Option<Vec<String>>,
    /// `component.variable` names read once after the last step: the values
    /// the run ends with, without recording them at every point.
    pub at_end: Vec<String>,
    /// Real inputs the master sets itself at every communication point (a
    /// set-point step), after the component's connected inputs and before
    /// its outputs are read.
    pub step_inputs: Vec<StepInput>,
}

/// A Real input that steps from `before` to `after` at the first
/// communication point t >= at (within 1e-9 of a step, as the Python master).
#[derive(Clone, Debug, PartialEq)]
pub struct StepInput {
    /// `component.variable`
    pub variable: String,
    pub before: f64,
    pub after: f64,
    pub at: f64,
}

impl RunSettings {
    pub fn new(start_time: f64, stop_time: f64, step: f64, ordering: Ordering) -> RunSettings {
        RunSettings {
            start_time,
            stop_time,
            step,
            ordering,
            parameters: Vec::new(),
            record: None,
            after_init: None,
            at_end: Vec::new(),
            step_inputs: Vec::new(),
        }
    }

    /// round((stop - start) / step) steps of exactly `step`, as the Python master; an
    /// error naming the settings if the grid is not one of at least one and fewer than
    /// [`MAX_STEPS`] steps ending on the stop time.
    pub(super) fn steps(&self) -> Result<usize, Error> {
        let span = self.stop_time - self.start_time;
        if !(self.step.is_finite() && self.step > 0.0) {
            return Err(Error::Settings(format!(
                "step = {}: must be positive",
                crate::short(self.step)
            )));
        }
        let (start, stop, step) = (self.start_time, self.stop_time, self.step);
        if !(start.is_finite() && stop.is_finite()) {
            return Err(Error::Settings(format!(
                "start_time = {}, stop_time = {}: both must be finite",
                crate::short(start),
                crate::short(stop)
            )));
        }
        let n = (span / step).round_ties_even();
        if n < 1.0 {
            return Err(Error::Settings(format!(
                "stop_time = {} must be at least one step = {} after start_time = {}",
                crate::short(stop),
                crate::short(step),
                crate::short(start)
            )));
        }
        if n >= MAX_STEPS {
            return Err(Error::Settings(format!(
                "stop_time - start_time = {} over step = {} is more than {MAX_STEPS:e} steps",
                crate::short(span),
                crate::short(step)
            )));
        }
        if (start + n * step - stop).abs() > 1e-9 * stop.abs().max(1.0) {
            return Err(Error::Settings(format!(
                "stop_time - start_time = {} is not a multiple of step = {}",
                crate::short(span),
                crate::short(step)
            )));
        }
        Ok(n as usize)
    }
}

/// The communication points t_0, t_1, ... of a run, one per [`Clock::tick`]:
/// `start + k step` in Gauss-Seidel (as the Python master computes them),
/// accumulated `t + step` in Jacobi (as fmpy's SSP master does), so that a
/// run and every replay of it pass the same bits.
pub(super) struct Clock {
    start: f64,
    step: f64,
    accumulated: bool,
    k: usize,
    t: f64,
}

impl Clock {
    /// The next communication point (the first: the start time).
    pub(super) fn tick(&mut self) -> f64 {
        let now = if self.accumulated {
            self.t
        } else {
            self.start + self.k as f64 * self.step
        };
        self.k += 1;
        self.t = now + self.step;
        now
    }
}

impl RunSettings {
    /// The clock of a run with these settings.
    pub(super) fn clock(&self) -> Clock {
        Clock {
            start: self.start_time,
            step: self.step,
            accumulated: self.ordering != Ordering::GaussSeidel,
            k: 0,
            t: self.start_time,
        }
    }
}

/// A [`StepInput`] resolved to its component and value reference.
#[derive(Clone, Debug)]
pub(super) struct Drive {
    pub(super) comp: usize,
    pub(super) vr: u32,
    pub(super) input: StepInput,
}

impl StepInput {
    /// Its value at the communication point t of a grid of step h: as the
    /// Python master computes it, `after` from the first point t >= at - 1e-9 h.
    pub fn value_at(&self, t: f64, h: f64) -> f64 {
        if t >= self.at - 1e-9 * h {
            self.after
        } else {
            self.before
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steps(start: f64, stop: f64, step: f64) -> Result<usize, String> {
        RunSettings::new(start, stop, step, Ordering::GaussSeidel)
            .steps()
            .map_err(|e| e.to_string())
    }

    #[test]
    fn the_time_grid_is_refused_naming_what_is_wrong_with_it() {
        assert_eq!(steps(0.0, 10.0, 1e-3), Ok(10_000));
        assert_eq!(steps(1.0, 1.5, 0.1), Ok(5));
        for (start, stop, step, message) in [
            (0.0, 1.0, 0.0, "step = 0: must be positive"),
            (0.0, 1.0, f64::NAN, "step = NaN: must be positive"),
            (
                0.0,
                f64::INFINITY,
                1e-3,
                "stop_time = inf: both must be finite",
            ),
            (
                f64::NAN,
                1.0,
                1e-3,
                "start_time = NaN, stop_time = 1: both must be finite",
            ),
            (
                0.0,
                0.0,
                1e-3,
                "stop_time = 0 must be at least one step = 0.001 after start_time = 0",
            ),
            (
                1.0,
                0.5,
                0.1,
                "stop_time = 0.5 must be at least one step = 0.1 after start_time = 1",
            ),
            (
                0.0,
                1e300,
                1e-3,
                "= 1e300 over step = 0.001 is more than 1e12 steps",
            ),
            (
                0.0,
                1.0,
                5e-324,
                "= 1 over step = 5e-324 is more than 1e12 steps",
            ),
            (
                0.0,
                0.0105,
                1e-3,
                "stop_time - start_time = 0.0105 is not a multiple of step = 0.001",
            ),
        ] {
            let error = steps(start, stop, step).expect_err(message);
            assert!(error.contains(message), "{error} (expected {message})");
        }
    }
}
