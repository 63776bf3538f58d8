//! What the function bodies of [`crate::functions`] share: turning C arguments
//! into Rust ones, running a call on an instance with its panic guard, the
//! logger callback, and the steps of the calls too long for the table.

use std::ffi::CString;

use fmu_core::{Category, Instance, Interface, LogSink, Logger, Model, NoSink, Status, Value};
use model_description::{Kind, ValueType};

use crate::ffi::*;

/// The C status of a core status.
impl From<Status> for fmi3Status {
    fn from(status: Status) -> Self {
        match status {
            Status::Ok => fmi3Status::fmi3OK,
            Status::Warning => fmi3Status::fmi3Warning,
            Status::Discard => fmi3Status::fmi3Discard,
            Status::Error => fmi3Status::fmi3Error,
            Status::Fatal => fmi3Status::fmi3Fatal,
        }
    }
}

/// `fmi3Boolean` is C's `bool`: the identity, named as FMI 2.0's conversion is,
/// for the functions both standards share.
pub fn boolean(b: fmi3Boolean) -> bool {
    b
}

/// The identity, as [`boolean`].
pub fn c_boolean(b: bool) -> fmi3Boolean {
    b
}

pub use fmu_core::boundary::{
    Text, c_str, category_names, derivative, derivative_arrays, guarded, handle, need,
    null_argument, slice, slice_mut, state_pointer, unsupported,
};

/// An array of `fmi3Boolean` from the host, read as bytes (non-zero = true).
///
/// # Safety
/// As [`slice`].
pub unsafe fn boolean_values<'a>(ptr: *const fmi3Boolean, n: usize) -> Option<&'a [u8]> {
    // SAFETY: C's bool is one byte; per the contract of `slice`.
    unsafe { slice(ptr.cast::<u8>(), n) }
}

/// The instance behind `c`.
///
/// # Safety
/// `c` is NULL or a pointer returned by an fmi3Instantiate function for the
/// same `M`, not yet freed, and no other reference to it is alive.
pub unsafe fn instance<'a, M: Model>(c: fmi3Instance) -> Option<&'a mut Instance<M>> {
    // SAFETY: per the contract.
    unsafe { c.cast::<Instance<M>>().as_mut() }
}

/// Why an array of values is as long as its array of value references: no
/// variable has a `Dimension` (the reason the length checks give).
pub const SCALARS: &str = "every variable is a scalar";

/// The host's logger callback, for one instance (a host without one gets [`NoSink`]).
struct Callback {
    log_message: fmi3LogMessageCallback,
    environment: fmi3InstanceEnvironment,
}

/// A C string of `text` (without the NULs it may contain).
fn c_message(text: &str) -> CString {
    CString::new(text.replace('\0', "")).unwrap_or_default()
}

impl LogSink for Callback {
    fn emit(&self, status: Status, category: Category, message: &str) {
        let category = c_message(category.name());
        let text = c_message(message);
        // SAFETY: the host gave us this callback for this purpose; both strings
        // are NUL-terminated and outlive the call (FMI 3.0's logger is not variadic).
        unsafe {
            (self.log_message)(
                self.environment,
                status.into(),
                category.as_ptr(),
                text.as_ptr(),
            )
        };
    }
}

/// The host's logging arguments of an fmi3Instantiate* function.
pub struct HostLogger {
    pub environment: fmi3InstanceEnvironment,
    pub log_message: Option<fmi3LogMessageCallback>,
    pub logging_on: bool,
}

/// The body of an fmi3Instantiate* function: the new instance, or NULL with the
/// reason logged. `refusal` is why the interface cannot be instantiated with the
/// arguments given, if so.
///
/// # Safety
/// The strings are NULL or NUL-terminated.
pub unsafe fn instantiate<M: Model>(
    function: &str,
    interface: Interface,
    instance_name: fmi3String,
    token: fmi3String,
    host: HostLogger,
    refusal: Option<String>,
) -> fmi3Instance {
    std::panic::catch_unwind(|| {
        // SAFETY: per the contract.
        let (name, token) = unsafe { (c_str(instance_name), c_str(token)) };
        checked_instance::<M>(function, interface, name, token, host, refusal)
            .map_or(std::ptr::null_mut(), |inst| Box::into_raw(inst).cast())
    })
    .unwrap_or(std::ptr::null_mut())
}

/// The instance the arguments of an fmi3Instantiate* function ask for, if they are right.
fn checked_instance<M: Model>(
    function: &str,
    interface: Interface,
    instance_name: Text,
    token: Text,
    host: HostLogger,
    refusal: Option<String>,
) -> Option<Box<Instance<M>>> {
    let sink: Box<dyn LogSink> = match host.log_message {
        Some(log_message) => Box::new(Callback {
            log_message,
            environment: host.environment,
        }),
        None => Box::new(NoSink),
    };
    let logger = Logger::new(sink, host.logging_on);
    let reject = |why: String| {
        logger.error(&format!("{function}: {why}"));
        None
    };
    if let Some(why) = refusal {
        return reject(why);
    }
    match instance_name.text("instanceName") {
        Ok(name) if name.trim().is_empty() => return reject("instanceName is empty".into()),
        Ok(_) => {}
        Err(why) => return reject(why),
    }
    if interface == Interface::ModelExchange && !M::INFO.capabilities.model_exchange {
        return reject(format!(
            "{} implements Co-Simulation only",
            M::INFO.model_identifier
        ));
    }
    let expected = M::token();
    match token.text("instantiationToken") {
        Ok(token) if token == expected => {}
        Ok(token) => {
            return reject(format!(
                "instantiationToken {token} does not match {expected} of this binary \
                 (modelDescription.xml and binary come from different builds)"
            ));
        }
        Err(why) => return reject(format!("{why}; this binary's token is {expected}")),
    }
    Some(Box::new(Instance::<M>::new(logger, interface)))
}

/// The value reference of the independent variable `time` (after the table).
pub fn time_vr<M: Model>() -> u32 {
    M::INFO.time_value_reference() as u32
}

/// Checks that every value reference is a variable of the FMI 3.0 type
/// `type_name`: `accepts` tells which table kinds that type covers.
fn check_type<M: Model>(
    inst: &Instance<M>,
    function: &str,
    type_name: &str,
    vrs: &[u32],
    accepts: impl Fn(&Kind) -> bool,
) -> Result<(), Status> {
    for &vr in vrs {
        let actual = match M::INFO.variables.get(vr as usize) {
            Some(v) if accepts(&v.kind) => continue,
            Some(v) => format!(
                "variable {} (value reference {vr}) is of type {}",
                v.name,
                fmi3_type(&v.kind)
            ),
            None if vr == time_vr::<M>() => {
                format!("time (value reference {vr}) is of type Float64")
            }
            None => format!(
                "unknown value reference {vr} (the model has value references 0 to {})",
                time_vr::<M>()
            ),
        };
        return Err(inst.fail(
            Status::Error,
            &format!("{function}: {actual}, not {type_name}"),
        ));
    }
    Ok(())
}

/// The FMI 3.0 type name of a table kind.
fn fmi3_type(kind: &Kind) -> &'static str {
    match kind {
        Kind::Real { .. } => "Float64",
        Kind::Integer { .. } => "Int32",
        Kind::Boolean { .. } => "Boolean",
        Kind::Enumeration { .. } => "Enumeration (Int64)",
    }
}

/// fmi3GetFloat64: the table's Float64 variables and the independent variable time.
pub fn get_float64<M: Model>(
    inst: &mut Instance<M>,
    function: &str,
    vrs: &[u32],
    out: &mut [f64],
) -> Result<Status, Status> {
    let time = time_vr::<M>();
    if !vrs.contains(&time) {
        return Ok(inst.get(function, ValueType::Real, vrs, out, real));
    }
    let others: Vec<u32> = vrs.iter().copied().filter(|&vr| vr != time).collect();
    let mut values = vec![0.0; others.len()];
    let status = inst.get(function, ValueType::Real, &others, &mut values, real);
    if status > Status::Warning {
        return Err(status);
    }
    let mut values = values.into_iter();
    for (slot, &vr) in out.iter_mut().zip(vrs) {
        *slot = if vr == time {
            inst.state.time()
        } else {
            values.next().unwrap_or(f64::NAN)
        };
    }
    Ok(status)
}

fn real(v: Value) -> f64 {
    match v {
        Value::Float64(x) => x,
        _ => f64::NAN,
    }
}

/// fmi3SetFloat64: time is not settable this way (Model Exchange: fmi3SetTime).
pub fn set_float64<M: Model>(
    inst: &mut Instance<M>,
    function: &str,
    vrs: &[u32],
    values: &[f64],
) -> Result<Status, Status> {
    if vrs.contains(&time_vr::<M>()) {
        return Err(inst.fail(
            Status::Error,
            &format!("{function}: cannot set time: it is the independent variable"),
        ));
    }
    Ok(inst.set(function, ValueType::Real, vrs, |i| {
        Value::Float64(values[i])
    }))
}

/// fmi3GetInt32 / fmi3GetInt64: Int32 variables are the table's Integers, Int64
/// ones its Enumerations (FMI 3.0 accesses enumerations as Int64).
pub fn get_integers<M: Model, T: From<i32>>(
    inst: &mut Instance<M>,
    function: &str,
    enumerations: bool,
    vrs: &[u32],
    out: &mut [T],
) -> Result<Status, Status> {
    let (name, accepts) = integer_type(enumerations);
    check_type(inst, function, name, vrs, accepts)?;
    Ok(
        inst.get(function, ValueType::Integer, vrs, out, |v| match v {
            Value::Int32(x) => T::from(x),
            _ => T::from(0),
        }),
    )
}

/// fmi3SetInt32 / fmi3SetInt64 (see [`get_integers`]); an Int64 outside the
/// range of the table's 32-bit values is refused.
pub fn set_integers<M: Model, T: Copy + TryInto<i32> + std::fmt::Display>(
    inst: &mut Instance<M>,
    function: &str,
    enumerations: bool,
    vrs: &[u32],
    values: &[T],
) -> Result<Status, Status> {
    let (name, accepts) = integer_type(enumerations);
    check_type(inst, function, name, vrs, accepts)?;
    let mut converted = Vec::with_capacity(values.len());
    for (&value, &vr) in values.iter().zip(vrs) {
        match value.try_into() {
            Ok(v) => converted.push(v),
            Err(_) => {
                let variable = M::INFO.variables[vr as usize].name;
                return Err(inst.fail(
                    Status::Error,
                    &format!("{function}: invalid value for {variable}: {value} is not an item of its enumeration; nothing was set"),
                ));
            }
        }
    }
    Ok(inst.set(function, ValueType::Integer, vrs, |i| {
        Value::Int32(converted[i])
    }))
}

fn integer_type(enumerations: bool) -> (&'static str, fn(&Kind) -> bool) {
    if enumerations {
        ("Int64 (an Enumeration)", |k| {
            matches!(k, Kind::Enumeration { .. })
        })
    } else {
        ("Int32", |k| matches!(k, Kind::Integer { .. }))
    }
}

/// The getters and setters of the FMI 3.0 types no variable has (Float32,
/// Int8 ... UInt64, String, Binary, Clock): nvr = 0 is fine, any value
/// reference an error naming the variable's actual type.
pub fn no_variables_of<M: Model>(
    inst: &Instance<M>,
    function: &str,
    type_name: &str,
    vrs: Option<&[u32]>,
) -> Result<Status, Status> {
    let vrs = need(inst, function, "valueReferences", vrs)?;
    check_type(inst, function, type_name, vrs, |_| false)?;
    Ok(Status::Ok)
}
