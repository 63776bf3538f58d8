//! What both FMI front ends do at the C boundary, written once: C arrays and
//! strings into slices and text, the panic guard around every call on an
//! instance, and the errors that name a bad argument. A front end keeps only
//! what its standard's C types make its own (the status enum, the callbacks).

use std::ffi::{CStr, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::fmu_states::Handle;
use crate::instance::{Instance, Mask};
use crate::logging::Status;
use crate::model::Model;

/// A slice from a C array; `None` if `ptr` is NULL while `n > 0` (or `n` is absurd).
///
/// # Safety
/// Unless NULL, `ptr` points to `n` readable elements that outlive `'a`.
pub unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if ptr.is_null() || n > isize::MAX as usize / size_of::<T>().max(1) {
        None
    } else {
        // SAFETY: per the contract.
        Some(unsafe { std::slice::from_raw_parts(ptr, n) })
    }
}

/// # Safety
/// Unless NULL, `ptr` points to `n` writable elements that outlive `'a`.
pub unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if ptr.is_null() || n > isize::MAX as usize / size_of::<T>().max(1) {
        None
    } else {
        // SAFETY: per the contract.
        Some(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
    }
}

/// A string argument: NULL, bytes that are not UTF-8, or text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Text<'a> {
    Null,
    NotUtf8(&'a [u8]),
    Str(&'a str),
}

impl<'a> Text<'a> {
    pub fn ok(self) -> Option<&'a str> {
        match self {
            Text::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The text, or why the string argument `argument` is unusable (for a message).
    pub fn text(self, argument: &str) -> Result<&'a str, String> {
        match self {
            Text::Str(s) => Ok(s),
            Text::Null => Err(format!("{argument} is NULL")),
            Text::NotUtf8(bytes) => Err(format!(
                "{argument} is not valid UTF-8 (read with replacement characters: \"{}\")",
                String::from_utf8_lossy(bytes)
            )),
        }
    }
}

/// # Safety
/// Unless NULL, `ptr` is a NUL-terminated string that outlives `'a`.
pub unsafe fn c_str<'a>(ptr: *const c_char) -> Text<'a> {
    if ptr.is_null() {
        Text::Null
    } else {
        // SAFETY: per the contract.
        let bytes = unsafe { CStr::from_ptr(ptr) }.to_bytes();
        match std::str::from_utf8(bytes) {
            Ok(s) => Text::Str(s),
            Err(_) => Text::NotUtf8(bytes),
        }
    }
}

/// An error naming the NULL argument.
pub fn null_argument<M: Model>(inst: &Instance<M>, function: &str, argument: &str) -> Status {
    inst.fail(
        Status::Error,
        &format!("{function}: argument {argument} is NULL"),
    )
}

/// `value`, or an error naming the NULL argument.
pub fn need<M: Model, T>(
    inst: &Instance<M>,
    function: &str,
    argument: &str,
    value: Option<T>,
) -> Result<T, Status> {
    value.ok_or_else(|| null_argument(inst, function, argument))
}

/// The arrays of a derivative call, as the host passed them (NULL is `None`).
pub struct DerivativeArrays<'a> {
    pub unknowns: Option<&'a [u32]>,
    pub knowns: Option<&'a [u32]>,
    pub seed: Option<&'a [f64]>,
    pub out: Option<&'a mut [f64]>,
}

/// The arrays of a derivative call from the host's pointers and lengths.
///
/// # Safety
/// Each pointer is NULL or holds the number of elements given with it.
pub unsafe fn derivative_arrays<'a>(
    (unknowns, n_unknowns): (*const u32, usize),
    (knowns, n_knowns): (*const u32, usize),
    (seed, n_seed): (*const f64, usize),
    (out, n_out): (*mut f64, usize),
) -> DerivativeArrays<'a> {
    // SAFETY: per the contract.
    unsafe {
        DerivativeArrays {
            unknowns: slice(unknowns, n_unknowns),
            knowns: slice(knowns, n_knowns),
            seed: slice(seed, n_seed),
            out: slice_mut(out, n_out),
        }
    }
}

/// A derivative call of either standard: each array checked (`names` are the
/// standard's names of the four, for the error of a NULL one), then `lengths`
/// (the standard's checks of the array lengths), then the product.
pub fn derivative<M: Model>(
    inst: &mut Instance<M>,
    function: &str,
    product: crate::Product,
    names: [&str; 4],
    arrays: DerivativeArrays,
    lengths: impl FnOnce(&Instance<M>) -> Result<(), Status>,
) -> Result<Status, Status> {
    let unknowns = need(inst, function, names[0], arrays.unknowns)?;
    let knowns = need(inst, function, names[1], arrays.knowns)?;
    let seed = need(inst, function, names[2], arrays.seed)?;
    let out = need(inst, function, names[3], arrays.out)?;
    lengths(inst)?;
    Ok(inst.derivative(function, product, unknowns, knowns, seed, out))
}

/// The category names of a SetDebugLogging call (`pointers` is NULL when `n > 0`
/// without an array); an error names the first one that is NULL or not UTF-8.
///
/// # Safety
/// Each element of `pointers` is NULL or a NUL-terminated string that outlives `'a`.
pub unsafe fn category_names<'a, M: Model>(
    inst: &Instance<M>,
    function: &str,
    pointers: Option<&[*const c_char]>,
) -> Result<Vec<&'a str>, Status> {
    let pointers = need(inst, function, "categories", pointers)?;
    let mut names = Vec::with_capacity(pointers.len());
    for (i, &p) in pointers.iter().enumerate() {
        // SAFETY: per the contract.
        let name = unsafe { c_str(p) }.text(&format!("categories[{i}]"));
        names.push(name.map_err(|why| inst.fail(Status::Error, &format!("{function}: {why}")))?);
    }
    Ok(names)
}

/// The handle of an FMU state pointer of the host (NULL: none). The pointer is
/// never dereferenced: the instance finds its FMU states by handle.
pub fn handle<T>(state: *mut T) -> Option<Handle> {
    (!state.is_null()).then(|| state.addr())
}

/// The opaque pointer the host receives for an FMU state.
pub fn state_pointer<T>(handle: Handle) -> *mut T {
    std::ptr::without_provenance_mut(handle)
}

fn panic_text(payload: Box<dyn std::any::Any + Send>) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic".into())
}

/// Runs `body` on the instance, if the call is allowed in its state (`mask`),
/// inside `catch_unwind`: a panic puts the instance in the error state and
/// returns an error, it never unwinds into the host. A NULL instance is an
/// error (there is no logger to say so). The status is returned as the front
/// end's C status `S`.
pub fn guarded<M: Model, S: From<Status>>(
    inst: Option<&mut Instance<M>>,
    function: &'static str,
    mask: Mask,
    body: impl FnOnce(&mut Instance<M>) -> Result<Status, Status>,
) -> S {
    let Some(inst) = inst else {
        return Status::Error.into();
    };
    let result = catch_unwind(AssertUnwindSafe(|| {
        inst.log_call(|| format!("{function} in state {:?}", inst.machine()));
        inst.check_state(function, mask)?;
        body(&mut *inst)
    }));
    match result {
        Ok(Ok(status) | Err(status)) => status.into(),
        Err(payload) => {
            inst.poison(function, &panic_text(payload));
            Status::Error.into()
        }
    }
}

/// A function of a capability this FMU declares absent: legal as a no-op for
/// an empty request (`n = 0`), otherwise an error naming the capability.
pub fn unsupported<M: Model>(
    inst: &Instance<M>,
    function: &str,
    n: usize,
    capability: &str,
) -> Result<Status, Status> {
    if n == 0 {
        Ok(Status::Ok)
    } else {
        Err(inst.fail(
            Status::Error,
            &format!("{function}: not supported ({capability})"),
        ))
    }
}
