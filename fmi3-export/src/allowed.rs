//! The machine states in which each FMI 3.0 function may be called (standard,
//! section 2.3, each state's "Allowed Function Calls", and sections 3.2 and 4.2). The
//! core's StepComplete is FMI 3.0's Step Mode, StepFailed the state after a
//! discarded step. Configuration, Reconfiguration, Clock Activation and
//! Intermediate Update Mode are never entered: the FMUs have no structural
//! parameters, no clocks and no intermediate updates.

use fmu_core::MachineState::*;
pub use fmu_core::Mask;

const ANY: Mask = Instantiated as u8
    | InitializationMode as u8
    | StepComplete as u8
    | StepFailed as u8
    | EventMode as u8
    | ContinuousTimeMode as u8
    | Terminated as u8
    | Error as u8;
pub const SET_DEBUG_LOGGING: Mask = ANY;
pub const ENTER_INITIALIZATION: Mask = Instantiated as u8;
pub const EXIT_INITIALIZATION: Mask = InitializationMode as u8;
pub const ENTER_EVENT_MODE: Mask = ContinuousTimeMode as u8 | StepComplete as u8;
pub const TERMINATE: Mask =
    ContinuousTimeMode as u8 | StepComplete as u8 | StepFailed as u8 | EventMode as u8;
pub const RESET: Mask = ANY;
/// Not in Instantiated: the standard lists no getter there (nothing is computed yet).
pub const GET: Mask = InitializationMode as u8
    | EventMode as u8
    | ContinuousTimeMode as u8
    | StepComplete as u8
    | StepFailed as u8
    | Terminated as u8;
/// Which variables may be set in which of these states is decided per variable (core). Not in
/// Terminated: the standard lists only getters there.
pub const SET: Mask = Instantiated as u8
    | InitializationMode as u8
    | EventMode as u8
    | ContinuousTimeMode as u8
    | StepComplete as u8;
/// The setters of discrete types: as SET but not in Continuous-Time Mode.
pub const SET_DISCRETE: Mask = SET & !(ContinuousTimeMode as u8);
pub const VARIABLE_DEPENDENCIES: Mask = ANY;
pub const FMU_STATE: Mask = ANY;
pub const DERIVATIVES: Mask = InitializationMode as u8
    | StepComplete as u8
    | EventMode as u8
    | ContinuousTimeMode as u8
    | Terminated as u8;
pub const ENTER_CONFIGURATION_MODE: Mask =
    Instantiated as u8 | StepComplete as u8 | EventMode as u8;
/// Configuration Mode is never entered.
pub const EXIT_CONFIGURATION_MODE: Mask = 0;
pub const CLOCKS: Mask = ANY;
pub const EVALUATE_DISCRETE_STATES: Mask = EventMode as u8 | ContinuousTimeMode as u8;
pub const UPDATE_DISCRETE_STATES: Mask = EventMode as u8;
// Model Exchange.
pub const ENTER_CONTINUOUS_TIME_MODE: Mask = EventMode as u8;
pub const COMPLETED_INTEGRATOR_STEP: Mask = ContinuousTimeMode as u8;
pub const SET_TIME: Mask = EventMode as u8 | ContinuousTimeMode as u8;
pub const SET_CONTINUOUS_STATES: Mask = ContinuousTimeMode as u8;
pub const GET_CONTINUOUS_STATES: Mask =
    InitializationMode as u8 | EventMode as u8 | ContinuousTimeMode as u8 | Terminated as u8;
pub const GET_DERIVATIVES: Mask = GET_CONTINUOUS_STATES;
pub const GET_EVENT_INDICATORS: Mask = GET_CONTINUOUS_STATES;
pub const GET_NOMINALS: Mask = GET_CONTINUOUS_STATES;
pub const GET_NUMBER_OF: Mask = ANY;
// Co-Simulation.
/// Step Mode follows fmi3ExitInitializationMode directly (hasEventMode = false).
pub const ENTER_STEP_MODE: Mask = EventMode as u8;
pub const GET_OUTPUT_DERIVATIVES: Mask = StepComplete as u8 | StepFailed as u8 | Terminated as u8;
pub const DO_STEP: Mask = StepComplete as u8;
// Scheduled Execution (never instantiated).
pub const ACTIVATE_MODEL_PARTITION: Mask = 0;
