//! The binary of `dist/fmi3/ArmReference.fmu`: every FMI 3.0 function, for the model of `arm-reference`.
//!
//! A library of its own, next to the FMI 2.0 binary (`../fmi2`), like the other FMUs.

fmi3_export::export_fmi3!(arm_reference::ArmReference);
