//! Test support shared by the front ends' tests (never called across the C ABI):
//! [`Panicking`], a model that panics on purpose.

use std::sync::OnceLock;

use model_description::{Causality::*, ModelInfo, Variability::*, Variable, units};

use crate::{Experiment, Logger, Model, ModelError, StepError, Values};

const VARIABLES: &[Variable] = &[
    Variable::real(&units::DIMENSIONLESS, Input, Continuous)
        .start(0.0)
        .named("panic_at_step"),
    Variable::real(&units::DIMENSIONLESS, Output, Continuous).named("y"),
];

pub const INFO: ModelInfo = ModelInfo {
    description: "panics in a step when panic_at_step != 0",
    ..ModelInfo::new("Panicking", VARIABLES)
};

/// A model whose step panics while its input `panic_at_step` is not 0: what the
/// front ends' panic guards are tested with.
#[derive(Clone)]
pub struct Panicking {
    steps: f64,
}

/// The instantiation token once computed ([`Model::token`]).
static TOKEN: OnceLock<String> = OnceLock::new();

impl Model for Panicking {
    const INFO: &'static ModelInfo = &INFO;
    const TOKEN: &'static OnceLock<String> = &TOKEN;
    type Saved = f64;

    fn new(_: &Values) -> Self {
        Panicking { steps: 0.0 }
    }

    fn calculate(&mut self, values: &mut Values) -> Result<(), String> {
        values.set_real(1usize, self.steps);
        Ok(())
    }

    fn exit_initialization(
        &mut self,
        _: &mut Values,
        _: &Experiment,
        _: &Logger,
    ) -> Result<(), ModelError> {
        Ok(())
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        _: f64,
        _: f64,
        _: &Logger,
    ) -> Result<(), StepError> {
        if values.real(0usize) != 0.0 {
            panic!("deliberate panic in the model");
        }
        self.steps += 1.0;
        Ok(())
    }

    fn save(&self) -> f64 {
        self.steps
    }

    fn restore(&mut self, steps: f64, _: &Values) -> Result<(), String> {
        self.steps = steps;
        Ok(())
    }
}
