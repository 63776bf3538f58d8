//! The FMI 3.0 front end of the FMU core (Co-Simulation and Model Exchange),
//! written once for every model.
//!
//! A model implements [`fmu_core::Model`]; `export_fmi3!(MyModel)` in its
//! cdylib crate exports every `fmi3*` function. Each function is declared
//! once, in [`functions`]: that list generates the generic functions of
//! [`c_api`], the function table [`Functions`] of a Rust host, and the
//! exports. The FMI 3.0 binary of a model is its own shared library, next to
//! the FMI 2.0 one: the symbols of the two standards never meet in one binary.
//!
//! What this front end adds to the core, all of it FMI 3.0 specific:
//! - the independent variable `time`, which FMI 3.0 requires and the tables
//!   do not declare: value reference [`model_description::ModelInfo::time_value_reference`],
//!   read with fmi3GetFloat64, never set;
//! - the FMI 3.0 types: Float64 (the tables' Reals), Int32 (Integers), Int64
//!   (Enumerations, as FMI 3.0 accesses them), Boolean; the getters and
//!   setters of the other types accept nvr = 0 and refuse any value reference;
//! - fmi3GetAdjointDerivative (the core's transposed product of the model's partials);
//! - refusals with the capability flag named: Configuration Mode (no
//!   structural parameters), event mode in Co-Simulation (hasEventMode =
//!   false), clocks, Scheduled Execution, intermediate updates, output
//!   derivatives, per-element dependencies.
//!
//! The other guarantees are the core's and the same as for FMI 2.0: no global
//! mutable state, the call sequence enforced (see [`allowed`]), NULL pointers
//! and wrong value references refused with a message, no panic unwinding into
//! the host, a rejected call changing nothing.

pub mod allowed;
pub mod boundary;
pub mod ffi;
mod functions;

pub use fmu_core;
pub use fmu_core::{Logger, Model, ModelError, StepError, Values};
pub use functions::{Functions, c_api};
pub use model_description;
