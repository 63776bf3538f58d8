//! The FMI 2.0 front end of the FMU core (Co-Simulation and Model Exchange),
//! written once for every model.
//!
//! A model implements [`fmu_core::Model`]; `export_fmi2!(MyModel)` in its
//! cdylib crate exports every `fmi2*` function of both interfaces. Each
//! function is declared once, in [`functions`]: that list generates the
//! generic functions of [`c_api`], the function table [`Functions`] of a Rust
//! host, and the exports. A model without Model Exchange
//! (`capabilities.model_exchange = false`) refuses to be instantiated for it.
//!
//! Guarantees, for every model (the checks themselves live in the core):
//! - no global mutable state: each `fmi2Component` is a boxed
//!   [`fmu_core::Instance`]; any number of instances live side by side;
//! - the FMI 2.0 call sequence is enforced: a call in the wrong state returns
//!   fmi2Error and logs why (see [`allowed`]);
//! - NULL pointers, unknown value references and wrong types give fmi2Error
//!   with a message; nvr = 0 is a no-op;
//! - no panic unwinds into the host: each call runs in `catch_unwind`, and a
//!   caught panic puts the instance in the error state;
//! - messages are formatted in Rust and passed to the logger with `%`
//!   escaped; fmi2Error/fmi2Fatal messages are always logged, the other
//!   categories follow fmi2SetDebugLogging;
//! - a rejected call changes nothing: values are checked before any is stored.
//!
//! The exported symbols carry the standard's names (`fmi2DoStep`, ...), so a
//! binary may link at most one model crate with its exports: a Rust host that
//! runs two models in one process takes [`Functions::of`] for each.

pub mod allowed;
pub mod boundary;
pub mod ffi;
mod functions;

pub use fmu_core;
pub use fmu_core::{Logger, Model, ModelError, StepError, Values};
pub use functions::{Functions, c_api};
pub use model_description;
