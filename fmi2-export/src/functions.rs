//! Every FMI 2.0 function, declared once.
//!
//! The list below is the single declaration of each function: its C
//! signature and its body. [`fmi2_functions!`] turns it into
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

use fmu_core::{Experiment, Interface, MachineState, Model, Status, Value};
use model_description::ValueType;

use crate::allowed;
use crate::boundary::*;
use crate::ffi::*;

/// Generates [`crate::c_api`], [`crate::Functions`] and [`crate::export_fmi2!`]
/// from the list of functions; `$d` is a `$` token for the nested macro.
macro_rules! fmi2_functions {
    ($d:tt $(
        $(#[$meta:meta])*
        fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty $body:block
    )*) => {
        /// Every FMI 2.0 function, generic over the model (see [`crate::functions`]).
        #[allow(non_snake_case, clippy::missing_safety_doc)]
        pub mod c_api {
            use super::*;
            $(
                $(#[$meta])*
                pub unsafe extern "C" fn $name<M: Model>($($arg: $ty),*) -> $ret {
                    // The function's name, for its messages: from the list, never retyped.
                    #[allow(dead_code)]
                    const F: &str = stringify!($name);
                    $body
                }
            )*
        }

        /// The FMI 2.0 functions of one model as function pointers: what a Rust
        /// host calls in place of the symbols of the FMU's binary.
        #[allow(non_snake_case)]
        #[derive(Clone, Copy)]
        pub struct Functions {
            $(pub $name: unsafe extern "C" fn($($ty),*) -> $ret,)*
        }

        impl Functions {
            /// The functions that `export_fmi2!(M)` exports.
            pub fn of<M: Model>() -> Functions {
                Functions {
                    $($name: c_api::$name::<M>,)*
                }
            }
        }

        /// Generates the exported `fmi2*` functions for `$model` (use once, in a
        /// cdylib-only crate): each forwards to the [`c_api`](crate::c_api) function.
        #[macro_export]
        macro_rules! export_fmi2 {
            ($d model:ty) => {
                #[doc(hidden)]
                pub mod fmi2_exports {
                    #![allow(non_snake_case, clippy::missing_safety_doc)]
                    use std::ffi::c_char;
                    use $d crate::ffi::*;
                    $(
                        #[unsafe(no_mangle)]
                        pub unsafe extern "C" fn $name($($arg: $ty),*) -> $ret {
                            // SAFETY: the host's arguments are passed on unchanged.
                            unsafe { $d crate::c_api::$name::<$d model>($($arg),*) }
                        }
                    )*
                }
            };
        }
    };
}

fmi2_functions! { $

fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

fn fmi2SetDebugLogging(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `categories` holds `n` strings.
    let (inst, pointers) = unsafe { (instance::<M>(c), slice(categories, n)) };
    guarded(inst, F, allowed::SET_DEBUG_LOGGING, |inst| {
        // SAFETY: each element is NULL or a NUL-terminated string.
        let names = unsafe { category_names(inst, F, pointers) }?;
        Ok(inst.set_debug_logging(F, boolean(logging_on), &names))
    })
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

fn fmi2FreeInstance(c: fmi2Component) -> () {
    if c.is_null() {
        return;
    }
    // SAFETY: `c` came from Box::into_raw in fmi2Instantiate and is freed once.
    let boxed = unsafe { Box::from_raw(c.cast::<fmu_core::Instance<M>>()) };
    let _ = catch_unwind(std::panic::AssertUnwindSafe(move || drop(boxed)));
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

fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::EXIT_INITIALIZATION, |inst| Ok(inst.exit_initialization(F)))
}

fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, "fmi2Terminate", allowed::TERMINATE, |inst| Ok(inst.terminate()))
}

fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, "fmi2Reset", allowed::RESET, |inst| Ok(inst.reset()))
}

fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `nvr` elements.
    let (inst, vrs, out) = unsafe { (instance::<M>(c), slice(vr, nvr), slice_mut(value, nvr)) };
    guarded(inst, F, allowed::GET, |inst| {
        let (vrs, out) = (need(inst, F, "vr", vrs)?, need(inst, F, "value", out)?);
        Ok(inst.get(F, ValueType::Real, vrs, out, |v| match v {
            Value::Float64(x) => x,
            _ => f64::NAN,
        }))
    })
}

fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `nvr` elements.
    let (inst, vrs, out) = unsafe { (instance::<M>(c), slice(vr, nvr), slice_mut(value, nvr)) };
    guarded(inst, F, allowed::GET, |inst| {
        let (vrs, out) = (need(inst, F, "vr", vrs)?, need(inst, F, "value", out)?);
        Ok(inst.get(F, ValueType::Integer, vrs, out, |v| match v {
            Value::Int32(x) => x,
            _ => 0,
        }))
    })
}

fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `nvr` elements.
    let (inst, vrs, out) = unsafe { (instance::<M>(c), slice(vr, nvr), slice_mut(value, nvr)) };
    guarded(inst, F, allowed::GET, |inst| {
        let (vrs, out) = (need(inst, F, "vr", vrs)?, need(inst, F, "value", out)?);
        Ok(inst.get(F, ValueType::Boolean, vrs, out, |v| c_boolean(v == Value::Boolean(true))))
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

fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `nvr` elements.
    let (inst, vrs, values) = unsafe { (instance::<M>(c), slice(vr, nvr), slice(value, nvr)) };
    guarded(inst, F, allowed::SET, |inst| {
        let (vrs, values) = (need(inst, F, "vr", vrs)?, need(inst, F, "value", values)?);
        Ok(inst.set(F, ValueType::Real, vrs, |i| Value::Float64(values[i])))
    })
}

fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `nvr` elements.
    let (inst, vrs, values) = unsafe { (instance::<M>(c), slice(vr, nvr), slice(value, nvr)) };
    guarded(inst, F, allowed::SET_DISCRETE, |inst| {
        let (vrs, values) = (need(inst, F, "vr", vrs)?, need(inst, F, "value", values)?);
        Ok(inst.set(F, ValueType::Integer, vrs, |i| Value::Int32(values[i])))
    })
}

fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `nvr` elements.
    let (inst, vrs, values) = unsafe { (instance::<M>(c), slice(vr, nvr), slice(value, nvr)) };
    guarded(inst, F, allowed::SET_DISCRETE, |inst| {
        let (vrs, values) = (need(inst, F, "vr", vrs)?, need(inst, F, "value", values)?);
        Ok(inst.set(F, ValueType::Boolean, vrs, |i| Value::Boolean(boolean(values[i]))))
    })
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

fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `state` is NULL or writable.
    let (inst, slot) = unsafe { (instance::<M>(c), state.as_mut()) };
    guarded(inst, F, allowed::FMU_STATE, |inst| {
        let slot = need(inst, F, "FMUstate", slot)?;
        *slot = state_pointer(inst.get_fmu_state(F, handle(*slot))?);
        Ok(Status::Ok)
    })
}

fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::FMU_STATE, |inst| {
        let state = need(inst, F, "FMUstate", handle(state))?;
        inst.set_fmu_state(F, state)
    })
}

fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `state` is NULL or writable.
    let (inst, slot) = unsafe { (instance::<M>(c), state.as_mut()) };
    guarded(inst, F, allowed::FMU_STATE, |inst| {
        let slot = need(inst, F, "FMUstate", slot)?;
        if let Some(state) = handle(*slot) {
            inst.free_fmu_state(F, state)?;
            *slot = std::ptr::null_mut();
        }
        Ok(Status::Ok)
    })
}

fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `size` is NULL or writable.
    let (inst, size) = unsafe { (instance::<M>(c), size.as_mut()) };
    guarded(inst, F, allowed::FMU_STATE, |inst| {
        let state = need(inst, F, "FMUstate", handle(state))?;
        let size = need(inst, F, "size", size)?;
        *size = inst.serialize_fmu_state(F, state)?.len();
        Ok(Status::Ok)
    })
}

fn fmi2SerializeFMUstate(
    c: fmi2Component,
    state: fmi2FMUstate,
    buffer: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `buffer` holds `size` bytes.
    let (inst, out) = unsafe { (instance::<M>(c), slice_mut(buffer.cast::<u8>(), size)) };
    guarded(inst, F, allowed::FMU_STATE, |inst| {
        let state = need(inst, F, "FMUstate", handle(state))?;
        let out = need(inst, F, "serializedState", out)?;
        inst.serialize_fmu_state_into(F, state, out)
    })
}

fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    buffer: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `buffer` holds `size` bytes;
    // `state` is NULL or writable.
    let (inst, bytes, slot) = unsafe { (instance::<M>(c), slice(buffer.cast::<u8>(), size), state.as_mut()) };
    guarded(inst, F, allowed::FMU_STATE, |inst| {
        let slot = need(inst, F, "FMUstate", slot)?;
        let bytes = need(inst, F, "serializedState", bytes)?;
        *slot = state_pointer(inst.deserialize_fmu_state(F, bytes, handle(*slot))?);
        Ok(Status::Ok)
    })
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
    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `n_unknown`
    // and `n_known` elements.
    let (inst, unknowns, knowns, seed, out) = unsafe {
        (
            instance::<M>(c),
            slice(unknown, n_unknown),
            slice(known, n_known),
            slice(dv_known, n_known),
            slice_mut(dv_unknown, n_unknown),
        )
    };
    guarded(inst, F, allowed::DIRECTIONAL_DERIVATIVE, |inst| {
        let unknowns = need(inst, F, "vUnknown_ref", unknowns)?;
        let knowns = need(inst, F, "vKnown_ref", knowns)?;
        let seed = need(inst, F, "dvKnown", seed)?;
        let out = need(inst, F, "dvUnknown", out)?;
        Ok(inst.directional_derivative(F, unknowns, knowns, seed, out))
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

fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::ENTER_CONTINUOUS_TIME_MODE, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        Ok(inst.set_machine(MachineState::ContinuousTimeMode))
    })
}

fn fmi2CompletedIntegratorStep(
    c: fmi2Component,
    _no_set_fmu_state_prior_to_current_point: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate_simulation: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; the flags are NULL or writable.
    let (inst, enter, terminate) =
        unsafe { (instance::<M>(c), enter_event_mode.as_mut(), terminate_simulation.as_mut()) };
    guarded(inst, F, allowed::COMPLETED_INTEGRATOR_STEP, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        let enter = need(inst, F, "enterEventMode", enter)?;
        let terminate = need(inst, F, "terminateSimulation", terminate)?;
        *enter = c_boolean(inst.completed_integrator_step());
        *terminate = FMI2_FALSE;
        Ok(Status::Ok)
    })
}

fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::SET_TIME, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        Ok(inst.set_time(F, time))
    })
}

fn fmi2SetContinuousStates(c: fmi2Component, x: *const fmi2Real, nx: usize) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `x` holds `nx` elements.
    let (inst, x) = unsafe { (instance::<M>(c), slice(x, nx)) };
    guarded(inst, F, allowed::SET_CONTINUOUS_STATES, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        let x = need(inst, F, "x", x)?;
        Ok(inst.set_continuous_states(F, x))
    })
}

fn fmi2GetDerivatives(c: fmi2Component, derivatives: *mut fmi2Real, nx: usize) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `derivatives` holds `nx` elements.
    let (inst, out) = unsafe { (instance::<M>(c), slice_mut(derivatives, nx)) };
    guarded(inst, F, allowed::GET_DERIVATIVES, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        let out = need(inst, F, "array", out)?;
        Ok(inst.get_states(F, out, true))
    })
}

fn fmi2GetEventIndicators(
    c: fmi2Component,
    _event_indicators: *mut fmi2Real,
    ni: usize,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::GET_EVENT_INDICATORS, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        Ok(inst.get_event_indicators(F, ni))
    })
}

fn fmi2GetContinuousStates(c: fmi2Component, x: *mut fmi2Real, nx: usize) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `x` holds `nx` elements.
    let (inst, out) = unsafe { (instance::<M>(c), slice_mut(x, nx)) };
    guarded(inst, F, allowed::GET_CONTINUOUS_STATES, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        let out = need(inst, F, "array", out)?;
        Ok(inst.get_states(F, out, false))
    })
}

fn fmi2GetNominalsOfContinuousStates(
    c: fmi2Component,
    x_nominal: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: `c` is NULL or a live instance of M; `x_nominal` holds `nx` elements.
    let (inst, out) = unsafe { (instance::<M>(c), slice_mut(x_nominal, nx)) };
    guarded(inst, F, allowed::GET_NOMINALS, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        let out = need(inst, F, "array", out)?;
        Ok(inst.get_nominals(F, out))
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
