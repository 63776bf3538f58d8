//! `ArmReference`: the arm angle set-point `theta1_ref(t)` as a Co-Simulation FMU
//! without inputs (constant, step, square wave, sine, minimum-jerk square wave).
//!
//! The output is a closed-form function of time ([`Profile::value`]), so a
//! communication step only advances the time. The profile's `start_time` is an
//! absolute time, like the experiment's; the time since it is computed from the
//! time elapsed since the experiment's start, so a run started at 1e6 s with
//! `start_time = 1e6 + 1` gives the same set-point as one started at 0 with
//! `start_time = 1`, bit for bit.

use fmu_core::{Experiment, Logger, Model, ModelError, StepError, Values};
use model_description::format_real as g;
use model_description::{
    Capabilities,
    Causality::{Output, Parameter},
    DefaultExperiment, ModelInfo, Terminal,
    Variability::{Continuous, Fixed},
    Variable, declare_enumeration, declare_variables,
    units::*,
};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::sync::OnceLock;

declare_enumeration! {
    /// The shape of the set-point.
    pub enum Shape;
    pub const PROFILE = "ReferenceProfile", "Shape of the arm angle set-point";
    Constant = 0, "constant", "offset + amplitude at all times";
    Step = 1, "step", "offset, then offset + amplitude from start_time";
    Square = 2, "square", "offset + amplitude, then offset - amplitude, each half a period";
    Sine = 3, "sine", "offset + amplitude sin(2 pi (t - start_time) / period)";
    Smooth = 4, "smooth", "the square wave with minimum-jerk transitions of transition_time";
}

const fn parameter(ty: &'static model_description::RealType, start: f64) -> Variable {
    Variable::real(ty, Parameter, Fixed).start(start)
}

declare_variables! {
    /// Value references of the reference generator (= indices into [`VARIABLES`]).
    pub enum Var;
    theta1_ref = Variable::real(&ANGLE, Output, Continuous)
        .describe("arm angle set-point");
    profile = Variable::enumeration(&PROFILE, Parameter, Fixed)
        .start_integer(Shape::Square as i32)
        .describe("shape of the set-point");
    amplitude = parameter(&ANGLE, 0.5235987755982988)
        .describe("amplitude (30 deg)");
    period = parameter(&TIME, 8.0).describe("period of square, sine and smooth");
    offset = parameter(&ANGLE, 0.0).describe("value before start_time, and the centre of the profile");
    start_time = parameter(&TIME, 1.0).describe("time at which the profile starts");
    transition_time = parameter(&TIME, 1.0)
        .describe("smooth: duration of each minimum-jerk transition (at most period / 2)");
}

/// The connector a tool shows (FMI 3.0 terminal): it joins the controller's
/// `reference` by member name.
const TERMINALS: &[Terminal] = &[Terminal {
    name: "reference",
    description: "the arm angle set-point",
    members: &[("theta1_ref", "theta1_ref")],
}];

pub const INFO: ModelInfo = ModelInfo {
    model_name: "ArmReference",
    model_identifier: "ArmReference",
    description: "Arm angle set-point theta1_ref(t) for the rotary inverted pendulum's controller: \
                  constant, step, square wave, sine or minimum-jerk square wave",
    version: env!("CARGO_PKG_VERSION"),
    variables: VARIABLES,
    // The paper's experiment: 10 s, sampled at 1 kHz.
    default_experiment: DefaultExperiment::to(10.0, 1e-3),
    capabilities: Capabilities::CO_SIMULATION,
    terminals: TERMINALS,
    documentation: include_str!("../documentation.html"),
};

/// A profile with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Profile {
    pub shape: Shape,
    pub amplitude: f64,
    pub period: f64,
    pub offset: f64,
    pub start_time: f64,
    pub transition_time: f64,
}

/// Minimum-jerk blend from 0 to 1 over r in [0, 1].
fn minimum_jerk(r: f64) -> f64 {
    let r = r.clamp(0.0, 1.0);
    r * r * r * (10.0 - 15.0 * r + 6.0 * r * r)
}

impl Profile {
    /// The profile of the parameters, or why they describe none.
    pub fn from_values(v: &Values) -> Result<Profile, String> {
        let shape = Shape::of_parameter("profile", v.integer(Var::profile))?;
        let p = Profile {
            shape,
            amplitude: v.real(Var::amplitude),
            period: v.real(Var::period),
            offset: v.real(Var::offset),
            start_time: v.real(Var::start_time),
            transition_time: v.real(Var::transition_time),
        };
        if p.period.is_nan() || p.period <= 0.0 {
            return Err(format!(
                "parameter period = {} is invalid: must be positive",
                g(p.period)
            ));
        }
        if p.transition_time.is_nan() || p.transition_time <= 0.0 {
            return Err(format!(
                "parameter transition_time = {} is invalid: must be positive",
                g(p.transition_time)
            ));
        }
        if shape == Shape::Smooth && p.transition_time > 0.5 * p.period {
            return Err(format!(
                "parameter transition_time = {} is invalid: must be at most period / 2 = {}",
                g(p.transition_time),
                g(0.5 * p.period)
            ));
        }
        Ok(p)
    }

    /// theta1_ref at time t.
    pub fn value(&self, t: f64) -> f64 {
        self.value_after(t - self.start_time)
    }

    /// theta1_ref at the time `elapsed` after the experiment's start `experiment_start`:
    /// `start_time - experiment_start` is exact when the two are close, where `t -
    /// start_time` in absolute time would round to the resolution of t.
    pub fn value_since(&self, experiment_start: f64, elapsed: f64) -> f64 {
        self.value_after(elapsed - (self.start_time - experiment_start))
    }

    /// theta1_ref at the time `tau` after the profile's start.
    fn value_after(&self, tau: f64) -> f64 {
        let a = self.amplitude;
        let level = |half: f64| if half.rem_euclid(2.0) == 0.0 { a } else { -a };
        let relative = match self.shape {
            Shape::Constant => a,
            _ if tau < 0.0 => 0.0,
            Shape::Step => a,
            Shape::Square => level((tau / (0.5 * self.period)).floor()),
            Shape::Sine => a * (TAU * tau / self.period).sin(),
            Shape::Smooth => {
                let half = (tau / (0.5 * self.period)).floor();
                let from = if half == 0.0 { 0.0 } else { level(half - 1.0) };
                let r = (tau - half * 0.5 * self.period) / self.transition_time;
                from + (level(half) - from) * minimum_jerk(r)
            }
        };
        self.offset + relative
    }
}

/// The instance's internal state: the current communication point, as the
/// experiment's start time and the time elapsed since.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmReference {
    start_time: f64,
    elapsed: f64,
    profile: Option<Profile>,
}

/// What an FMU state keeps: the time and whether the run has started (the
/// profile follows from the fixed parameters).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SavedArmReference {
    start_time: f64,
    elapsed: f64,
    initialized: bool,
}

/// The instantiation token once computed ([`Model::token`]).
static TOKEN: OnceLock<String> = OnceLock::new();

impl Model for ArmReference {
    const INFO: &'static ModelInfo = &INFO;
    const TOKEN: &'static OnceLock<String> = &TOKEN;
    type Saved = SavedArmReference;

    fn new(_values: &Values) -> Self {
        ArmReference {
            start_time: 0.0,
            elapsed: 0.0,
            profile: None,
        }
    }

    fn calculate(&mut self, v: &mut Values) -> Result<(), String> {
        let profile = match self.profile {
            Some(p) => p,
            None => Profile::from_values(v)?,
        };
        v.set_real(
            Var::theta1_ref,
            profile.value_since(self.start_time, self.elapsed),
        );
        Ok(())
    }

    fn exit_initialization(
        &mut self,
        v: &mut Values,
        experiment: &Experiment,
        _log: &Logger,
    ) -> Result<(), ModelError> {
        self.profile = Some(Profile::from_values(v)?);
        self.start_time = experiment.start_time;
        self.elapsed = 0.0;
        Ok(())
    }

    /// `t` is the time since the experiment's start.
    fn do_step(&mut self, _v: &mut Values, t: f64, h: f64, _log: &Logger) -> Result<(), StepError> {
        self.elapsed = t + h;
        Ok(())
    }

    fn save(&self) -> SavedArmReference {
        SavedArmReference {
            start_time: self.start_time,
            elapsed: self.elapsed,
            initialized: self.profile.is_some(),
        }
    }

    fn run_started(&self) -> Option<bool> {
        Some(self.profile.is_some())
    }

    fn restore(&mut self, saved: SavedArmReference, values: &Values) -> Result<(), String> {
        if !(saved.start_time.is_finite() && saved.elapsed.is_finite() && saved.elapsed >= 0.0) {
            return Err("invalid start time or elapsed time".into());
        }
        self.start_time = saved.start_time;
        self.elapsed = saved.elapsed;
        self.profile = if saved.initialized {
            Some(Profile::from_values(values)?)
        } else {
            None
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Profile {
        Profile {
            shape: Shape::Square,
            amplitude: 0.5,
            period: 8.0,
            offset: 0.1,
            start_time: 1.0,
            transition_time: 1.0,
        }
    }

    fmu_core::model_table_tests!(ArmReference, include_str!("../../docs/reference.md"));

    #[test]
    fn square_alternates_each_half_period_after_the_start() {
        let p = square();
        assert_eq!(p.value(0.5), 0.1);
        assert_eq!(p.value(1.0), 0.6);
        assert_eq!(p.value(4.9), 0.6);
        assert_eq!(p.value(5.0), 0.1 - 0.5);
        assert_eq!(p.value(9.0), 0.6);
    }

    #[test]
    fn smooth_is_continuous_and_reaches_each_level_after_the_transition() {
        let p = Profile {
            shape: Shape::Smooth,
            ..square()
        };
        assert_eq!(p.value(1.0), 0.1);
        assert!((p.value(1.5) - 0.35).abs() < 1e-15); // s(1/2) = 1/2
        assert_eq!(p.value(2.0), 0.6);
        assert_eq!(p.value(5.0), 0.6);
        assert!((p.value(5.5) - 0.1).abs() < 1e-15);
        assert_eq!(p.value(6.0), -0.4);
        let mut previous = p.value(0.0);
        for k in 1..20_000 {
            let x = p.value(k as f64 * 1e-3);
            assert!((x - previous).abs() < 2e-3, "jump at {k}");
            previous = x;
        }
    }

    #[test]
    fn the_set_point_after_the_start_does_not_depend_on_the_start() {
        for shape in [Shape::Step, Shape::Square, Shape::Sine, Shape::Smooth] {
            let at_zero = Profile { shape, ..square() };
            for start in [1e6, 1e9] {
                let later = Profile {
                    start_time: start + at_zero.start_time,
                    ..at_zero
                };
                for k in 0..20_000 {
                    let elapsed = k as f64 * 1e-3;
                    assert_eq!(
                        later.value_since(start, elapsed),
                        at_zero.value_since(0.0, elapsed),
                        "{shape:?} from {start} at {elapsed}"
                    );
                }
            }
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        let mut v = Values::start(VARIABLES);
        v.set_real(Var::period, 0.0);
        assert!(Profile::from_values(&v).unwrap_err().contains("period"));
        let mut v = Values::start(VARIABLES);
        v.set_integer(Var::profile, Shape::Smooth as i32);
        v.set_real(Var::transition_time, 5.0);
        assert!(
            Profile::from_values(&v)
                .unwrap_err()
                .contains("transition_time")
        );
        v.set_integer(Var::profile, 9);
        assert!(Profile::from_values(&v).unwrap_err().contains("profile"));
    }
}
