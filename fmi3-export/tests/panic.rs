//! The FMI 3.0 front end never lets a panic unwind into the host: the call
//! returns fmi3Error with a log line, the instance goes to the error state,
//! and fmi3Reset makes it usable again. The model here panics on purpose.

use std::ffi::{CStr, CString, c_char, c_void};
use std::sync::Mutex;

use fmi3_export::c_api;
use fmi3_export::ffi::fmi3Status;
use fmi3_export::fmu_core::testing::{INFO, Panicking};

/// Messages the logger received; the tests take turns with [`ONE_AT_A_TIME`].
static MESSAGES: Mutex<Vec<(fmi3Status, String)>> = Mutex::new(Vec::new());
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// FMI 3.0's logger: not variadic, so a plain Rust callback.
unsafe extern "C" fn record(
    _env: *mut c_void,
    status: fmi3Status,
    _category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: the front end passes a NUL-terminated message.
    let text = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    MESSAGES.lock().unwrap().push((status, text));
}

/// fmi3InstantiateCoSimulation of the panicking model, with `token` and the recording logger.
fn instantiate(token: &CStr) -> fmi3_export::ffi::fmi3Instance {
    let name = CString::new("p").unwrap();
    // SAFETY: the arguments follow the FMI 3.0 contract.
    unsafe {
        c_api::fmi3InstantiateCoSimulation::<Panicking>(
            name.as_ptr(),
            token.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            Some(record),
            None,
        )
    }
}

#[test]
fn a_panic_in_the_model_is_caught_at_the_boundary() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let token = CString::new(INFO.guid()).unwrap();
    let ok = fmi3Status::fmi3OK;
    let error = fmi3Status::fmi3Error;
    // Keep the default hook from printing the deliberate panic as if it were a failure.
    std::panic::set_hook(Box::new(|_| {}));
    // SAFETY: the arguments follow the FMI 3.0 contract; `c` is freed once at the end.
    unsafe {
        let c = instantiate(&token);
        assert!(!c.is_null());
        let start = || {
            assert_eq!(
                c_api::fmi3EnterInitializationMode::<Panicking>(c, false, 0.0, 0.0, false, 0.0),
                ok
            );
            assert_eq!(c_api::fmi3ExitInitializationMode::<Panicking>(c), ok);
        };
        let step = |t: f64| {
            let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
            c_api::fmi3DoStep::<Panicking>(
                c,
                t,
                0.1,
                true,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        let set = |x: f64| {
            let (vr, value) = ([0u32], [x]);
            c_api::fmi3SetFloat64::<Panicking>(c, vr.as_ptr(), 1, value.as_ptr(), 1)
        };
        start();
        assert_eq!(step(0.0), ok);
        assert_eq!(set(1.0), ok);
        MESSAGES.lock().unwrap().clear();
        assert_eq!(step(0.1), error);
        let messages = MESSAGES.lock().unwrap().clone();
        assert!(
            messages.iter().any(|(s, m)| *s == error
                && m.contains("deliberate panic")
                && m.contains("error state")),
            "{messages:?}"
        );
        // In the error state only reset, FMU state and free are allowed.
        assert_eq!(set(0.0), error);
        assert_eq!(step(0.1), error);
        assert_eq!(c_api::fmi3Reset::<Panicking>(c), ok);
        start();
        assert_eq!(step(0.0), ok);
        c_api::fmi3FreeInstance::<Panicking>(c);
    }
    let _ = std::panic::take_hook();
}

#[test]
fn a_wrong_instantiation_token_is_refused_with_the_reason() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let token = CString::new("{not-this-model}").unwrap();
    MESSAGES.lock().unwrap().clear();
    let c = instantiate(&token);
    assert!(c.is_null());
    let messages = MESSAGES.lock().unwrap().clone();
    assert!(
        messages
            .iter()
            .any(|(_, m)| m.contains("instantiationToken {not-this-model} does not match")),
        "{messages:?}"
    );
}
