//! What may be set: a variable in the current machine state, and a value
//! against its variable's table (range, enumeration items, the model's own
//! check of Reals). A rejected set changes nothing.

// Numbers in messages: shortest round-trip digits, as in modelDescription.xml.
use model_description::format_real as g;
use model_description::{Causality, Initial, Kind, Variability, Variable};

use crate::instance::MachineState;
use crate::model::Model;
use crate::values::Value;

/// Whether the variable may be set in the machine state `machine` (FMI 2.0, 3.2.3 and 4.2.4).
pub(crate) fn settable(machine: MachineState, v: &Variable) -> Result<(), &'static str> {
    if machine == MachineState::ContinuousTimeMode
        && !(v.causality == Causality::Input && v.variability == Variability::Continuous)
    {
        return Err("only continuous inputs can be set in continuous-time mode");
    }
    let initial_set = matches!(
        v.effective_initial(),
        Some(Initial::Exact | Initial::Approx)
    );
    match (v.causality, v.variability) {
        (Causality::CalculatedParameter | Causality::Output | Causality::Local, _)
            if !initial_set =>
        {
            Err("it is calculated by the model")
        }
        (Causality::Independent, _) => Err("it is the independent variable"),
        (_, Variability::Constant) => Err("it is a constant"),
        (Causality::Input, _) => Ok(()),
        _ => match machine {
            MachineState::Instantiated | MachineState::InitializationMode => Ok(()),
            _ if v.variability == Variability::Tunable => Ok(()),
            _ => Err("it is a fixed parameter and initialization is over"),
        },
    }
}

/// Whether `value` may be stored in `v` (value reference `vr`): the table's
/// range or enumeration items, and the model's own check of Reals.
pub(crate) fn check_value<M: Model>(
    model: &M,
    v: &Variable,
    vr: usize,
    value: Value,
) -> Result<(), String> {
    match (v.kind, value) {
        (Kind::Real { min, max, .. }, Value::Float64(value)) => {
            model.check_real(vr, value)?;
            if let Some(min) = min
                && value < min
            {
                return Err(format!("{} is below the minimum {}", g(value), g(min)));
            }
            if let Some(max) = max
                && value > max
            {
                return Err(format!("{} is above the maximum {}", g(value), g(max)));
            }
            Ok(())
        }
        (Kind::Integer { min, max, .. }, Value::Int32(value)) => {
            if min.is_some_and(|m| value < m) || max.is_some_and(|m| value > m) {
                Err(format!("{value} is outside [{min:?}, {max:?}]"))
            } else {
                Ok(())
            }
        }
        (Kind::Enumeration { declared_type, .. }, Value::Int32(value)) => {
            match declared_type.item(value) {
                Some(_) => Ok(()),
                None => {
                    let items: Vec<String> = declared_type
                        .items
                        .iter()
                        .map(|i| format!("{} = {}", i.value, i.name))
                        .collect();
                    Err(format!(
                        "{value} is not an item of {} ({})",
                        declared_type.name,
                        items.join(", ")
                    ))
                }
            }
        }
        (Kind::Boolean { .. }, Value::Boolean(_)) => Ok(()),
        (_, value) => Err(format!("{value:?} is not of the variable's type")),
    }
}
