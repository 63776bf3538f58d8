//! One FMU instance: the call-sequence state machine around a [`Model`], in safe Rust.
//!
//! A front end turns the C arguments of its standard into slices and calls the
//! methods here; each takes the name of the FMI function for its messages.

// Numbers in messages: shortest round-trip digits, exponent form when very small or large
// (C's %g spirit without its 6-digit rounding), the same form as in modelDescription.xml.
use model_description::format_real as g;
use model_description::{Causality, ValueType};
use serde::{Deserialize, Serialize};

pub(crate) use crate::checks::check_value;
use crate::checks::{Access, settable};
use crate::clock::Clock;
use crate::fmu_states::FmuStates;
use crate::logging::{Category, Logger, Status};
use crate::model::{Experiment, Model, Partials, StepError};
use crate::snapshot::State;
use crate::values::Value;

/// The states of the call-sequence state machines. FMI 2.0 Co-Simulation uses
/// Instantiated, InitializationMode, StepComplete, StepFailed, Terminated and
/// Error; Model Exchange replaces the step states by EventMode and
/// ContinuousTimeMode. FMI 3.0's StepMode is StepComplete here. Each state is
/// one bit, so that a [`Mask`] holds a set of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum MachineState {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    StepComplete = 1 << 2,
    StepFailed = 1 << 3,
    Terminated = 1 << 4,
    Error = 1 << 5,
    EventMode = 1 << 6,
    ContinuousTimeMode = 1 << 7,
}

/// A set of machine states (bits of [`MachineState`]) in which a function may be called.
pub type Mask = u8;

/// Which product of the partial derivatives a derivative call asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Product {
    /// `J seed`.
    Directional,
    /// `J^T seed`.
    Adjoint,
}

/// The interface an instance was created for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Interface {
    ModelExchange,
    CoSimulation,
}

impl MachineState {
    /// Every state, in the order of their bits.
    pub const ALL: [MachineState; 8] = [
        MachineState::Instantiated,
        MachineState::InitializationMode,
        MachineState::StepComplete,
        MachineState::StepFailed,
        MachineState::Terminated,
        MachineState::Error,
        MachineState::EventMode,
        MachineState::ContinuousTimeMode,
    ];

    /// Whether the state belongs to `interface` (a snapshot must be consistent).
    pub fn belongs_to(self, interface: Interface) -> bool {
        use MachineState::*;
        match self {
            StepComplete | StepFailed => interface == Interface::CoSimulation,
            EventMode | ContinuousTimeMode => interface == Interface::ModelExchange,
            _ => true,
        }
    }

    /// Whether the run has started (initialization is over).
    pub fn is_running_or_ended(self) -> bool {
        !matches!(
            self,
            MachineState::Instantiated | MachineState::InitializationMode
        )
    }
}

pub struct Instance<M: Model> {
    pub logger: Logger,
    pub interface: Interface,
    pub state: State<M>,
    /// The FMU states the host took of this instance (freed with it).
    pub fmu_states: FmuStates<M>,
    /// What each get and set checks of a variable, taken from the table once.
    access: Box<[Access]>,
}

impl<M: Model> Instance<M> {
    pub fn new(logger: Logger, interface: Interface) -> Self {
        Instance {
            logger,
            interface,
            state: State::start(interface),
            fmu_states: FmuStates::default(),
            access: Access::table(M::INFO.variables),
        }
    }

    /// An error unless the instance was created for `interface`.
    pub fn require(&self, function: &str, interface: Interface) -> Result<(), Status> {
        if self.interface == interface {
            Ok(())
        } else {
            Err(self.fail(
                Status::Error,
                &format!(
                    "{function}: illegal call sequence: not a function of {:?}",
                    self.interface
                ),
            ))
        }
    }

    pub fn machine(&self) -> MachineState {
        self.state.machine
    }

    /// Logs `message` with `status` and returns the status.
    pub fn fail(&self, status: Status, message: &str) -> Status {
        self.logger.status(status, message);
        status
    }

    /// An error with "illegal call sequence" unless the call is allowed now.
    #[inline]
    pub fn check_state(&self, function: &str, mask: Mask) -> Result<(), Status> {
        if self.state.machine as u8 & mask != 0 {
            Ok(())
        } else {
            Err(self.illegal_call(function))
        }
    }

    #[cold]
    fn illegal_call(&self, function: &str) -> Status {
        self.fail(
            Status::Error,
            &format!(
                "{function}: illegal call sequence: not allowed in state {:?}",
                self.state.machine
            ),
        )
    }

    #[inline]
    pub fn log_call(&self, text: impl FnOnce() -> String) {
        if self.logger.is_enabled(Category::Calls) {
            self.logger.log(Status::Ok, Category::Calls, &text());
        }
    }

    /// After a panic was caught in a call: the instance may be inconsistent.
    pub fn poison(&mut self, function: &str, reason: &str) {
        self.state.machine = MachineState::Error;
        self.logger.error(&format!(
            "{function}: internal error ({reason}); the instance is now in the error state, \
             only a reset, restoring an FMU state or freeing the instance can follow"
        ));
    }

    pub fn set_debug_logging(&mut self, function: &str, on: bool, categories: &[&str]) -> Status {
        match self.logger.set_categories(on, categories) {
            Ok(()) => Status::Ok,
            Err(e) => self.fail(Status::Error, &format!("{function}: {e}")),
        }
    }

    /// Records the experiment (FMI 2.0: fmi2SetupExperiment).
    pub fn setup_experiment(&mut self, function: &str, experiment: Experiment) -> Status {
        let Experiment {
            start_time: start,
            stop_time: stop,
            ..
        } = experiment;
        if !start.is_finite() {
            return self.fail(
                Status::Error,
                &format!("{function}: startTime {} is not a finite number", g(start)),
            );
        }
        if let Some(stop) = stop {
            let why = if stop.is_nan() {
                Some("is not a number".to_owned())
            } else if stop < start {
                Some(format!("is before startTime {}", g(start)))
            } else {
                None
            };
            if let Some(why) = why {
                return self.fail(
                    Status::Error,
                    &format!("{function}: stopTime {} {why}", g(stop)),
                );
            }
        }
        self.state.experiment = experiment;
        self.state.clock = Clock::starting_at(start);
        self.state.last_successful_time = start;
        Status::Ok
    }

    pub fn enter_initialization(&mut self) -> Status {
        self.state.machine = MachineState::InitializationMode;
        Status::Ok
    }

    pub fn exit_initialization(&mut self, function: &str) -> Status {
        let running = self.running_state();
        let state = &mut self.state;
        self.logger.take_warning();
        match state
            .model
            .exit_initialization(&mut state.values, &state.experiment, &self.logger)
        {
            Ok(()) => {
                if let Err(why) = state.model.calculate(&mut state.values) {
                    return self.fail(Status::Error, &format!("{function}: {why}"));
                }
                state.dirty = false;
                state.machine = running;
                if self.logger.take_warning() {
                    Status::Warning
                } else {
                    Status::Ok
                }
            }
            Err(e) => self.fail(Status::Error, &format!("{function}: {}", e.0)),
        }
    }

    /// The state after initialization.
    fn running_state(&self) -> MachineState {
        match self.interface {
            Interface::CoSimulation => MachineState::StepComplete,
            Interface::ModelExchange => MachineState::EventMode,
        }
    }

    pub fn terminate(&mut self) -> Status {
        self.state.machine = MachineState::Terminated;
        Status::Ok
    }

    /// Reset: every value back to its start value, the model as new; logging settings stay.
    pub fn reset(&mut self) -> Status {
        self.state = State::start(self.interface);
        Status::Ok
    }

    /// Looks up each value reference; an unknown one or one of another type is an
    /// error. Says whether one of them is calculated.
    fn resolve(&self, function: &str, vrs: &[u32], ty: ValueType) -> Result<bool, Status> {
        let mut calculated = false;
        for &vr in vrs {
            match self.access.get(vr as usize) {
                Some(access) if access.ty == ty => calculated |= access.calculated,
                _ => return Err(self.unresolved(function, vr, ty)),
            }
        }
        Ok(calculated)
    }

    #[cold]
    fn unresolved(&self, function: &str, vr: u32, ty: ValueType) -> Status {
        let variables = M::INFO.variables;
        let message = match variables.get(vr as usize) {
            None => format!(
                "{function}: unknown value reference {vr} (the model has {} variables)",
                variables.len()
            ),
            Some(v) => format!(
                "{function}: variable {} (value reference {vr}) is of type {}, not {}",
                v.name,
                v.value_type().name(),
                ty.name()
            ),
        };
        self.fail(Status::Error, &message)
    }

    /// Why a getter of `vrs` must not answer OK: the first calculated value among them that is
    /// not a finite number (finite inputs can still overflow the model: u = 1e308 makes the
    /// accelerations infinite), with the inputs that drove it. Parameters keep their own values
    /// (u_sat = INF means no limit).
    #[cold]
    fn non_finite(&self, vrs: &[u32]) -> Option<String> {
        let finite = |vr: u32| self.state.values.get(vr as usize).is_finite();
        if vrs
            .iter()
            .all(|&vr| !self.access[vr as usize].calculated || finite(vr))
        {
            None
        } else {
            self.why_not_finite(vrs)
        }
    }

    #[cold]
    fn why_not_finite(&self, vrs: &[u32]) -> Option<String> {
        let variables = M::INFO.variables;
        let (name, x) = vrs.iter().find_map(|&vr| {
            let v = &variables[vr as usize];
            let x = match self.state.values.get(vr as usize) {
                Value::Float64(x) => x,
                Value::Float32(x) => f64::from(x),
                _ => return None,
            };
            (!v.has_start() && !x.is_finite()).then_some((v.name, x))
        })?;
        let inputs: Vec<String> = variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Input)
            .filter_map(|(i, v)| match self.state.values.get(i) {
                Value::Float64(x) => Some(format!("{} = {}", v.name, g(x))),
                _ => None,
            })
            .collect();
        Some(format!(
            "{name} = {} is not a finite number: the inputs ({}) or the state are beyond what the \
             model can compute in double precision",
            g(x),
            if inputs.is_empty() {
                "none".to_string()
            } else {
                inputs.join(", ")
            }
        ))
    }

    /// Recomputes every calculated value if stale; an error with the model's reason if it cannot.
    fn refresh(&mut self, function: &str) -> Result<(), Status> {
        self.refresh_for(function, None)
    }

    /// Brings the calculated values up to date if stale: all of them, or at
    /// least those among `vrs` (the model may leave others stale, and then they
    /// stay due for the next read).
    fn refresh_for(&mut self, function: &str, vrs: Option<&[u32]>) -> Result<(), Status> {
        if self.state.dirty {
            let state = &mut self.state;
            let result = match vrs {
                None => state.model.calculate(&mut state.values).map(|()| true),
                Some(vrs) => state.model.calculate_some(&mut state.values, vrs),
            };
            match result {
                Ok(all) => state.dirty = !all,
                Err(why) => {
                    return Err(self.fail(
                        Status::Error,
                        &format!("{function}: the calculated values cannot be computed: {why}"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Reads the variables `vrs` of type `ty`, each converted by `convert`.
    pub fn get<T>(
        &mut self,
        function: &str,
        ty: ValueType,
        vrs: &[u32],
        out: &mut [T],
        convert: impl Fn(Value) -> T,
    ) -> Status {
        // Stored values (parameters, inputs) stay readable while invalid
        // parameters keep the calculated ones from being computed.
        let calculated = match self.resolve(function, vrs, ty) {
            Ok(calculated) => calculated,
            Err(status) => return status,
        };
        if calculated && let Err(status) = self.refresh_for(function, Some(vrs)) {
            return status;
        }
        // One pass copies the values and sees whether each is finite; the
        // rare case of one that is not looks again at which (a parameter may be INF).
        let mut finite = true;
        for (slot, &vr) in out.iter_mut().zip(vrs) {
            let value = self.state.values.get(vr as usize);
            finite &= value.is_finite();
            *slot = convert(value);
        }
        if calculated
            && !finite
            && let Some(message) = self.non_finite(vrs)
        {
            return self.fail(Status::Error, &format!("{function}: {message}"));
        }
        Status::Ok
    }

    /// Writes `value_at(i)` to `vrs[i]`: all of them, or none if one is refused.
    /// The front end converts its C values to the type `ty` stands for.
    pub fn set(
        &mut self,
        function: &str,
        ty: ValueType,
        vrs: &[u32],
        value_at: impl Fn(usize) -> Value,
    ) -> Status {
        if let Err(status) = self.resolve(function, vrs, ty) {
            return status;
        }
        let machine = self.state.machine;
        for (i, &vr) in vrs.iter().enumerate() {
            let value = value_at(i);
            let access = &self.access[vr as usize];
            if access.admits(&self.state.model, vr as usize, machine, value) {
                continue;
            }
            let v = &M::INFO.variables[vr as usize];
            if let Err(why) = settable(machine, v) {
                return self.fail(
                    Status::Error,
                    &format!("{function}: cannot set {}: {why}", v.name),
                );
            }
            if let Err(why) = check_value(&self.state.model, v, vr as usize, value) {
                return self.fail(
                    Status::Error,
                    &format!(
                        "{function}: invalid value for {}: {why}; nothing was set",
                        v.name
                    ),
                );
            }
        }
        for (i, &vr) in vrs.iter().enumerate() {
            self.state.values.set(vr as usize, value_at(i));
        }
        self.state.dirty = true;
        Status::Ok
    }

    pub fn do_step(&mut self, function: &str, t: f64, h: f64) -> Status {
        if !t.is_finite() || !h.is_finite() || h <= 0.0 {
            return self.fail(
                Status::Error,
                &format!(
                    "{function}: the communication step size must be positive and finite \
                     (currentCommunicationPoint = {}, communicationStepSize = {})",
                    g(t),
                    g(h)
                ),
            );
        }
        if t + h == t {
            return self.fail(
                Status::Error,
                &format!(
                    "{function}: communicationStepSize {} is below the resolution of the time {}",
                    g(h),
                    g(t)
                ),
            );
        }
        if let Err(why) = self.check_communication_point(t, h) {
            return self.fail(Status::Error, &format!("{function}: {why}"));
        }
        let state = &mut self.state;
        // Values a getter has just brought up to date are those of these inputs.
        if M::STEP_USES_CALCULATED
            && state.dirty
            && let Err(why) = state.model.calculate(&mut state.values)
        {
            return self.fail(Status::Error, &format!("{function}: {why}"));
        }
        self.logger.take_warning();
        // The model integrates in the time elapsed since the start (the models are
        // autonomous): the same numbers at every start time.
        let elapsed = state.clock.elapsed();
        match state
            .model
            .do_step(&mut state.values, elapsed, h, &self.logger)
        {
            Ok(()) => {
                state.clock = state.clock.after(h);
                state.last_successful_time = t + h;
                state.dirty = true;
                if self.logger.take_warning() {
                    Status::Warning
                } else {
                    Status::Ok
                }
            }
            Err(StepError::Discard(why)) => {
                state.machine = MachineState::StepFailed;
                state.last_successful_time = t;
                state.dirty = true;
                self.fail(
                    Status::Discard,
                    &format!("{function} from t = {} with h = {}: {why}", g(t), g(h)),
                )
            }
            Err(StepError::Error(why)) => {
                state.machine = MachineState::Error;
                self.fail(
                    Status::Error,
                    &format!("{function} from t = {} with h = {}: {why}", g(t), g(h)),
                )
            }
        }
    }

    /// The master must continue where the last step ended (no gaps, no repeats) and not
    /// step past the stopTime; the reason, with the times, if it does not.
    fn check_communication_point(&self, t: f64, h: f64) -> Result<(), String> {
        let now = self.state.clock.now();
        // The master's point is the instance's time (a master computing t = start + n h
        // lands within ulps of it) or the master's own last point plus its step (t += h,
        // which at a large time drifts from the exact sum by up to half an ulp per step).
        let master_next = self.state.last_successful_time;
        let off = |reference: f64| (t - reference).abs() > Clock::slack(t, reference, h);
        if off(now) && off(master_next) {
            return Err(format!(
                "currentCommunicationPoint {} is not the current time {} of the instance: it \
                 is {} s away, more than the {} s that count as the same point for a step of \
                 {} (restore an FMU state to go back in time)",
                g(t),
                g(now),
                g(t - now),
                g(Clock::slack(t, now, h)),
                g(h)
            ));
        }
        if let Some(stop) = self.state.experiment.stop_time {
            let end = self.state.clock.after(h).now();
            if end > stop + Clock::slack(end, stop, h) {
                return Err(format!(
                    "the step from {} to {} goes beyond the stopTime {} of the experiment",
                    g(now),
                    g(end),
                    g(stop)
                ));
            }
        }
        Ok(())
    }

    /// A transition that only moves the state machine (Model Exchange mode changes).
    pub fn set_machine(&mut self, machine: MachineState) -> Status {
        self.state.machine = machine;
        Status::Ok
    }

    /// Model Exchange: an event update.
    pub fn update_discrete_states(&mut self) -> crate::model::EventUpdate {
        let state = &mut self.state;
        let update = state.model.update_discrete_states(&mut state.values);
        // Calculated values follow the states; an update that changed none leaves them valid.
        if update.values_of_continuous_states_changed {
            state.dirty = true;
        }
        update
    }

    /// Model Exchange: the integrator completed a step; whether an event update is needed.
    pub fn completed_integrator_step(&mut self) -> bool {
        self.state.model.step_event(&self.state.values)
    }

    pub fn set_time(&mut self, function: &str, time: f64) -> Status {
        if !time.is_finite() {
            return self.fail(
                Status::Error,
                &format!("{function}: time {} is not finite", g(time)),
            );
        }
        self.state.clock = self.state.clock.at(time);
        self.state.dirty = true;
        Status::Ok
    }

    /// An error unless the array length argument `what` = `n` equals
    /// `expected`; `why` says where `expected` comes from.
    pub fn same_length(
        &self,
        function: &str,
        what: &str,
        n: usize,
        expected: usize,
        why: &str,
    ) -> Result<(), Status> {
        if n == expected {
            return Ok(());
        }
        Err(self.fail(
            Status::Error,
            &format!("{function}: {what} = {n}, expected {expected} ({why})"),
        ))
    }

    /// Checks the length of a state-sized array argument.
    fn check_states_len(&self, function: &str, n: usize) -> Result<(), Status> {
        let states = M::INFO.states().count();
        self.same_length(function, "nx", n, states, "the model's continuous states")
    }

    pub fn set_continuous_states(&mut self, function: &str, x: &[f64]) -> Status {
        if let Err(status) = self.check_states_len(function, x.len()) {
            return status;
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return self.fail(
                Status::Error,
                &format!(
                    "{function}: x[{i}] = {} is not a finite number; nothing was set",
                    g(x[i])
                ),
            );
        }
        self.state.model.set_continuous_states(x);
        self.state.dirty = true;
        Status::Ok
    }

    /// Reads the states (`derivatives = false`) or their derivatives.
    pub fn get_states(&mut self, function: &str, out: &mut [f64], derivatives: bool) -> Status {
        if let Err(status) = self.check_states_len(function, out.len()) {
            return status;
        }
        if let Err(status) = self.refresh(function) {
            return status;
        }
        for (slot, (state, derivative)) in out.iter_mut().zip(M::INFO.states()) {
            let index = if derivatives { derivative } else { state };
            *slot = self.state.values.real(index);
        }
        Status::Ok
    }

    pub fn get_nominals(&mut self, function: &str, out: &mut [f64]) -> Status {
        if let Err(status) = self.check_states_len(function, out.len()) {
            return status;
        }
        out.fill(1.0);
        Status::Ok
    }

    /// Event indicators: a model declares none (the tables have no indicators).
    pub fn get_event_indicators(&mut self, function: &str, n: usize) -> Status {
        match self.same_length(function, "ni", n, 0, "the model has no event indicators") {
            Ok(()) => Status::Ok,
            Err(status) => status,
        }
    }

    /// A product of J = d(unknowns)/d(knowns), from [`Model::partials`], with the
    /// seed: `out = J seed` (directional; the seed is sized by the knowns) or
    /// `out = J^T seed` (adjoint, FMI 3.0; sized by the unknowns). The product is
    /// done here, once for every model and front end.
    pub fn derivative(
        &mut self,
        function: &str,
        product: Product,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        out: &mut [f64],
    ) -> Status {
        let adjoint = product == Product::Adjoint;
        let seeded = if adjoint { unknowns } else { knowns };
        if let Err(status) = self.check_seed(function, unknowns, knowns, seeded, seed) {
            return status;
        }
        let jacobian = match self.jacobian(function, unknowns, knowns) {
            Ok(jacobian) => jacobian,
            Err(status) => return status,
        };
        let n = knowns.len();
        for (k, slot) in out.iter_mut().enumerate() {
            let mut sum = 0.0;
            for (l, s) in seed.iter().enumerate() {
                // J[i][j] at i * n + j: row k of J, or column k.
                let entry = if adjoint {
                    jacobian[l * n + k]
                } else {
                    jacobian[k * n + l]
                };
                sum += entry * s;
            }
            *slot = sum;
        }
        Status::Ok
    }

    /// Refuses a non-finite seed entry (it would come back as a NaN derivative behind an
    /// OK status), after checking the value references so an unknown one is named first.
    fn check_seed(
        &mut self,
        function: &str,
        unknowns: &[u32],
        knowns: &[u32],
        seeded: &[u32],
        seed: &[f64],
    ) -> Result<(), Status> {
        for vrs in [unknowns, knowns] {
            self.resolve(function, vrs, ValueType::Real)?;
        }
        match seeded.iter().zip(seed).find(|(_, s)| !s.is_finite()) {
            Some((&vr, s)) => Err(self.fail(
                Status::Error,
                &format!(
                    "{function}: the seed of {} is {}: a directional derivative needs a finite \
                     seed vector",
                    M::INFO.variables[vr as usize].name,
                    g(*s)
                ),
            )),
            None => Ok(()),
        }
    }

    /// J = d(unknowns)/d(knowns), row-major, from [`Model::partials`] at the current values.
    fn jacobian(
        &mut self,
        function: &str,
        unknowns: &[u32],
        knowns: &[u32],
    ) -> Result<Vec<f64>, Status> {
        for vrs in [unknowns, knowns] {
            self.resolve(function, vrs, ValueType::Real)?;
        }
        self.refresh(function)?;
        let unknowns: Vec<usize> = unknowns.iter().map(|&vr| vr as usize).collect();
        let knowns: Vec<usize> = knowns.iter().map(|&vr| vr as usize).collect();
        let mut jacobian = vec![0.0; unknowns.len() * knowns.len()];
        let mut partials = Partials::new(&unknowns, &knowns, &mut jacobian);
        self.state
            .model
            .partials(&self.state.values, &mut partials)
            .map_err(|why| self.fail(Status::Error, &format!("{function}: {why}")))?;
        Ok(jacobian)
    }

    pub fn last_successful_time(&self) -> f64 {
        self.state.last_successful_time
    }

    pub fn terminated(&self) -> bool {
        self.state.terminated
    }
}
