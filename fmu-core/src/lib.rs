//! The FMI-version-neutral core of every FMU of the workspace.
//!
//! A model implements the safe [`Model`] trait on typed [`Values`]; an
//! [`Instance`] wraps it in the call-sequence state machine, checks every
//! argument and value before anything is stored (a rejected call changes
//! nothing), brings calculated values up to date lazily, snapshots and
//! serializes FMU states ([`snapshot`]), computes directional derivatives from
//! the model's [`Model::partials`], and logs through a version-neutral
//! [`Logger`]. A front end per FMI standard (`fmi2-export` for FMI 2.0) turns
//! C pointers into slices, maps [`Status`] to its C status, catches panics at
//! every export, and declares which machine states each of its functions is
//! allowed in. Nothing here is specific to a model or to one standard's C types.

pub mod boundary;
mod checks;
pub mod clock;
pub mod fmu_states;
mod function_list;
pub mod instance;
pub mod logging;
pub mod model;
pub mod snapshot;
#[doc(hidden)]
pub mod testing;
pub mod values;

pub use clock::Clock;
pub use fmu_states::Handle;
pub use instance::{Instance, Interface, MachineState, Mask, Product};
pub use logging::{Category, LogSink, Logger, NoSink, Status};
pub use model::{EventUpdate, Experiment, Model, ModelError, Partials, StepError};
pub use model_description;
pub use snapshot::State;
pub use values::{Value, Values};
