//! What a model implements: the safe side of every FMI boundary.

use std::sync::OnceLock;

use model_description::ModelInfo;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::logging::Logger;
use crate::values::Values;

/// A failure that a front end reports as an error status, with a message naming the cause.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelError(pub String);

impl<T: std::fmt::Display> From<T> for ModelError {
    fn from(cause: T) -> Self {
        ModelError(cause.to_string())
    }
}

/// Why a step did not complete.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StepError {
    /// The step could not be completed; the state is still that of the step's
    /// start, reported as the last successful time (a discard status).
    Discard(String),
    /// The instance cannot continue (an error status).
    Error(String),
}

/// What the master set up for the run (fmi2SetupExperiment, the arguments of
/// fmi3EnterInitializationMode).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Experiment {
    /// The master's tolerance, if it gave one; a model may use it or not.
    pub tolerance: Option<f64>,
    pub start_time: f64,
    pub stop_time: Option<f64>,
}

impl Default for Experiment {
    fn default() -> Self {
        Experiment {
            tolerance: None,
            start_time: 0.0,
            stop_time: None,
        }
    }
}

/// The outcome of an event update (Model Exchange), the same in every standard.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EventUpdate {
    /// Another event iteration is needed before continuous time can resume.
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub values_of_continuous_states_changed: bool,
    /// The time of the next time event, if the model has one.
    pub next_event_time: Option<f64>,
}

/// The partial derivatives a model is asked for ([`Model::partials`]): one row per unknown,
/// one entry per known, `d(unknowns[i]) / d(knowns[j])` (indices are value references, all
/// Real).
pub struct Partials<'a> {
    pub unknowns: &'a [usize],
    pub knowns: &'a [usize],
    /// Row-major, `unknowns.len()` rows of `knowns.len()` entries.
    jacobian: &'a mut [f64],
}

impl<'a> Partials<'a> {
    /// A request whose answer goes in `jacobian`, of `unknowns.len() * knowns.len()` entries.
    pub fn new(unknowns: &'a [usize], knowns: &'a [usize], jacobian: &'a mut [f64]) -> Self {
        debug_assert_eq!(jacobian.len(), unknowns.len() * knowns.len());
        Partials {
            unknowns,
            knowns,
            jacobian,
        }
    }

    /// The entries of unknown `i`, one per known.
    pub fn row(&mut self, i: usize) -> &mut [f64] {
        let n = self.knowns.len();
        &mut self.jacobian[i * n..(i + 1) * n]
    }
}

/// A model behind any FMI front end.
///
/// The core owns the [`Values`] and the call-sequence state machine; the model
/// owns its internal state (continuous states, solver memory, held outputs).
pub trait Model: Clone + 'static {
    /// The model's description: its variable table and flags.
    const INFO: &'static ModelInfo;

    /// Where the instantiation token (the GUID of [`Model::INFO`]) is kept once computed: a
    /// `static` of the model's crate, filled at the first instantiation and then only read.
    /// Formatting the whole description to hash it takes about 0.1 ms, more than the rest of
    /// an instantiation.
    const TOKEN: &'static OnceLock<String>;

    /// The instantiation token ([`model_description::ModelInfo::guid`]), computed once.
    fn token() -> &'static str {
        Self::TOKEN.get_or_init(|| Self::INFO.guid())
    }

    /// What an FMU state stores of the model (see [`Model::save`]): exactly what
    /// evolves during a run, in a serde type, so the snapshot format is derived.
    type Saved: Serialize + DeserializeOwned;

    /// A fresh model for the start values (at instantiation and reset).
    fn new(values: &Values) -> Self;

    /// Whether `value` may be assigned to the Real variable `vr` (called before
    /// any value is stored, so a rejected set changes nothing). The table's
    /// min/max are checked by the core; the default also refuses non-finite values.
    fn check_real(&self, vr: usize, value: f64) -> Result<(), String> {
        let _ = vr;
        if value.is_finite() {
            Ok(())
        } else {
            Err(format!("{value} is not a finite number"))
        }
    }

    /// Whether [`Model::do_step`] needs the calculated values of the current
    /// inputs first (a sampled controller latches its sample there). A model
    /// whose step reads only its inputs and its own state says false: its
    /// values are then computed only when they are read, not before every step.
    const STEP_USES_CALCULATED: bool = true;

    /// Brings calculated parameters and outputs up to date with the other values.
    /// Called lazily, before values are read after something changed. Before
    /// initialization the parameters may still be invalid: then it says why,
    /// and the read fails with that message instead of returning stale values.
    fn calculate(&mut self, values: &mut Values) -> Result<(), String>;

    /// For a getter of `vrs`: brings at least the calculated values among them
    /// up to date and says whether every calculated value is now current (a
    /// model whose outputs differ in cost computes the dear ones only when they
    /// are read). The default calculates them all.
    fn calculate_some(&mut self, values: &mut Values, vrs: &[u32]) -> Result<bool, String> {
        let _ = vrs;
        self.calculate(values).map(|()| true)
    }

    /// Leaves initialization mode for `experiment`: validates the parameters and
    /// sets up the internal state. On error the instance stays in initialization
    /// mode, so a corrected parameter can be set and the call repeated.
    fn exit_initialization(
        &mut self,
        values: &mut Values,
        experiment: &Experiment,
        log: &Logger,
    ) -> Result<(), ModelError>;

    /// Advances the model from `t` to `t + h` with the current inputs, `t` being the
    /// time elapsed since the experiment's start ([`crate::Clock::elapsed`]), not the
    /// absolute time: a model integrating in it computes the same numbers whatever the
    /// start time (add [`Experiment::start_time`] for the absolute time).
    fn do_step(
        &mut self,
        values: &mut Values,
        t: f64,
        h: f64,
        log: &Logger,
    ) -> Result<(), StepError>;

    /// Model Exchange: replaces the continuous states (in the order of
    /// ModelStructure/Derivatives; the core has checked length and finiteness).
    fn set_continuous_states(&mut self, x: &[f64]) {
        let _ = x;
    }

    /// Model Exchange: an event update at the current time. The default is a
    /// model without discrete states or time events.
    fn update_discrete_states(&mut self, values: &mut Values) -> EventUpdate {
        let _ = values;
        EventUpdate::default()
    }

    /// Model Exchange: whether the step just completed by the integrator needs
    /// an event update (a step event). The default has none.
    fn step_event(&mut self, values: &Values) -> bool {
        let _ = values;
        false
    }

    /// Fills `partials` at the current values. The core multiplies with the seed vector, so
    /// each front end's directional (and adjoint) derivative is the same product.
    /// The default declines: providesDirectionalDerivative = false.
    fn partials(&mut self, values: &Values, partials: &mut Partials<'_>) -> Result<(), String> {
        let _ = (values, partials);
        Err("not provided (providesDirectionalDerivative = false)".into())
    }

    /// The internal state for an FMU-state snapshot (not the values: the core saves those).
    fn save(&self) -> Self::Saved;

    /// Restores the state of [`Model::save`] into a model made by
    /// [`Model::new`] from the restored `values`; refuses what a run could not
    /// have produced (non-finite numbers, values that contradict the parameters).
    fn restore(&mut self, saved: Self::Saved, values: &Values) -> Result<(), String>;

    /// Whether the model's run has started (its exit of initialization
    /// succeeded), so a restored FMU state can be checked against its
    /// state-machine state; `None` for a model that keeps no such flag.
    fn run_started(&self) -> Option<bool> {
        None
    }
}
