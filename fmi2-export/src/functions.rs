//! Every FMI 2.0 function, declared once.
//!
//! The list below is the single declaration of each function: its C
//! signature and its body. The functions FMI 2.0 and FMI 3.0 share are written
//! once for both, in [`fmu_core::function_list!`], which adds them to the list
//! in this standard's names and C types and turns the list into
//! - [`crate::c_api`]: each function as `extern "C"`, generic over the model
//!   (what a Rust host that runs several models in one process calls);
//! - [`crate::Functions`]: the table of those function pointers for one model;
//! - [`crate::export_fmi2!`]: the `#[no_mangle]` exports of a cdylib for one
//!   model, each forwarding to the `c_api` function.
//!
//! Each body converts the C pointers in a small `unsafe` block (the FMI 2.0
//! argument contract makes them valid or NULL) and calls safe code:
//! [`guarded`] runs it on the instance inside `catch_unwind` after checking
//! the call sequence, so no panic ever unwinds into the host.

use std::ffi::c_char;
use std::panic::catch_unwind;

use fmu_core::{Experiment, Interface, MachineState, Product, Status, Value};
use model_description::ValueType;

use crate::allowed;
use crate::boundary::*;
use crate::ffi::*;

/// The list with the getters and setters of the types the tables use written one
/// line each: name, C type, [allowed states,] the table's value type, and the
/// conversion from the core's value (getters) or to it (setters).
macro_rules! fmi2_list {
    ($d:tt
        getters { $( $get:ident($get_ty:ty) $get_type:ident $read:expr; )* }
        setters { $( $set:ident($set_ty:ty) $set_mask:ident $set_type:ident $write:expr; )* }
        types $types:tt
        $($list:tt)*
    ) => {
        fmu_core::function_list! { $d "2.0" fmi2 fmi2_export export_fmi2 fmi2_exports;
            types $types
            $(
                fn $get(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    value: *mut $get_ty,
                ) -> fmi2Status {
                    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `nvr` elements.
                    let (inst, vrs, out) =
                        unsafe { (instance::<M>(c), slice(vr, nvr), slice_mut(value, nvr)) };
                    guarded(inst, F, allowed::GET, |inst| {
                        let (vrs, out) = (need(inst, F, "vr", vrs)?, need(inst, F, "value", out)?);
                        Ok(inst.get(F, ValueType::$get_type, vrs, out, $read))
                    })
                }
            )*
            $(
                fn $set(
                    c: fmi2Component,
                    vr: *const fmi2ValueReference,
                    nvr: usize,
                    value: *const $set_ty,
                ) -> fmi2Status {
                    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `nvr` elements.
                    let (inst, vrs, values) =
                        unsafe { (instance::<M>(c), slice(vr, nvr), slice(value, nvr)) };
                    guarded(inst, F, allowed::$set_mask, |inst| {
                        let (vrs, values) =
                            (need(inst, F, "vr", vrs)?, need(inst, F, "value", values)?);
                        Ok(inst.set(F, ValueType::$set_type, vrs, |i| ($write)(values[i])))
                    })
                }
            )*
            $($list)*
        }
    };
}

fmi2_list! { $

getters {
    fmi2GetReal(fmi2Real) Real |v| match v { Value::Float64(x) => x, _ => f64::NAN };
    fmi2GetInteger(fmi2Integer) Integer |v| match v { Value::Int32(x) => x, _ => 0 };
    fmi2GetBoolean(fmi2Boolean) Boolean |v| c_boolean(v == Value::Boolean(true));
}

setters {
    fmi2SetReal(fmi2Real) SET Real Value::Float64;
    fmi2SetInteger(fmi2Integer) SET_DISCRETE Integer Value::Int32;
    fmi2SetBoolean(fmi2Boolean) SET_DISCRETE Boolean |b| Value::Boolean(boolean(b));
}

types {
    instance fmi2Component, status fmi2Status, boolean fmi2Boolean,
    string fmi2String, fmu_state fmi2FMUstate, byte fmi2Byte, real fmi2Real
}

fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

fn fmi2Instantiate(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    catch_unwind(|| {
        // SAFETY: the strings are NULL or NUL-terminated; `functions` is NULL or
        // points to the host's callbacks (copied: the host may free them).
        let (name, guid, location, callbacks) = unsafe {
            (
                c_str(instance_name),
                c_str(guid),
                c_str(resource_location),
                functions.as_ref().copied(),
            )
        };
        instantiate::<M>(name, fmu_type, guid, location, callbacks, boolean(logging_on))
            .map_or(std::ptr::null_mut(), |inst| Box::into_raw(inst).cast())
    })
    .unwrap_or(std::ptr::null_mut())
}

fn fmi2SetupExperiment(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    let experiment = Experiment {
        tolerance: boolean(tolerance_defined).then_some(tolerance),
        start_time,
        stop_time: boolean(stop_time_defined).then_some(stop_time),
    };
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::SETUP_EXPERIMENT, |inst| {
        Ok(inst.setup_experiment(F, experiment))
    })
}

fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, "fmi2EnterInitializationMode", allowed::ENTER_INITIALIZATION, |inst| {
        Ok(inst.enter_initialization())
    })
}

fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `vr` holds `nvr` elements.
    let (inst, vrs) = unsafe { (instance::<M>(c), slice(vr, nvr)) };
    guarded(inst, F, allowed::GET, |inst| strings(inst, F, vrs, value.is_null()))
}

fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `vr` holds `nvr` elements.
    let (inst, vrs) = unsafe { (instance::<M>(c), slice(vr, nvr)) };
    guarded(inst, F, allowed::SET_DISCRETE, |inst| strings(inst, F, vrs, value.is_null()))
}

fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    unknown: *const fmi2ValueReference,
    n_unknown: usize,
    known: *const fmi2ValueReference,
    n_known: usize,
    dv_known: *const fmi2Real,
    dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    let (unknowns, knowns) = ((unknown, n_unknown), (known, n_known));
    // SAFETY: the arrays hold `n_unknown` and `n_known` elements.
    let arrays =
        unsafe { derivative_arrays(unknowns, knowns, (dv_known, n_known), (dv_unknown, n_unknown)) };
    let names = ["vUnknown_ref", "vKnown_ref", "dvKnown", "dvUnknown"];
    guarded(inst, F, allowed::DIRECTIONAL_DERIVATIVE, |inst| {
        derivative(inst, F, Product::Directional, names, arrays, |_| Ok(()))
    })
}

// Model Exchange.

fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::ENTER_EVENT_MODE, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        Ok(inst.set_machine(MachineState::EventMode))
    })
}

fn fmi2NewDiscreteStates(c: fmi2Component, event_info: *mut fmi2EventInfo) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `event_info` is NULL or writable.
    let (inst, info) = unsafe { (instance::<M>(c), event_info.as_mut()) };
    guarded(inst, F, allowed::NEW_DISCRETE_STATES, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        let info = need(inst, F, "fmi2eventInfo", info)?;
        let update = inst.update_discrete_states();
        *info = fmi2EventInfo {
            new_discrete_states_needed: c_boolean(update.new_discrete_states_needed),
            terminate_simulation: c_boolean(update.terminate_simulation),
            nominals_of_continuous_states_changed: FMI2_FALSE,
            values_of_continuous_states_changed: c_boolean(
                update.values_of_continuous_states_changed,
            ),
            next_event_time_defined: c_boolean(update.next_event_time.is_some()),
            next_event_time: update.next_event_time.unwrap_or(0.0),
        };
        Ok(Status::Ok)
    })
}

// Co-Simulation.

fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::INPUT_DERIVATIVES, |inst| {
        unsupported(inst, F, nvr, "canInterpolateInputs = false")
    })
}

fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::OUTPUT_DERIVATIVES, |inst| {
        unsupported(inst, F, nvr, "maxOutputDerivativeOrder = 0")
    })
}

fn fmi2DoStep(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior_to_current_point: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::DO_STEP, |inst| {
        inst.require(F, Interface::CoSimulation)?;
        Ok(inst.do_step(F, current_communication_point, communication_step_size))
    })
}

fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::CANCEL_STEP, |inst| {
        unsupported(inst, F, 1, "no asynchronous steps")
    })
}

fn fmi2GetStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `value` is NULL or writable.
    let (inst, value) = unsafe { (instance::<M>(c), value.as_mut()) };
    guarded(inst, F, allowed::GET_STATUS, |inst| get_status(inst, F, kind, value, None))
}

fn fmi2GetRealStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Real) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `value` is NULL or writable.
    let (inst, value) = unsafe { (instance::<M>(c), value.as_mut()) };
    guarded(inst, F, allowed::GET_STATUS, |inst| {
        let answer = (kind == FMI2_LAST_SUCCESSFUL_TIME).then(|| inst.last_successful_time());
        get_status(inst, F, kind, value, answer)
    })
}

fn fmi2GetIntegerStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `value` is NULL or writable.
    let (inst, value) = unsafe { (instance::<M>(c), value.as_mut()) };
    guarded(inst, F, allowed::GET_STATUS, |inst| get_status(inst, F, kind, value, None))
}

fn fmi2GetBooleanStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `value` is NULL or writable.
    let (inst, value) = unsafe { (instance::<M>(c), value.as_mut()) };
    guarded(inst, F, allowed::GET_STATUS, |inst| {
        let answer = (kind == FMI2_TERMINATED).then(|| c_boolean(inst.terminated()));
        get_status(inst, F, kind, value, answer)
    })
}

fn fmi2GetStringStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `value` is NULL or writable.
    let (inst, value) = unsafe { (instance::<M>(c), value.as_mut()) };
    guarded(inst, F, allowed::GET_STATUS, |inst| get_status(inst, F, kind, value, None))
}

}
