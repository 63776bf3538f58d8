//! The binary of `dist/fmi3/StateFeedbackController.fmu`: every FMI 3.0 function, for the model of `controller-fmu`.
//!
//! A library of its own, next to the FMI 2.0 binary (`../fmi2`): the two
//! standards' symbols never share one binary, and the model crate is linked
//! into each as a plain Rust library.

fmi3_export::export_fmi3!(state_feedback_controller::Controller);
