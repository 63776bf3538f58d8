//! FMU states owned by their instance.
//!
//! The host receives an opaque [`Handle`] for each FMU state (GetFMUstate,
//! DeSerializeFMUstate) and gives it back to set, serialize or free the state.
//! The instance keeps the states themselves and looks a handle up among its
//! own: a handle of another instance, one already freed or any other number
//! is refused with a reason instead of being dereferenced, and the states the
//! host never freed are freed with the instance (FreeInstance). Both front
//! ends use these methods; only the C pointer type of a handle is theirs.

use crate::instance::Instance;
use crate::logging::Status;
use crate::model::Model;
use crate::snapshot;
use crate::snapshot::State;

/// What the host holds for an FMU state: the address of the state in the
/// instance's memory, as a number (never dereferenced: it is only compared).
/// The addresses of live states differ, so a handle names one state of one
/// instance; a freed state's address may be reused by a later state.
pub type Handle = usize;

/// The FMU states of one instance.
pub struct FmuStates<M> {
    states: Vec<Box<State<M>>>,
}

impl<M> Default for FmuStates<M> {
    fn default() -> Self {
        FmuStates { states: Vec::new() }
    }
}

impl<M> FmuStates<M> {
    fn handle(state: &State<M>) -> Handle {
        std::ptr::from_ref(state).addr()
    }

    fn position(&self, handle: Handle) -> Option<usize> {
        self.states.iter().position(|s| Self::handle(s) == handle)
    }

    /// How many FMU states the instance holds (for tests of the ownership).
    pub fn len(&self) -> usize {
        self.states.len()
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    fn push(&mut self, state: State<M>) -> Handle {
        let boxed = Box::new(state);
        let handle = Self::handle(&boxed);
        self.states.push(boxed);
        handle
    }
}

impl<M: Model> Instance<M> {
    /// The index of the FMU state `handle`, or an error saying it is not one of this instance.
    fn fmu_state_index(&self, function: &str, handle: Handle) -> Result<usize, Status> {
        self.fmu_states.position(handle).ok_or_else(|| {
            self.fail(
                Status::Error,
                &format!(
                    "{function}: FMUstate {handle:#x} is not an FMU state of this instance \
                     (already freed, or made by another instance)"
                ),
            )
        })
    }

    /// GetFMUstate: a snapshot into the existing FMU state `existing`, or into a new one.
    pub fn get_fmu_state(
        &mut self,
        function: &str,
        existing: Option<Handle>,
    ) -> Result<Handle, Status> {
        match existing {
            Some(handle) => {
                let i = self.fmu_state_index(function, handle)?;
                (*self.fmu_states.states[i]).clone_from(&self.state);
                Ok(handle)
            }
            None => Ok(self.fmu_states.push(self.state.clone())),
        }
    }

    /// SetFMUstate. The state was taken from this instance or validated when it
    /// was deserialized, so it is one this instance can be in.
    pub fn set_fmu_state(&mut self, function: &str, handle: Handle) -> Result<Status, Status> {
        let i = self.fmu_state_index(function, handle)?;
        self.state.clone_from(&self.fmu_states.states[i]);
        Ok(Status::Ok)
    }

    /// FreeFMUstate.
    pub fn free_fmu_state(&mut self, function: &str, handle: Handle) -> Result<Status, Status> {
        let i = self.fmu_state_index(function, handle)?;
        self.fmu_states.states.swap_remove(i);
        Ok(Status::Ok)
    }

    /// The serialized bytes of the FMU state `handle` (SerializedFMUstateSize, SerializeFMUstate).
    pub fn serialize_fmu_state(&self, function: &str, handle: Handle) -> Result<Vec<u8>, Status> {
        let i = self.fmu_state_index(function, handle)?;
        snapshot::serialize(&self.fmu_states.states[i], M::token())
            .map_err(|why| self.fail(Status::Error, &format!("{function}: {why}")))
    }

    /// SerializeFMUstate into the host's buffer `out`.
    pub fn serialize_fmu_state_into(
        &self,
        function: &str,
        handle: Handle,
        out: &mut [u8],
    ) -> Result<Status, Status> {
        let bytes = self.serialize_fmu_state(function, handle)?;
        if out.len() < bytes.len() {
            return Err(self.fail(
                Status::Error,
                &format!(
                    "{function}: buffer of {} bytes is too small, {} needed",
                    out.len(),
                    bytes.len()
                ),
            ));
        }
        out[..bytes.len()].copy_from_slice(&bytes);
        Ok(Status::Ok)
    }

    /// DeSerializeFMUstate: the validated state of `bytes` into the existing FMU
    /// state `existing` or a new one. A refused buffer changes nothing.
    pub fn deserialize_fmu_state(
        &mut self,
        function: &str,
        bytes: &[u8],
        existing: Option<Handle>,
    ) -> Result<Handle, Status> {
        let target = existing
            .map(|handle| self.fmu_state_index(function, handle))
            .transpose()?;
        let refuse = |why: String| self.fail(Status::Error, &format!("{function}: {why}"));
        let state = snapshot::deserialize::<M>(bytes, M::token()).map_err(refuse)?;
        if state.interface != self.interface {
            return Err(refuse(format!(
                "the buffer holds the state of a {:?} instance, this one is {:?}",
                state.interface, self.interface
            )));
        }
        match (target, existing) {
            (Some(i), Some(handle)) => {
                *self.fmu_states.states[i] = state;
                Ok(handle)
            }
            _ => Ok(self.fmu_states.push(state)),
        }
    }
}

/// Test support for the models' restore checks: the current FMU state of `inst`
/// serialized, changed by `forge` and written back with a fresh checksum (a
/// forgery the checksum cannot catch), then deserialized into a new and into an
/// existing FMU state. Returns why the forgery was refused, after checking that
/// both calls failed and left the instance, its FMU states and the target
/// unchanged; panics otherwise (never called across the C ABI).
#[doc(hidden)]
pub fn forgery_refusal<M: Model>(
    inst: &mut Instance<M>,
    forge: impl FnOnce(&mut snapshot::Body<M::Saved>),
) -> String {
    let token = M::token();
    let target = inst.get_fmu_state("get", None).expect("GetFMUstate");
    let valid = inst
        .serialize_fmu_state("serialize", target)
        .expect("serialize");
    let mut body = snapshot::read_body::<M::Saved>(&valid, token).expect("read_body");
    forge(&mut body);
    let forged = snapshot::write_body(&body, token).expect("write_body");
    assert_ne!(forged, valid, "the forgery changed nothing");
    let why = match snapshot::deserialize::<M>(&forged, token) {
        Ok(_) => panic!("a forged FMU state was accepted"),
        Err(why) => why,
    };
    let held = inst.fmu_states.len();
    assert_eq!(
        inst.deserialize_fmu_state("de", &forged, None),
        Err(Status::Error)
    );
    assert_eq!(
        inst.deserialize_fmu_state("de", &forged, Some(target)),
        Err(Status::Error)
    );
    assert_eq!(
        inst.fmu_states.len(),
        held,
        "a refused buffer made an FMU state"
    );
    assert_eq!(
        inst.serialize_fmu_state("serialize", target),
        Ok(valid.clone())
    );
    let now = inst.get_fmu_state("get", None).expect("GetFMUstate");
    assert_eq!(
        inst.serialize_fmu_state("serialize", now),
        Ok(valid),
        "the instance changed"
    );
    for handle in [now, target] {
        inst.free_fmu_state("free", handle).expect("FreeFMUstate");
    }
    why
}

/// Test support: a Co-Simulation instance of `M` with default values, set up for
/// start time 0 and in initialization mode, or (`step`) after its first step of 1 ms.
#[doc(hidden)]
pub fn instance_for_tests<M: Model>(step: bool) -> Instance<M> {
    use crate::instance::Interface;
    use crate::logging::{Logger, NoSink};
    let logger = Logger::new(Box::new(NoSink), false);
    let mut inst = Instance::new(logger, Interface::CoSimulation);
    let setup = inst.setup_experiment("setup", crate::model::Experiment::default());
    assert_eq!(setup, Status::Ok);
    inst.enter_initialization();
    if step {
        assert_eq!(inst.exit_initialization("exit"), Status::Ok);
        assert_eq!(inst.do_step("step", 0.0, 1e-3), Status::Ok);
    }
    inst
}
