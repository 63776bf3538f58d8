//! The function list of an FMI front end, and the functions FMI 2.0 and FMI 3.0
//! share, each written once for both standards.
//!
//! A front end declares its functions in one [`function_list!`] call: the
//! C signature and body of each function of its own. The functions both
//! standards have with the same arguments and meaning are listed here, once,
//! with their names in both standards; the macro writes them out in the front
//! end's names and C types, adds them to its list, and generates from the
//! whole list
//! - `c_api`: each function as `extern "C"`, generic over the model (what a
//!   Rust host that runs several models in one process calls);
//! - `Functions`: the table of those function pointers for one model;
//! - the front end's export macro: the `#[no_mangle]` exports of a cdylib for
//!   one model, each forwarding to the `c_api` function.
//!
//! Each function gets `const F: &str`, its name, for its messages. The bodies
//! use the front end's own names at its call site: `instance`, `guarded`,
//! `need`, `slice`, `slice_mut`, `category_names`, `handle`, `state_pointer`,
//! `boolean`, `c_boolean` and `allowed::*`, and the C types the front end names
//! in its `types { .. }` block.

/// Generates a front end's `c_api`, `Functions` and export macro from its
/// list of functions (see [`crate::function_list`]).
///
/// The head is `$` (a token for the nested macro), the standard's version
/// (`"2.0"`), its column of the shared functions' table (`fmi2` or `fmi3`), the
/// front end's crate name, its export macro's name and the name of the module
/// the exports go in; then the front end's C types and its list.
#[macro_export]
macro_rules! function_list {
    ($d:tt $version:literal $standard:ident $front_end:ident $export:ident $exports:ident;
        types {
            instance $instance:ident, status $status:ident, boolean $boolean:ident,
            string $string:ident, fmu_state $fmu_state:ident, byte $byte:ident, real $real:ident
        }
        $($list:tt)*
    ) => {
        $crate::function_list! {
            @select $standard
            [[$d $version $front_end $export $exports]
             [$instance $status $boolean $string $fmu_state $byte $real]
             { $($list)* }]
            []
            // The functions FMI 2.0 and FMI 3.0 share: what each does (the instance's
            // states it is allowed in, from the front end's `allowed`), then its name
            // in each standard, with the name the standard gives the argument that
            // messages name.
            set_debug_logging(SET_DEBUG_LOGGING) fmi2SetDebugLogging / fmi3SetDebugLogging;
            free_instance() fmi2FreeInstance / fmi3FreeInstance;
            exit_initialization(EXIT_INITIALIZATION)
                fmi2ExitInitializationMode / fmi3ExitInitializationMode;
            terminate(TERMINATE) fmi2Terminate / fmi3Terminate;
            reset(RESET) fmi2Reset / fmi3Reset;
            get_fmu_state(FMU_STATE) fmi2GetFMUstate("FMUstate") / fmi3GetFMUState("FMUState");
            set_fmu_state(FMU_STATE) fmi2SetFMUstate("FMUstate") / fmi3SetFMUState("FMUState");
            free_fmu_state(FMU_STATE)
                fmi2FreeFMUstate("FMUstate") / fmi3FreeFMUState("FMUState");
            serialized_fmu_state_size(FMU_STATE)
                fmi2SerializedFMUstateSize("FMUstate") / fmi3SerializedFMUStateSize("FMUState");
            serialize_fmu_state(FMU_STATE)
                fmi2SerializeFMUstate("FMUstate") / fmi3SerializeFMUState("FMUState");
            deserialize_fmu_state(FMU_STATE)
                fmi2DeSerializeFMUstate("FMUstate") / fmi3DeserializeFMUState("FMUState");
            enter_continuous_time_mode(ENTER_CONTINUOUS_TIME_MODE)
                fmi2EnterContinuousTimeMode / fmi3EnterContinuousTimeMode;
            completed_integrator_step(COMPLETED_INTEGRATOR_STEP)
                fmi2CompletedIntegratorStep / fmi3CompletedIntegratorStep;
            set_time(SET_TIME) fmi2SetTime / fmi3SetTime;
            set_continuous_states(SET_CONTINUOUS_STATES)
                fmi2SetContinuousStates("x") / fmi3SetContinuousStates("continuousStates");
            get_derivatives(GET_DERIVATIVES)
                fmi2GetDerivatives("array") / fmi3GetContinuousStateDerivatives("derivatives");
            get_event_indicators(GET_EVENT_INDICATORS)
                fmi2GetEventIndicators / fmi3GetEventIndicators;
            get_continuous_states(GET_CONTINUOUS_STATES)
                fmi2GetContinuousStates("array") / fmi3GetContinuousStates("continuousStates");
            get_nominals(GET_NOMINALS)
                fmi2GetNominalsOfContinuousStates("array")
                / fmi3GetNominalsOfContinuousStates("nominals");
        }
    };

    // The table in one standard's names (`name = kind(mask, argument);`).
    (@select $standard:ident [$head:tt $types:tt $list:tt] [$($done:tt)*]) => {
        $crate::function_list! { @common $head $types $list $($done)* }
    };
    (@select fmi2 $rest_of_head:tt [$($done:tt)*]
        $kind:ident($($mask:ident)?) $name:ident $(($arg:literal))?
        / $other:ident $(($other_arg:literal))?; $($rest:tt)*) => {
        $crate::function_list! { @select fmi2 $rest_of_head
            [$($done)* $name = $kind($($mask)? $(, $arg)?);] $($rest)* }
    };
    (@select fmi3 $rest_of_head:tt [$($done:tt)*]
        $kind:ident($($mask:ident)?) $other:ident $(($other_arg:literal))?
        / $name:ident $(($arg:literal))?; $($rest:tt)*) => {
        $crate::function_list! { @select fmi3 $rest_of_head
            [$($done)* $name = $kind($($mask)? $(, $arg)?);] $($rest)* }
    };

    // The common functions, written out one by one onto the list.
    (@common $head:tt $types:tt { $($list:tt)* }) => {
        $crate::function_list! { @generate $head $($list)* }
    };
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = set_debug_logging($mask:ident); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(
                c: $instance,
                logging_on: $boolean,
                n_categories: usize,
                categories: *const $string,
            ) -> $status {
                // SAFETY: `c` is NULL or a live instance of M; `categories` holds
                // `n_categories` strings.
                let (inst, pointers) =
                    unsafe { (instance::<M>(c), slice(categories, n_categories)) };
                guarded(inst, F, allowed::$mask, |inst| {
                    // SAFETY: each element is NULL or a NUL-terminated string.
                    let names = unsafe { category_names(inst, F, pointers) }?;
                    Ok(inst.set_debug_logging(F, boolean(logging_on), &names))
                })
            }
        } $($rest)* }
    };
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* } $name:ident = free_instance(); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(c: $instance) -> () {
                if c.is_null() {
                    return;
                }
                // SAFETY: `c` came from Box::into_raw when it was instantiated and is
                // freed once.
                let boxed = unsafe { Box::from_raw(c.cast::<$crate::Instance<M>>()) };
                let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || drop(boxed)));
            }
        } $($rest)* }
    };
    // Getting and setting the internal FMU state; `$arg` is the standard's
    // name of the state argument.
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = get_fmu_state($mask:ident, $arg:literal); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(c: $instance, state: *mut $fmu_state) -> $status {
                // SAFETY: `c` is NULL or a live instance of M; `state` is NULL or writable.
                let (inst, slot) = unsafe { (instance::<M>(c), state.as_mut()) };
                guarded(inst, F, allowed::$mask, |inst| {
                    let slot = need(inst, F, $arg, slot)?;
                    *slot = state_pointer(inst.get_fmu_state(F, handle(*slot))?);
                    Ok($crate::Status::Ok)
                })
            }
        } $($rest)* }
    };
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = set_fmu_state($mask:ident, $arg:literal); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(c: $instance, state: $fmu_state) -> $status {
                // SAFETY: `c` is NULL or a live instance of M.
                let inst = unsafe { instance::<M>(c) };
                guarded(inst, F, allowed::$mask, |inst| {
                    let state = need(inst, F, $arg, handle(state))?;
                    inst.set_fmu_state(F, state)
                })
            }
        } $($rest)* }
    };
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = free_fmu_state($mask:ident, $arg:literal); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(c: $instance, state: *mut $fmu_state) -> $status {
                // SAFETY: `c` is NULL or a live instance of M; `state` is NULL or writable.
                let (inst, slot) = unsafe { (instance::<M>(c), state.as_mut()) };
                guarded(inst, F, allowed::$mask, |inst| {
                    let slot = need(inst, F, $arg, slot)?;
                    if let Some(state) = handle(*slot) {
                        inst.free_fmu_state(F, state)?;
                        *slot = std::ptr::null_mut();
                    }
                    Ok($crate::Status::Ok)
                })
            }
        } $($rest)* }
    };
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = serialized_fmu_state_size($mask:ident, $arg:literal); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(
                c: $instance,
                state: $fmu_state,
                size: *mut usize,
            ) -> $status {
                // SAFETY: `c` is NULL or a live instance of M; `size` is NULL or writable.
                let (inst, size) = unsafe { (instance::<M>(c), size.as_mut()) };
                guarded(inst, F, allowed::$mask, |inst| {
                    let state = need(inst, F, $arg, handle(state))?;
                    let size = need(inst, F, "size", size)?;
                    *size = inst.serialize_fmu_state(F, state)?.len();
                    Ok($crate::Status::Ok)
                })
            }
        } $($rest)* }
    };
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = serialize_fmu_state($mask:ident, $arg:literal); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(
                c: $instance,
                state: $fmu_state,
                buffer: *mut $byte,
                size: usize,
            ) -> $status {
                // SAFETY: `c` is NULL or a live instance of M; `buffer` holds `size` bytes.
                let (inst, out) =
                    unsafe { (instance::<M>(c), slice_mut(buffer.cast::<u8>(), size)) };
                guarded(inst, F, allowed::$mask, |inst| {
                    let state = need(inst, F, $arg, handle(state))?;
                    let out = need(inst, F, "serializedState", out)?;
                    inst.serialize_fmu_state_into(F, state, out)
                })
            }
        } $($rest)* }
    };
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = deserialize_fmu_state($mask:ident, $arg:literal); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(
                c: $instance,
                buffer: *const $byte,
                size: usize,
                state: *mut $fmu_state,
            ) -> $status {
                // SAFETY: `c` is NULL or a live instance of M; `buffer` holds `size` bytes;
                // `state` is NULL or writable.
                let (inst, bytes, slot) =
                    unsafe { (instance::<M>(c), slice(buffer.cast::<u8>(), size), state.as_mut()) };
                guarded(inst, F, allowed::$mask, |inst| {
                    let slot = need(inst, F, $arg, slot)?;
                    let bytes = need(inst, F, "serializedState", bytes)?;
                    *slot = state_pointer(inst.deserialize_fmu_state(F, bytes, handle(*slot))?);
                    Ok($crate::Status::Ok)
                })
            }
        } $($rest)* }
    };

    // Model Exchange.
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = completed_integrator_step($mask:ident); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(
                c: $instance,
                _no_set_fmu_state_prior_to_current_point: $boolean,
                enter_event_mode: *mut $boolean,
                terminate_simulation: *mut $boolean,
            ) -> $status {
                // SAFETY: `c` is NULL or a live instance of M; the flags are NULL or writable.
                let (inst, enter, terminate) = unsafe {
                    (instance::<M>(c), enter_event_mode.as_mut(), terminate_simulation.as_mut())
                };
                guarded(inst, F, allowed::$mask, |inst| {
                    inst.require(F, $crate::Interface::ModelExchange)?;
                    let enter = need(inst, F, "enterEventMode", enter)?;
                    let terminate = need(inst, F, "terminateSimulation", terminate)?;
                    *enter = c_boolean(inst.completed_integrator_step());
                    *terminate = c_boolean(false);
                    Ok($crate::Status::Ok)
                })
            }
        } $($rest)* }
    };
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* } $name:ident = set_time($mask:ident); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(c: $instance, time: $real) -> $status {
                // SAFETY: `c` is NULL or a live instance of M.
                let inst = unsafe { instance::<M>(c) };
                guarded(inst, F, allowed::$mask, |inst| {
                    inst.require(F, $crate::Interface::ModelExchange)?;
                    Ok(inst.set_time(F, time))
                })
            }
        } $($rest)* }
    };
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = set_continuous_states($mask:ident, $arg:literal); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(c: $instance, x: *const $real, nx: usize) -> $status {
                // SAFETY: `c` is NULL or a live instance of M; `x` holds `nx` elements.
                let (inst, x) = unsafe { (instance::<M>(c), slice(x, nx)) };
                guarded(inst, F, allowed::$mask, |inst| {
                    inst.require(F, $crate::Interface::ModelExchange)?;
                    let x = need(inst, F, $arg, x)?;
                    Ok(inst.set_continuous_states(F, x))
                })
            }
        } $($rest)* }
    };
    // The getters of an array of nx reals: `$call` is the instance's method.
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = $call:ident($mask:ident, $arg:literal); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(c: $instance, values: *mut $real, nx: usize) -> $status {
                // SAFETY: `c` is NULL or a live instance of M; `values` holds `nx` elements.
                let (inst, out) = unsafe { (instance::<M>(c), slice_mut(values, nx)) };
                guarded(inst, F, allowed::$mask, |inst| {
                    inst.require(F, $crate::Interface::ModelExchange)?;
                    let out = need(inst, F, $arg, out)?;
                    Ok($crate::function_list!(@get inst out $call))
                })
            }
        } $($rest)* }
    };
    (@get $inst:ident $out:ident get_derivatives) => { $inst.get_states(F, $out, true) };
    (@get $inst:ident $out:ident get_continuous_states) => { $inst.get_states(F, $out, false) };
    (@get $inst:ident $out:ident get_nominals) => { $inst.get_nominals(F, $out) };
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = get_event_indicators($mask:ident); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(c: $instance, _indicators: *mut $real, ni: usize) -> $status {
                // SAFETY: `c` is NULL or a live instance of M.
                let inst = unsafe { instance::<M>(c) };
                guarded(inst, F, allowed::$mask, |inst| {
                    inst.require(F, $crate::Interface::ModelExchange)?;
                    Ok(inst.get_event_indicators(F, ni))
                })
            }
        } $($rest)* }
    };

    // The calls with no argument but the instance: `$call` names the instance's method.
    (@common $head:tt
        [$instance:ident $status:ident $boolean:ident $string:ident
         $fmu_state:ident $byte:ident $real:ident]
        { $($list:tt)* }
        $name:ident = $call:ident($mask:ident); $($rest:tt)*) => {
        $crate::function_list! { @common $head
            [$instance $status $boolean $string $fmu_state $byte $real]
            { $($list)*
            fn $name(c: $instance) -> $status {
                // SAFETY: `c` is NULL or a live instance of M.
                let inst = unsafe { instance::<M>(c) };
                guarded(inst, F, allowed::$mask, |inst| $crate::function_list!(@call inst $call))
            }
        } $($rest)* }
    };
    (@call $inst:ident exit_initialization) => { Ok($inst.exit_initialization(F)) };
    (@call $inst:ident terminate) => { Ok($inst.terminate()) };
    (@call $inst:ident reset) => { Ok($inst.reset()) };
    (@call $inst:ident enter_continuous_time_mode) => {{
        $inst.require(F, $crate::Interface::ModelExchange)?;
        Ok($inst.set_machine($crate::MachineState::ContinuousTimeMode))
    }};

    // The whole list: c_api, Functions and the export macro.
    (@generate [$d:tt $version:literal $front_end:ident $export:ident $exports:ident] $(
        $(#[$meta:meta])*
        fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty $body:block
    )*) => {
        #[doc = concat!("Every FMI ", $version, " function, generic over the model")]
        /// (see [`crate::functions`]).
        #[allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
        pub mod c_api {
            use super::*;
            $(
                $(#[$meta])*
                pub unsafe extern "C" fn $name<M: $crate::Model>($($arg: $ty),*) -> $ret {
                    // The function's name, for its messages: from the list, never retyped.
                    #[allow(dead_code)]
                    const F: &str = stringify!($name);
                    $body
                }
            )*
        }

        #[doc = concat!("The FMI ", $version, " functions of one model as function pointers:")]
        /// what a Rust host calls in place of the symbols of the FMU's binary.
        #[allow(non_snake_case)]
        #[derive(Clone, Copy)]
        pub struct Functions {
            $(pub $name: unsafe extern "C" fn($($ty),*) -> $ret,)*
        }

        impl Functions {
            #[doc = concat!("The functions that `", stringify!($export), "!(M)` exports.")]
            pub fn of<M: $crate::Model>() -> Functions {
                Functions {
                    $($name: c_api::$name::<M>,)*
                }
            }
        }

        #[doc = concat!("Generates the exported functions of FMI ", $version, " for `$model`")]
        /// (use once, in a cdylib-only crate): each forwards to the `c_api` function.
        #[macro_export]
        macro_rules! $export {
            ($d model:ty) => {
                #[doc(hidden)]
                pub mod $exports {
                    #![allow(
                        non_snake_case,
                        clippy::missing_safety_doc,
                        clippy::too_many_arguments
                    )]
                    use std::ffi::c_char;
                    use ::$front_end::ffi::*;
                    $(
                        #[unsafe(no_mangle)]
                        pub unsafe extern "C" fn $name($($arg: $ty),*) -> $ret {
                            // SAFETY: the host's arguments are passed on unchanged.
                            unsafe { ::$front_end::c_api::$name::<$d model>($($arg),*) }
                        }
                    )*
                }
            };
        }
    };
}
