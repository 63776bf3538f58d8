//! What the function bodies of [`crate::functions`] share: turning C arguments
//! into Rust ones, running a call on an instance with its panic guard, the
//! logger callback, and the steps of the calls too long for the table.

use std::ffi::{CString, c_int};

use fmu_core::{Category, Instance, Interface, LogSink, Logger, Model, NoSink, Status, boundary};

use crate::ffi::*;

/// The C status of a core status.
impl From<Status> for fmi2Status {
    fn from(status: Status) -> Self {
        match status {
            Status::Ok => fmi2Status::fmi2OK,
            Status::Warning => fmi2Status::fmi2Warning,
            Status::Discard => fmi2Status::fmi2Discard,
            Status::Error => fmi2Status::fmi2Error,
            Status::Fatal => fmi2Status::fmi2Fatal,
        }
    }
}

/// `fmi2Boolean` to `bool`: any non-zero value is true.
pub fn boolean(b: fmi2Boolean) -> bool {
    b != FMI2_FALSE
}

pub fn c_boolean(b: bool) -> fmi2Boolean {
    if b { FMI2_TRUE } else { FMI2_FALSE }
}

pub use fmu_core::boundary::{
    Text, c_str, category_names, derivative, derivative_arrays, guarded, handle, need,
    null_argument, slice, slice_mut, state_pointer,
};

/// The instance behind `c`.
///
/// # Safety
/// `c` is NULL or a pointer returned by fmi2Instantiate for the same `M`, not yet freed,
/// and no other reference to it is alive (FMI 2.0: calls on one instance are not concurrent).
pub unsafe fn instance<'a, M: Model>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
    // SAFETY: per the contract.
    unsafe { c.cast::<Instance<M>>().as_mut() }
}

/// The host's logger callback, for one instance (a host without one gets [`NoSink`]).
struct Callback {
    logger: fmi2CallbackLogger,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
}

/// Turns text into a C string that printf-style formatting prints verbatim.
fn c_message(text: &str) -> CString {
    let escaped: String = text
        .chars()
        .filter(|&c| c != '\0')
        .flat_map(|c| {
            let doubled = c == '%';
            std::iter::once(c).chain(doubled.then_some('%'))
        })
        .collect();
    CString::new(escaped).unwrap_or_default()
}

impl LogSink for Callback {
    fn emit(&self, status: Status, category: Category, message: &str) {
        let category = c_message(category.name());
        let text = c_message(message);
        // SAFETY: the host gave us this callback for this purpose; every
        // string is NUL-terminated and outlives the call, and the message has
        // no conversion specifications left, so no variadic argument is read.
        unsafe {
            (self.logger)(
                self.environment,
                self.instance_name.as_ptr(),
                status.into(),
                category.as_ptr(),
                text.as_ptr(),
            )
        };
    }
}

/// The instance name as the logger callback shows it (lossily if it is not UTF-8).
fn shown(name: Text) -> String {
    match name {
        Text::Str(s) => s.to_owned(),
        Text::NotUtf8(bytes) => String::from_utf8_lossy(bytes).into_owned(),
        Text::Null => "?".to_owned(),
    }
}

/// fmi2Instantiate, with its arguments converted.
pub fn instantiate<M: Model>(
    instance_name: Text,
    fmu_type: c_int,
    guid: Text,
    resource_location: Text,
    callbacks: Option<fmi2CallbackFunctions>,
    logging_on: bool,
) -> Option<Box<Instance<M>>> {
    let callbacks = callbacks?;
    let sink: Box<dyn LogSink> = match callbacks.logger {
        Some(logger) => Box::new(Callback {
            logger,
            environment: callbacks.component_environment,
            instance_name: CString::new(shown(instance_name)).unwrap_or_default(),
        }),
        None => Box::new(NoSink),
    };
    let logger = Logger::new(sink, logging_on);
    let reject = |why: String| {
        logger.error(&format!("fmi2Instantiate: {why}"));
        None
    };
    if let Err(why) = instance_name.text("instanceName") {
        return reject(why);
    }
    let interface = match fmu_type {
        FMI2_CO_SIMULATION => Interface::CoSimulation,
        FMI2_MODEL_EXCHANGE if M::INFO.capabilities.model_exchange => Interface::ModelExchange,
        FMI2_MODEL_EXCHANGE => {
            return reject(format!(
                "{} implements Co-Simulation only (fmuType = fmi2ModelExchange)",
                M::INFO.model_identifier
            ));
        }
        other => return reject(format!("unknown fmuType {other}")),
    };
    let expected = M::token();
    match guid.text("fmuGUID") {
        Ok(guid) if guid == expected => {}
        Ok(guid) => {
            return reject(format!(
                "GUID {guid} does not match {expected} of this binary \
                 (modelDescription.xml and binary come from different builds)"
            ));
        }
        Err(why) => return reject(format!("{why}; this binary's GUID is {expected}")),
    }
    // The model needs no resources; accept the two URI spellings of FMI 2.0.
    match resource_location {
        Text::Str(location) if !location.starts_with("file:") => logger.warning(&format!(
            "fmi2Instantiate: fmuResourceLocation \"{location}\" is not a file: URI; \
             it is not used by this model"
        )),
        Text::NotUtf8(_) => logger.warning(&format!(
            "fmi2Instantiate: {}; it is not used by this model",
            resource_location.text("fmuResourceLocation").unwrap_err()
        )),
        _ => {}
    }
    Some(Box::new(Instance::<M>::new(logger, interface)))
}

/// Functions of Co-Simulation capabilities this FMU declares absent (see
/// [`fmu_core::boundary::unsupported`]).
pub fn unsupported<M: Model>(
    inst: &Instance<M>,
    function: &str,
    n: usize,
    capability: &str,
) -> Result<Status, Status> {
    inst.require(function, Interface::CoSimulation)?;
    boundary::unsupported(inst, function, n, capability)
}

/// fmi2GetXxxStatus: `answer` is the value of the status kind, if provided;
/// other kinds answer fmi2Discard, as the standard asks for information that
/// is not available.
pub fn get_status<M: Model, T>(
    inst: &Instance<M>,
    function: &str,
    kind: c_int,
    value: Option<&mut T>,
    answer: Option<T>,
) -> Result<Status, Status> {
    inst.require(function, Interface::CoSimulation)?;
    let value = need(inst, function, "value", value)?;
    match answer {
        Some(v) => {
            *value = v;
            Ok(Status::Ok)
        }
        None => Err(inst.fail(
            Status::Discard,
            &format!("{function}: status kind {kind} is not provided (doStep is synchronous)"),
        )),
    }
}

/// fmi2GetString / fmi2SetString: the models have no String variables, so
/// any value reference is an error, and nvr = 0 is fine.
pub fn strings<M: Model>(
    inst: &Instance<M>,
    function: &str,
    vrs: Option<&[fmi2ValueReference]>,
    value_is_null: bool,
) -> Result<Status, Status> {
    let vrs = need(inst, function, "vr", vrs)?;
    if !vrs.is_empty() && value_is_null {
        return Err(null_argument(inst, function, "value"));
    }
    match vrs.first() {
        None => Ok(Status::Ok),
        Some(&vr) => {
            let what = match M::INFO.variables.get(vr as usize) {
                Some(v) => format!(
                    "variable {} is of type {}, not String",
                    v.name,
                    v.value_type().name()
                ),
                None => format!("unknown value reference {vr}"),
            };
            Err(inst.fail(
                Status::Error,
                &format!("{function}: {what} (the model has no String variables)"),
            ))
        }
    }
}
