//! Every FMI 3.0 function, declared once.
//!
//! The list below is the single declaration of each function: its C
//! signature and its body. The functions FMI 2.0 and FMI 3.0 share are written
//! once for both, in [`fmu_core::function_list!`], which adds them to the list
//! in this standard's names and C types and turns the list into
//! - [`crate::c_api`]: each function as `extern "C"`, generic over the model
//!   (what a Rust host that runs several models in one process calls);
//! - [`crate::Functions`]: the table of those function pointers for one model;
//! - [`crate::export_fmi3!`]: the `#[no_mangle]` exports of a cdylib for one
//!   model, each forwarding to the `c_api` function.
//!
//! Each body converts the C pointers in a small `unsafe` block (the FMI 3.0
//! argument contract makes them valid or NULL) and calls safe code:
//! [`guarded`] runs it on the instance inside `catch_unwind` after checking
//! the call sequence, so no panic ever unwinds into the host.

use std::ffi::c_char;

use fmu_core::{Experiment, Interface, MachineState, Model, Product, Status, Value};
use model_description::ValueType;

use crate::allowed;
use crate::boundary::*;
use crate::ffi::*;

/// The list with the getters and setters written one line each: of the types
/// the tables use (name, value type, [allowed states,] what reads or writes the
/// checked slices; Enumerations are accessed as Int64), and of the types no
/// variable has, Binary and the clock functions included (the FMUs have no
/// clocks: an empty call succeeds, any value reference is an error; name, the
/// arguments after the value references, allowed states, type); and the two
/// derivative products (name, which product).
macro_rules! fmi3_list {
    ($d:tt
        getters { $( $get:ident($get_ty:ty) $read:expr; )* }
        setters { $( $set:ident($set_ty:ty) $set_mask:ident $write:expr; )* }
        absent { $( $absent:ident($($arg:ident: $arg_ty:ty),*) $mask:ident $type_name:literal; )* }
        derivatives { $( $derivative:ident $product:ident; )* }
        types $types:tt
        $($list:tt)*
    ) => {
        fmu_core::function_list! { $d "3.0" fmi3 fmi3_export export_fmi3 fmi3_exports;
            types $types
            $($list)*
            $(
                fn $get(
                    c: fmi3Instance,
                    vr: *const fmi3ValueReference,
                    n_vr: usize,
                    values: *mut $get_ty,
                    n_values: usize,
                ) -> fmi3Status {
                    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `n_vr` and
                    // `n_values` elements.
                    let (inst, vrs, out) =
                        unsafe { (instance::<M>(c), slice(vr, n_vr), slice_mut(values, n_values)) };
                    guarded(inst, F, allowed::GET, |inst| {
                        let vrs = need(inst, F, "valueReferences", vrs)?;
                        let out = need(inst, F, "values", out)?;
                        inst.same_length(F, "nValues", n_values, n_vr, SCALARS)?;
                        let read: fn(&mut fmu_core::Instance<M>, &[u32], &mut [$get_ty])
                            -> Result<Status, Status> = $read;
                        read(inst, vrs, out)
                    })
                }
            )*
            $(
                fn $set(
                    c: fmi3Instance,
                    vr: *const fmi3ValueReference,
                    n_vr: usize,
                    values: *const $set_ty,
                    n_values: usize,
                ) -> fmi3Status {
                    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `n_vr` and
                    // `n_values` elements.
                    let (inst, vrs, values) =
                        unsafe { (instance::<M>(c), slice(vr, n_vr), slice(values, n_values)) };
                    guarded(inst, F, allowed::$set_mask, |inst| {
                        let vrs = need(inst, F, "valueReferences", vrs)?;
                        let values = need(inst, F, "values", values)?;
                        inst.same_length(F, "nValues", n_values, n_vr, SCALARS)?;
                        let write: fn(&mut fmu_core::Instance<M>, &[u32], &[$set_ty])
                            -> Result<Status, Status> = $write;
                        write(inst, vrs, values)
                    })
                }
            )*
            $(
                fn $absent(
                    c: fmi3Instance,
                    vr: *const fmi3ValueReference,
                    n_vr: usize,
                    $($arg: $arg_ty,)*
                ) -> fmi3Status {
                    // SAFETY: the arguments are the host's, passed on unchanged.
                    unsafe { absent::<M>(c, F, allowed::$mask, $type_name, vr, n_vr) }
                }
            )*
            $(
                fn $derivative(
                    c: fmi3Instance,
                    unknowns: *const fmi3ValueReference,
                    n_unknowns: usize,
                    knowns: *const fmi3ValueReference,
                    n_knowns: usize,
                    seed: *const fmi3Float64,
                    n_seed: usize,
                    sensitivity: *mut fmi3Float64,
                    n_sensitivity: usize,
                ) -> fmi3Status {
                    // SAFETY: `c` is NULL or a live instance of M.
                    let inst = unsafe { instance::<M>(c) };
                    let (unknowns, knowns) = ((unknowns, n_unknowns), (knowns, n_knowns));
                    // SAFETY: each array holds the number of elements given with it.
                    let arrays = unsafe {
                        derivative_arrays(unknowns, knowns, (seed, n_seed), (sensitivity, n_sensitivity))
                    };
                    // The directional product J seed takes a seed sized by the knowns
                    // and gives the unknowns; the adjoint seed J the other way round.
                    let (seed_length, sensitivity_length) = match Product::$product {
                        Product::Directional => (n_knowns, n_unknowns),
                        Product::Adjoint => (n_unknowns, n_knowns),
                    };
                    let names = ["unknowns", "knowns", "seed", "sensitivity"];
                    guarded(inst, F, allowed::DERIVATIVES, |inst| {
                        derivative(inst, F, Product::$product, names, arrays, |inst| {
                            inst.same_length(F, "nSeed", n_seed, seed_length, SCALARS)?;
                            let n = n_sensitivity;
                            inst.same_length(F, "nSensitivity", n, sensitivity_length, SCALARS)
                        })
                    })
                }
            )*
        }
    };
}

fmi3_list! { $

getters {
    fmi3GetFloat64(fmi3Float64) |inst, vrs, out| get_float64(inst, F, vrs, out);
    fmi3GetInt32(fmi3Int32) |inst, vrs, out| get_integers(inst, F, false, vrs, out);
    fmi3GetInt64(fmi3Int64) |inst, vrs, out| get_integers(inst, F, true, vrs, out);
    fmi3GetBoolean(fmi3Boolean) |inst, vrs, out| Ok(inst.get(F, ValueType::Boolean, vrs, out, |v| v == Value::Boolean(true)));
}

setters {
    fmi3SetFloat64(fmi3Float64) SET |inst, vrs, values| set_float64(inst, F, vrs, values);
    fmi3SetInt32(fmi3Int32) SET_DISCRETE |inst, vrs, values| set_integers(inst, F, false, vrs, values);
    fmi3SetInt64(fmi3Int64) SET_DISCRETE |inst, vrs, values| set_integers(inst, F, true, vrs, values);
}

absent {
    fmi3GetFloat32(_values: *mut fmi3Float32, _n_values: usize) GET "Float32";
    fmi3SetFloat32(_values: *const fmi3Float32, _n_values: usize) SET "Float32";
    fmi3GetInt8(_values: *mut fmi3Int8, _n_values: usize) GET "Int8";
    fmi3SetInt8(_values: *const fmi3Int8, _n_values: usize) SET_DISCRETE "Int8";
    fmi3GetUInt8(_values: *mut fmi3UInt8, _n_values: usize) GET "UInt8";
    fmi3SetUInt8(_values: *const fmi3UInt8, _n_values: usize) SET_DISCRETE "UInt8";
    fmi3GetInt16(_values: *mut fmi3Int16, _n_values: usize) GET "Int16";
    fmi3SetInt16(_values: *const fmi3Int16, _n_values: usize) SET_DISCRETE "Int16";
    fmi3GetUInt16(_values: *mut fmi3UInt16, _n_values: usize) GET "UInt16";
    fmi3SetUInt16(_values: *const fmi3UInt16, _n_values: usize) SET_DISCRETE "UInt16";
    fmi3GetUInt32(_values: *mut fmi3UInt32, _n_values: usize) GET "UInt32";
    fmi3SetUInt32(_values: *const fmi3UInt32, _n_values: usize) SET_DISCRETE "UInt32";
    fmi3GetUInt64(_values: *mut fmi3UInt64, _n_values: usize) GET "UInt64";
    fmi3SetUInt64(_values: *const fmi3UInt64, _n_values: usize) SET_DISCRETE "UInt64";
    fmi3GetString(_values: *mut fmi3String, _n_values: usize) GET "String";
    fmi3SetString(_values: *const fmi3String, _n_values: usize) SET_DISCRETE "String";
    fmi3GetBinary(_value_sizes: *mut usize, _values: *mut fmi3Binary, _n_values: usize) GET "Binary";
    fmi3SetBinary(_value_sizes: *const usize, _values: *const fmi3Binary, _n_values: usize) SET_DISCRETE "Binary";
    fmi3GetClock(_values: *mut fmi3Clock) CLOCKS "Clock";
    fmi3SetClock(_values: *const fmi3Clock) CLOCKS "Clock";
    fmi3GetIntervalDecimal(_intervals: *mut fmi3Float64, _qualifiers: *mut fmi3IntervalQualifier) CLOCKS "Clock";
    fmi3GetIntervalFraction(_counters: *mut fmi3UInt64, _resolutions: *mut fmi3UInt64, _qualifiers: *mut fmi3IntervalQualifier) CLOCKS "Clock";
    fmi3GetShiftDecimal(_shifts: *mut fmi3Float64) CLOCKS "Clock";
    fmi3GetShiftFraction(_counters: *mut fmi3UInt64, _resolutions: *mut fmi3UInt64) CLOCKS "Clock";
    fmi3SetIntervalDecimal(_intervals: *const fmi3Float64) CLOCKS "Clock";
    fmi3SetIntervalFraction(_counters: *const fmi3UInt64, _resolutions: *const fmi3UInt64) CLOCKS "Clock";
    fmi3SetShiftDecimal(_shifts: *const fmi3Float64) CLOCKS "Clock";
    fmi3SetShiftFraction(_counters: *const fmi3UInt64, _resolutions: *const fmi3UInt64) CLOCKS "Clock";
}

derivatives {
    fmi3GetDirectionalDerivative Directional;
    fmi3GetAdjointDerivative Adjoint;
}

types {
    instance fmi3Instance, status fmi3Status, boolean fmi3Boolean,
    string fmi3String, fmu_state fmi3FMUState, byte fmi3Byte, real fmi3Float64
}

// Inquire version numbers and set debug logging.

fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

// Creation and destruction of FMU instances.

fn fmi3InstantiateModelExchange(
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    _resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    environment: fmi3InstanceEnvironment,
    log_message: Option<fmi3LogMessageCallback>,
) -> fmi3Instance {
    let host = HostLogger { environment, log_message, logging_on };
    // SAFETY: the strings are NULL or NUL-terminated.
    unsafe {
        instantiate::<M>(F, Interface::ModelExchange, instance_name, instantiation_token, host, None)
    }
}

fn fmi3InstantiateCoSimulation(
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    _resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    _early_return_allowed: fmi3Boolean,
    _required_intermediate_variables: *const fmi3ValueReference,
    n_required_intermediate_variables: usize,
    environment: fmi3InstanceEnvironment,
    log_message: Option<fmi3LogMessageCallback>,
    _intermediate_update: Option<fmi3IntermediateUpdateCallback>,
) -> fmi3Instance {
    let refusal = if event_mode_used {
        Some("eventModeUsed = true, but the FMU has no event mode (hasEventMode = false)".into())
    } else if n_required_intermediate_variables > 0 {
        Some("intermediate variables requested, but the FMU provides no intermediate \
              updates (providesIntermediateUpdate = false)".into())
    } else {
        None
    };
    let host = HostLogger { environment, log_message, logging_on };
    // SAFETY: the strings are NULL or NUL-terminated.
    unsafe {
        instantiate::<M>(F, Interface::CoSimulation, instance_name, instantiation_token, host, refusal)
    }
}

fn fmi3InstantiateScheduledExecution(
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    _resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    environment: fmi3InstanceEnvironment,
    log_message: Option<fmi3LogMessageCallback>,
    _clock_update: Option<fmi3ClockUpdateCallback>,
    _lock_preemption: Option<fmi3LockPreemptionCallback>,
    _unlock_preemption: Option<fmi3UnlockPreemptionCallback>,
) -> fmi3Instance {
    let host = HostLogger { environment, log_message, logging_on };
    let refusal = Some("the FMU does not implement Scheduled Execution".into());
    // SAFETY: the strings are NULL or NUL-terminated. The refusal makes it NULL.
    unsafe {
        instantiate::<M>(F, Interface::CoSimulation, instance_name, instantiation_token, host, refusal)
    }
}

// Enter and exit initialization mode, enter event mode, terminate and reset.

fn fmi3EnterInitializationMode(
    c: fmi3Instance,
    tolerance_defined: fmi3Boolean,
    tolerance: fmi3Float64,
    start_time: fmi3Float64,
    stop_time_defined: fmi3Boolean,
    stop_time: fmi3Float64,
) -> fmi3Status {
    let experiment = Experiment {
        tolerance: tolerance_defined.then_some(tolerance),
        start_time,
        stop_time: stop_time_defined.then_some(stop_time),
    };
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::ENTER_INITIALIZATION, |inst| {
        match inst.setup_experiment(F, experiment) {
            Status::Ok => Ok(inst.enter_initialization()),
            refused => Err(refused),
        }
    })
}

fn fmi3EnterEventMode(c: fmi3Instance) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::ENTER_EVENT_MODE, |inst| {
        if inst.interface == Interface::CoSimulation {
            return unsupported(inst, F, 1, "hasEventMode = false");
        }
        Ok(inst.set_machine(MachineState::EventMode))
    })
}

// Getting and setting variable values: the types the tables use.

fn fmi3SetBoolean(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    values: *const fmi3Boolean,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M; the arrays hold `n_vr` and `n_values` elements.
    let (inst, vrs, values) =
        unsafe { (instance::<M>(c), slice(vr, n_vr), boolean_values(values, n_values)) };
    guarded(inst, F, allowed::SET_DISCRETE, |inst| {
        let (vrs, values) = (need(inst, F, "valueReferences", vrs)?, need(inst, F, "values", values)?);
        inst.same_length(F, "nValues", n_values, n_vr, SCALARS)?;
        Ok(inst.set(F, ValueType::Boolean, vrs, |i| Value::Boolean(values[i] != 0)))
    })
}

// Getting variable dependency information.

fn fmi3GetNumberOfVariableDependencies(
    c: fmi3Instance,
    _vr: fmi3ValueReference,
    _n_dependencies: *mut usize,
) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::VARIABLE_DEPENDENCIES, |inst| {
        unsupported(inst, F, 1, "providesPerElementDependencies = false; see ModelStructure")
    })
}

fn fmi3GetVariableDependencies(
    c: fmi3Instance,
    _dependent: fmi3ValueReference,
    _element_indices_of_dependent: *mut usize,
    _independents: *mut fmi3ValueReference,
    _element_indices_of_independents: *mut usize,
    _dependency_kinds: *mut fmi3DependencyKind,
    _n_dependencies: usize,
) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::VARIABLE_DEPENDENCIES, |inst| {
        unsupported(inst, F, 1, "providesPerElementDependencies = false; see ModelStructure")
    })
}

// Entering and exiting the Configuration or Reconfiguration Mode.

fn fmi3EnterConfigurationMode(c: fmi3Instance) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::ENTER_CONFIGURATION_MODE, |inst| {
        unsupported(inst, F, 1, "the FMU has no structural parameters")
    })
}

fn fmi3ExitConfigurationMode(c: fmi3Instance) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, "fmi3ExitConfigurationMode", allowed::EXIT_CONFIGURATION_MODE, |_| {
        Ok(Status::Ok)
    })
}

fn fmi3EvaluateDiscreteStates(c: fmi3Instance) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::EVALUATE_DISCRETE_STATES, |inst| {
        unsupported(inst, F, 1, "providesEvaluateDiscreteStates = false")
    })
}

fn fmi3UpdateDiscreteStates(
    c: fmi3Instance,
    discrete_states_need_update: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    nominals_of_continuous_states_changed: *mut fmi3Boolean,
    values_of_continuous_states_changed: *mut fmi3Boolean,
    next_event_time_defined: *mut fmi3Boolean,
    next_event_time: *mut fmi3Float64,
) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M; the flags are NULL or writable.
    let (inst, need_update, terminate, nominals, values, time_defined, time) = unsafe {
        (
            instance::<M>(c),
            discrete_states_need_update.as_mut(),
            terminate_simulation.as_mut(),
            nominals_of_continuous_states_changed.as_mut(),
            values_of_continuous_states_changed.as_mut(),
            next_event_time_defined.as_mut(),
            next_event_time.as_mut(),
        )
    };
    guarded(inst, F, allowed::UPDATE_DISCRETE_STATES, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        let need_update = need(inst, F, "discreteStatesNeedUpdate", need_update)?;
        let terminate = need(inst, F, "terminateSimulation", terminate)?;
        let nominals = need(inst, F, "nominalsOfContinuousStatesChanged", nominals)?;
        let values = need(inst, F, "valuesOfContinuousStatesChanged", values)?;
        let time_defined = need(inst, F, "nextEventTimeDefined", time_defined)?;
        let time = need(inst, F, "nextEventTime", time)?;
        let update = inst.update_discrete_states();
        *need_update = update.new_discrete_states_needed;
        *terminate = update.terminate_simulation;
        *nominals = false;
        *values = update.values_of_continuous_states_changed;
        *time_defined = update.next_event_time.is_some();
        *time = update.next_event_time.unwrap_or(0.0);
        Ok(Status::Ok)
    })
}

// Model Exchange.

fn fmi3GetNumberOfEventIndicators(c: fmi3Instance, n: *mut usize) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M; `n` is NULL or writable.
    let (inst, n) = unsafe { (instance::<M>(c), n.as_mut()) };
    guarded(inst, F, allowed::GET_NUMBER_OF, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        *need(inst, F, "nEventIndicators", n)? = 0;
        Ok(Status::Ok)
    })
}

fn fmi3GetNumberOfContinuousStates(c: fmi3Instance, n: *mut usize) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M; `n` is NULL or writable.
    let (inst, n) = unsafe { (instance::<M>(c), n.as_mut()) };
    guarded(inst, F, allowed::GET_NUMBER_OF, |inst| {
        inst.require(F, Interface::ModelExchange)?;
        *need(inst, F, "nContinuousStates", n)? = M::INFO.states().count();
        Ok(Status::Ok)
    })
}

// Co-Simulation.

fn fmi3EnterStepMode(c: fmi3Instance) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::ENTER_STEP_MODE, |inst| {
        inst.require(F, Interface::CoSimulation)?;
        Ok(inst.set_machine(MachineState::StepComplete))
    })
}

fn fmi3GetOutputDerivatives(
    c: fmi3Instance,
    _vr: *const fmi3ValueReference,
    n_vr: usize,
    _orders: *const fmi3Int32,
    _values: *mut fmi3Float64,
    _n_values: usize,
) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, F, allowed::GET_OUTPUT_DERIVATIVES, |inst| {
        inst.require(F, Interface::CoSimulation)?;
        unsupported(inst, F, n_vr, "maxOutputDerivativeOrder = 0")
    })
}

fn fmi3DoStep(
    c: fmi3Instance,
    current_communication_point: fmi3Float64,
    communication_step_size: fmi3Float64,
    _no_set_fmu_state_prior_to_current_point: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M; the out arguments are NULL or writable.
    let (inst, event, terminate, early, last) = unsafe {
        (
            instance::<M>(c),
            event_handling_needed.as_mut(),
            terminate_simulation.as_mut(),
            early_return.as_mut(),
            last_successful_time.as_mut(),
        )
    };
    guarded(inst, F, allowed::DO_STEP, |inst| {
        inst.require(F, Interface::CoSimulation)?;
        let event = need(inst, F, "eventHandlingNeeded", event)?;
        let terminate = need(inst, F, "terminateSimulation", terminate)?;
        let early = need(inst, F, "earlyReturn", early)?;
        let last = need(inst, F, "lastSuccessfulTime", last)?;
        let status = inst.do_step(F, current_communication_point, communication_step_size);
        *event = false;
        *terminate = false;
        *early = false;
        *last = inst.last_successful_time();
        Ok(status)
    })
}

// Scheduled Execution: never instantiated (fmi3InstantiateScheduledExecution refuses).

fn fmi3ActivateModelPartition(
    c: fmi3Instance,
    _clock_reference: fmi3ValueReference,
    _activation_time: fmi3Float64,
) -> fmi3Status {
    // SAFETY: `c` is NULL or a live instance of M.
    let inst = unsafe { instance::<M>(c) };
    guarded(inst, "fmi3ActivateModelPartition", allowed::ACTIVATE_MODEL_PARTITION, |_| {
        Ok(Status::Ok)
    })
}

}

/// The body of a getter or setter of a type no variable has.
///
/// # Safety
/// `c` is NULL or a live instance of M; `vr` is NULL or holds `n_vr` elements.
unsafe fn absent<M: Model>(
    c: fmi3Instance,
    function: &'static str,
    mask: fmu_core::Mask,
    type_name: &str,
    vr: *const fmi3ValueReference,
    n_vr: usize,
) -> fmi3Status {
    // SAFETY: per the contract.
    let (inst, vrs) = unsafe { (instance::<M>(c), slice(vr, n_vr)) };
    guarded(inst, function, mask, |inst| {
        no_variables_of(inst, function, type_name, vrs)
    })
}
