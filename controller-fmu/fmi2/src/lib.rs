//! The binary of `StateFeedbackController.fmu`: every FMI 2.0 function, for the model of `controller-fmu`.
//!
//! The exported symbols have the standard's names, so they live in this
//! cdylib-only crate: the model crate can be linked as a library (by the
//! packer, tests, other hosts) without bringing them along, and two models
//! can share one process as Rust libraries.

fmi2_export::export_fmi2!(state_feedback_controller::Controller);
