//! FMU states: what one holds ([`State`]) and its serialized form.
//!
//! A buffer is `header ++ body ++ checksum`: the header and the body are
//! [postcard](https://docs.rs/postcard) encodings of serde-derived structs, the
//! checksum is the CRC-32 (IEEE) of everything before it, little-endian.
//! The header carries a magic, the format version and the model's
//! instantiation token (FMI 2.0: the GUID), so a corrupted buffer, one of an
//! older format and one of another model are all refused with a reason.
//!
//! Why postcard: its wire format is specified and stable since 1.0, it is
//! compact (varint integers, raw little-endian floats), it needs nothing but
//! serde, and it is actively maintained; bincode, the other common serde
//! binary format, is no longer maintained. The checksum guards against
//! corruption, not against crafted contents: a restored state is validated
//! like values that the setters accept.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use model_description::Causality;
use model_description::format_real as g;

use crate::clock::Clock;
use crate::instance::{Interface, MachineState, check_value};
use crate::logging::{Logger, NoSink};
use crate::model::{Experiment, Model};
use crate::values::{Value, Values};

/// The first bytes of every serialized FMU state of this core.
const MAGIC: [u8; 8] = *b"FMUCORE\0";
/// Changes whenever the layout of [`Header`] or [`Body`] changes.
/// Version 2: the time is the start plus the exactly accumulated elapsed time ([`Clock`]).
pub const FORMAT_VERSION: u16 = 2;
const CHECKSUM_BYTES: usize = 4;

#[derive(Serialize, Deserialize)]
struct Header {
    magic: [u8; 8],
    format_version: u16,
    token: String,
}

/// What a snapshot (FMU state) holds: everything that evolves during a run, with the model's
/// part `T`: the model itself in an instance, what it saves ([`Model::Saved`]) in a serialized
/// FMU state, whose body is this struct's serde form: its fields in this order.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct State<T> {
    /// A snapshot only fits an instance of the same interface.
    pub interface: Interface,
    pub machine: MachineState,
    /// The instance's time: the start plus the exactly accumulated steps.
    pub clock: Clock,
    /// The master's view: the communication point of the last step plus its
    /// step size (its start, if it was discarded), as the master computes it.
    pub last_successful_time: f64,
    pub experiment: Experiment,
    /// Calculated values are stale and must be recomputed before a get.
    pub dirty: bool,
    pub terminated: bool,
    pub values: Values,
    pub model: T,
}

impl<T> State<T> {
    /// The same state with `model` as its model's part.
    pub fn with_model<U>(&self, model: U) -> State<U> {
        State {
            interface: self.interface,
            machine: self.machine,
            clock: self.clock,
            last_successful_time: self.last_successful_time,
            experiment: self.experiment,
            dirty: self.dirty,
            terminated: self.terminated,
            values: self.values.clone(),
            model,
        }
    }
}

impl<M: Model> State<M> {
    pub fn start(interface: Interface) -> Self {
        let values = Values::start(M::INFO.variables);
        State {
            model: M::new(&values),
            values,
            interface,
            machine: MachineState::Instantiated,
            clock: Clock::default(),
            last_successful_time: 0.0,
            experiment: Experiment::default(),
            dirty: true,
            terminated: false,
        }
    }

    /// The instance's absolute time.
    pub fn time(&self) -> f64 {
        self.clock.now()
    }
}

/// The content of a buffer: the [`State`] with the model's [`Model::Saved`]. Public so tests
/// can craft buffers ([`read_body`], [`write_body`]); [`deserialize`] validates what it
/// restores.
pub type Body<S> = State<S>;

/// The bytes of `state`, for the model with instantiation token `token`.
pub fn serialize<M: Model>(state: &State<M>, token: &str) -> Result<Vec<u8>, String> {
    write_body(&state.with_model(state.model.save()), token)
}

/// The buffer of `body`: header, body, checksum.
pub fn write_body<S: Serialize>(body: &Body<S>, token: &str) -> Result<Vec<u8>, String> {
    let header = Header {
        magic: MAGIC,
        format_version: FORMAT_VERSION,
        token: token.to_owned(),
    };
    let mut bytes = postcard::to_allocvec(&header).map_err(|e| e.to_string())?;
    bytes.extend(postcard::to_allocvec(body).map_err(|e| e.to_string())?);
    let checksum = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&checksum.to_le_bytes());
    Ok(bytes)
}

/// The state in `buffer`, validated: refused unless it is an intact buffer of
/// this format and model whose contents a run could have produced.
pub fn deserialize<M: Model>(buffer: &[u8], token: &str) -> Result<State<M>, String> {
    restore(read_body::<M::Saved>(buffer, token)?)
}

/// The body of an intact buffer of this format and instantiation token (not
/// yet validated against the model).
pub fn read_body<S: DeserializeOwned>(buffer: &[u8], token: &str) -> Result<Body<S>, String> {
    if buffer.len() < MAGIC.len() + CHECKSUM_BYTES || buffer[..MAGIC.len()] != MAGIC {
        return Err("the buffer is not a serialized FMU state of this FMU (bad header)".into());
    }
    let (content, checksum) = buffer.split_at(buffer.len() - CHECKSUM_BYTES);
    let mut expected = [0u8; CHECKSUM_BYTES];
    expected.copy_from_slice(checksum);
    if crc32fast::hash(content) != u32::from_le_bytes(expected) {
        return Err("the buffer is corrupted or truncated (checksum mismatch)".into());
    }
    let (header, rest): (Header, _) = postcard::take_from_bytes(content)
        .map_err(|e| format!("the buffer's header cannot be read ({e})"))?;
    if header.format_version != FORMAT_VERSION {
        return Err(format!(
            "the buffer has format version {}, this FMU reads version {FORMAT_VERSION}",
            header.format_version
        ));
    }
    if header.token != token {
        return Err(format!(
            "the buffer was serialized by another model (instantiation token {} differs from \
             {token})",
            header.token
        ));
    }
    let (body, rest): (Body<S>, _) = postcard::take_from_bytes(rest)
        .map_err(|e| format!("the buffer's content cannot be read ({e})"))?;
    if !rest.is_empty() {
        return Err(format!(
            "the buffer has {} bytes after its content",
            rest.len()
        ));
    }
    Ok(body)
}

/// The state of a body, validated as a fresh instance is: every value a setter
/// stores passes the setter's checks (type, range, enumeration item, the
/// model's check of Reals), the experiment and the times are what
/// SetupExperiment and the steps produce, a run that has started has
/// parameters its exit of initialization accepts and a model that agrees that
/// it has started, calculated values the buffer calls current are the model's,
/// and the model accepts its own part. The first violation is the error, naming
/// the variable or field and the reason.
fn restore<M: Model>(body: Body<M::Saved>) -> Result<State<M>, String> {
    if !body.machine.belongs_to(body.interface) {
        return Err(format!(
            "the state-machine state {:?} does not belong to {:?}",
            body.machine, body.interface
        ));
    }
    let variables = M::INFO.variables;
    if body.values.len() != variables.len() {
        return Err(format!(
            "the buffer holds {} values, the model has {}",
            body.values.len(),
            variables.len()
        ));
    }
    // The setters' checks ask a model made from the start values, as in a fresh instance.
    let fresh = M::new(&Values::start(variables));
    for (vr, (v, value)) in variables.iter().zip(body.values.as_slice()).enumerate() {
        if !value.fits(v) {
            return Err(format!("the value of {} has the wrong type", v.name));
        }
        // Parameters and inputs must be values a setter would have accepted;
        // calculated values must be the model's (below).
        if v.has_start()
            && let Err(why) = check_value(&fresh, v, vr, *value)
        {
            return Err(format!("invalid value of {} in the buffer: {why}", v.name));
        }
    }
    check_times(&body)?;
    let started = body.machine.is_running_or_ended();
    if started && body.machine != MachineState::Error {
        // The parameters must be a set that the exit of initialization accepts (with
        // the inputs at their start values: inputs are the setters' business, and one
        // may legitimately be too large for the next step).
        let mut values = body.values.clone();
        for (vr, v) in variables.iter().enumerate() {
            if v.causality == Causality::Input {
                values.set(vr, Value::start_of(v));
            }
        }
        let silent = Logger::new(Box::new(NoSink), false);
        M::new(&values)
            .exit_initialization(&mut values, &body.experiment, &silent)
            .map_err(|why| format!("the parameters in the buffer are refused: {}", why.0))?;
    }
    let mut state = body.with_model(M::new(&body.values));
    state
        .model
        .restore(body.model, &state.values)
        .map_err(|e| format!("invalid model state: {e}"))?;
    if !state.dirty {
        check_calculated(&state)?;
    }
    if let Some(model_started) = state.model.run_started() {
        let consistent = match state.machine {
            MachineState::Instantiated => !model_started,
            MachineState::InitializationMode | MachineState::Error => true,
            _ => model_started,
        };
        if !consistent {
            return Err(format!(
                "the model's run has {}started, but the state machine is in {:?}",
                if model_started { "" } else { "not " },
                state.machine
            ));
        }
    }
    Ok(state)
}

/// Calculated values a buffer says are up to date must be those the model computes
/// from the rest of the state (bit for bit: the model is deterministic).
fn check_calculated<M: Model>(state: &State<M>) -> Result<(), String> {
    let mut scratch = state.clone();
    scratch
        .model
        .calculate(&mut scratch.values)
        .map_err(|why| format!("the calculated values cannot be computed: {why}"))?;
    let stored = state.values.as_slice();
    let computed = scratch.values.as_slice();
    let same = |a: &Value, b: &Value| match (a, b) {
        (Value::Float64(a), Value::Float64(b)) => a.to_bits() == b.to_bits(),
        _ => a == b,
    };
    match (0..stored.len()).find(|&vr| !same(&stored[vr], &computed[vr])) {
        None => Ok(()),
        Some(vr) => Err(format!(
            "{} = {} in the buffer, but the model computes {}",
            M::INFO.variables[vr].name,
            shown(stored[vr]),
            shown(computed[vr])
        )),
    }
}

fn shown(value: Value) -> String {
    match value {
        Value::Float64(x) => g(x),
        other => format!("{other:?}"),
    }
}

/// The experiment and times of a body: those SetupExperiment accepts, and
/// (Co-Simulation) a time that starts at the start time and only moves forward (the
/// time since the start is not negative).
fn check_times<S>(body: &Body<S>) -> Result<(), String> {
    let e = &body.experiment;
    let bad = |what: &str, x: f64, why: &str| Err(format!("{what} {} {why}", g(x)));
    if !e.start_time.is_finite() {
        return bad("startTime", e.start_time, "is not a finite number");
    }
    if let Some(stop) = e.stop_time
        && (stop.is_nan() || stop < e.start_time)
    {
        return bad("stopTime", stop, "is not a number at or after startTime");
    }
    if let Some(why) = body.clock.invalid() {
        return Err(format!("the buffer holds {why}"));
    }
    if !body.last_successful_time.is_finite() {
        return bad(
            "the last successful time",
            body.last_successful_time,
            "is not a finite number",
        );
    }
    // Model Exchange: the importer sets the time (SetTime), in any order.
    if body.interface != Interface::CoSimulation {
        return Ok(());
    }
    let clock = &body.clock;
    if clock.start() != e.start_time {
        return bad(
            "the start of the time",
            clock.start(),
            &format!("is not the startTime {}", g(e.start_time)),
        );
    }
    // The last successful time is the master's own t + h, which may differ from the
    // instance's exact time by the master's rounding (it is only required finite).
    if !body.machine.is_running_or_ended() {
        if clock.elapsed() != 0.0 {
            return bad(
                "the time",
                clock.now(),
                "is not the startTime before the run",
            );
        }
    } else if clock.elapsed() < 0.0 {
        return bad("the time", clock.now(), "is before the startTime");
    }
    // A step never ends beyond the stopTime (by more than the slack of a communication point,
    // at most 1e-6 of a step: of the time elapsed).
    if let Some(stop) = e.stop_time {
        let now = clock.now();
        let slack = 1e-6 * clock.elapsed() + 2.0 * f64::EPSILON * now.abs().max(stop.abs());
        if now > stop + slack {
            return bad(
                "the time",
                now,
                &format!("is after the stopTime {}: no run gets there", g(stop)),
            );
        }
    }
    Ok(())
}
