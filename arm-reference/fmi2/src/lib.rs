//! The binary of `ArmReference.fmu`: every FMI 2.0 function, for the model of `arm-reference`.
//!
//! In a cdylib-only crate, like the other FMUs, so the model crate links as a
//! plain library without the exported symbols.

fmi2_export::export_fmi2!(arm_reference::ArmReference);
