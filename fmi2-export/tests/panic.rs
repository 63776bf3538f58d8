//! A panic in model code never unwinds into the host: the call returns
//! fmi2Error with a log line, the instance goes to the error state, and
//! fmi2Reset makes it usable again. The model here panics on purpose.

#![cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]

use std::ffi::{CStr, CString, c_char, c_void};
use std::sync::Mutex;

use fmi2_export::c_api;
use fmi2_export::ffi::{fmi2CallbackFunctions, fmi2Status};
use fmi2_export::fmu_core::testing::{INFO, Panicking};

/// Messages the logger received (one test at a time uses it).
static MESSAGES: Mutex<Vec<(i32, String)>> = Mutex::new(Vec::new());

/// The logger. Stable Rust cannot define a C-variadic function, so this one
/// takes the five fixed arguments only; the glue never passes more, and on
/// the x86_64 and aarch64 C ABIs the fixed arguments of a variadic call are
/// passed as in a plain call.
unsafe extern "C" fn record(
    _env: *mut c_void,
    _name: *const c_char,
    status: fmi2Status,
    _category: *const c_char,
    message: *const c_char,
) {
    let text = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    MESSAGES.lock().unwrap().push((status as i32, text));
}

#[test]
fn a_panic_in_the_model_is_caught_at_the_boundary() {
    let callbacks = fmi2CallbackFunctions {
        // SAFETY: see `record`.
        logger: Some(unsafe {
            std::mem::transmute::<
                unsafe extern "C" fn(
                    *mut c_void,
                    *const c_char,
                    fmi2Status,
                    *const c_char,
                    *const c_char,
                ),
                fmi2_export::ffi::fmi2CallbackLogger,
            >(record)
        }),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let name = CString::new("p").unwrap();
    let guid = CString::new(INFO.guid()).unwrap();
    // Keep the default hook from printing the deliberate panic as if it were a failure.
    std::panic::set_hook(Box::new(|_| {}));
    unsafe {
        let c = c_api::fmi2Instantiate::<Panicking>(
            name.as_ptr(),
            1,
            guid.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            0,
        );
        assert!(!c.is_null());
        let ok = fmi2Status::fmi2OK;
        assert_eq!(
            c_api::fmi2SetupExperiment::<Panicking>(c, 0, 0.0, 0.0, 0, 0.0),
            ok
        );
        assert_eq!(c_api::fmi2EnterInitializationMode::<Panicking>(c), ok);
        assert_eq!(c_api::fmi2ExitInitializationMode::<Panicking>(c), ok);
        assert_eq!(c_api::fmi2DoStep::<Panicking>(c, 0.0, 0.1, 1), ok);

        let vr = [0u32];
        let set = |x: f64| {
            let value = [x];
            c_api::fmi2SetReal::<Panicking>(c, vr.as_ptr(), 1, value.as_ptr())
        };
        assert_eq!(set(1.0), ok);
        MESSAGES.lock().unwrap().clear();
        assert_eq!(
            c_api::fmi2DoStep::<Panicking>(c, 0.1, 0.1, 1),
            fmi2Status::fmi2Error
        );
        let messages = MESSAGES.lock().unwrap().clone();
        assert!(
            messages.iter().any(|(s, m)| *s == 3
                && m.contains("deliberate panic")
                && m.contains("error state")),
            "{messages:?}"
        );
        // In the error state only reset, FMU state and free are allowed.
        assert_eq!(set(0.0), fmi2Status::fmi2Error);
        assert_eq!(
            c_api::fmi2DoStep::<Panicking>(c, 0.1, 0.1, 1),
            fmi2Status::fmi2Error
        );
        assert_eq!(c_api::fmi2Reset::<Panicking>(c), ok);
        assert_eq!(
            c_api::fmi2SetupExperiment::<Panicking>(c, 0, 0.0, 0.0, 0, 0.0),
            ok
        );
        assert_eq!(c_api::fmi2EnterInitializationMode::<Panicking>(c), ok);
        assert_eq!(c_api::fmi2ExitInitializationMode::<Panicking>(c), ok);
        assert_eq!(c_api::fmi2DoStep::<Panicking>(c, 0.0, 0.1, 1), ok);
        c_api::fmi2FreeInstance::<Panicking>(c);
    }
    let _ = std::panic::take_hook();
}
