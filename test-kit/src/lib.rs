//! The in-process test kit of the workspace's Rust tests: the lifecycle tests of
//! `plant-fmu` and `controller-fmu`, the plant's benchmark and the rust-fmi
//! conformance tests (`conformance/rust-importer`) take it as a dev-dependency.
//!
//! - [`Api`]: the FMI 2.0 Co-Simulation functions of one model as a table of
//!   `extern "C"` function pointers, and [`Slave`], one instance driven through it;
//! - [`closed_loop`]: the plant + controller loop of the project's default
//!   scenario, over anything that implements [`CoSim`];
//! - [`CountingAllocator`]: a global allocator that counts, per thread, the
//!   live bytes and allocations (for leak checks).
//!
//! # In process: `fmi2_export::Functions`
//!
//! The exported `fmi2*` symbols live in the cdylib crates (`plant-fmu/fmi2`,
//! `controller-fmu/fmi2`), which no Rust binary links. In process, [`Api::of`]
//! takes the same functions from `fmi2_export::c_api`, generic over the model
//! (each exported symbol is that function for one model; one list in
//! `fmi2_export` declares both), so one test binary can drive both models
//! through exactly the exported code.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::{CString, c_char, c_void};
use std::path::PathBuf;

use fmi2_export::Model;
pub use fmi2_export::ffi::fmi2Status;
use fmi2_export::ffi::{FMI2_CO_SIMULATION, fmi2CallbackFunctions, fmi2Component, fmi2FMUstate};
use fmi2_export::model_description::ModelInfo;

/// The workspace root (this crate lives in `test-kit`).
pub fn workspace_root() -> PathBuf {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    here.parent()
        .map(PathBuf::from)
        .expect("test-kit has a parent")
}

// ---------------------------------------------------------------------------
// The function table

/// The FMI 2.0 functions of one model, as `fmi2_export` declares them once
/// (the exports of the FMU binary are the same functions): `Api::of::<M>()`.
pub type Api = fmi2_export::Functions;

// ---------------------------------------------------------------------------
// One instance

/// Panics with `what` unless `status` is fmi2OK.
#[track_caller]
pub fn ok(status: fmi2Status, what: &str) {
    assert_eq!(status, fmi2Status::fmi2OK, "{what}");
}

/// A Co-Simulation instance created through an [`Api`]; freed on drop.
pub struct Slave<'a> {
    api: &'a Api,
    c: fmi2Component,
}

impl<'a> Slave<'a> {
    /// fmi2Instantiate (no logger, logging off); `None` if it returns NULL.
    pub fn instantiate(api: &'a Api, name: &str, guid: &str) -> Option<Self> {
        let callbacks = fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut::<c_void>(),
        };
        let name = CString::new(name).expect("instance name without NUL");
        let guid = CString::new(guid).expect("GUID without NUL");
        // SAFETY: valid NUL-terminated strings and callbacks, which the glue copies.
        let c = unsafe {
            (api.fmi2Instantiate)(
                name.as_ptr(),
                FMI2_CO_SIMULATION,
                guid.as_ptr(),
                std::ptr::null(),
                &callbacks,
                0,
                0,
            )
        };
        (!c.is_null()).then_some(Slave { api, c })
    }

    /// Instantiated, set up at t = 0 and initialized, every parameter at its start
    /// value: ready to step.
    #[track_caller]
    pub fn initialized(api: &'a Api, name: &str, guid: &str) -> Self {
        let mut slave = Slave::instantiate(api, name, guid).expect("fmi2Instantiate");
        slave.setup_and_enter_initialization(0.0);
        ok(slave.exit_initialization(), "fmi2ExitInitializationMode");
        slave
    }

    /// fmi2SetupExperiment(start), then fmi2EnterInitializationMode.
    pub fn setup_and_enter_initialization(&mut self, start: f64) {
        // SAFETY: `self.c` is a live instance of this Api (for all the methods below).
        unsafe {
            ok(
                (self.api.fmi2SetupExperiment)(self.c, 0, 0.0, start, 0, 0.0),
                "fmi2SetupExperiment",
            );
            ok(
                (self.api.fmi2EnterInitializationMode)(self.c),
                "fmi2EnterInitializationMode",
            );
        }
    }

    pub fn exit_initialization(&mut self) -> fmi2Status {
        unsafe { (self.api.fmi2ExitInitializationMode)(self.c) }
    }

    pub fn terminate(&mut self) -> fmi2Status {
        unsafe { (self.api.fmi2Terminate)(self.c) }
    }

    pub fn reset(&mut self) -> fmi2Status {
        unsafe { (self.api.fmi2Reset)(self.c) }
    }

    pub fn try_get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> fmi2Status {
        assert_eq!(vrs.len(), out.len());
        unsafe { (self.api.fmi2GetReal)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) }
    }

    pub fn try_set_real(&mut self, vrs: &[u32], values: &[f64]) -> fmi2Status {
        assert_eq!(vrs.len(), values.len());
        unsafe { (self.api.fmi2SetReal)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) {
        assert_eq!(vrs.len(), values.len());
        ok(
            unsafe { (self.api.fmi2SetInteger)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) },
            "fmi2SetInteger",
        );
    }

    pub fn try_do_step(&mut self, t: f64, h: f64) -> fmi2Status {
        unsafe { (self.api.fmi2DoStep)(self.c, t, h, 1) }
    }

    /// fmi2GetFMUstate into a new snapshot.
    pub fn get_state(&mut self) -> Snapshot {
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        ok(
            unsafe { (self.api.fmi2GetFMUstate)(self.c, &mut state) },
            "fmi2GetFMUstate",
        );
        assert!(!state.is_null());
        Snapshot(state)
    }

    /// fmi2SetFMUstate (`state` must come from this instance).
    pub fn set_state(&mut self, state: &Snapshot) -> fmi2Status {
        unsafe { (self.api.fmi2SetFMUstate)(self.c, state.0) }
    }

    /// fmi2FreeFMUstate (`state` must come from this instance).
    pub fn free_state(&mut self, state: Snapshot) {
        let mut pointer = state.0;
        ok(
            unsafe { (self.api.fmi2FreeFMUstate)(self.c, &mut pointer) },
            "fmi2FreeFMUstate",
        );
        assert!(
            pointer.is_null(),
            "fmi2FreeFMUstate sets the pointer to NULL"
        );
    }

    /// fmi2SerializedFMUstateSize and fmi2SerializeFMUstate into `buffer`
    /// (resized, so a buffer of the right capacity is reused without allocating).
    pub fn serialize(&mut self, state: &Snapshot, buffer: &mut Vec<u8>) {
        let mut size = 0usize;
        ok(
            unsafe { (self.api.fmi2SerializedFMUstateSize)(self.c, state.0, &mut size) },
            "fmi2SerializedFMUstateSize",
        );
        buffer.clear();
        buffer.resize(size, 0);
        ok(
            unsafe {
                (self.api.fmi2SerializeFMUstate)(
                    self.c,
                    state.0,
                    buffer.as_mut_ptr().cast::<c_char>(),
                    size,
                )
            },
            "fmi2SerializeFMUstate",
        );
    }

    /// fmi2DeSerializeFMUstate into a new snapshot.
    pub fn try_deserialize(&mut self, bytes: &[u8]) -> Result<Snapshot, fmi2Status> {
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        let status = unsafe {
            (self.api.fmi2DeSerializeFMUstate)(
                self.c,
                bytes.as_ptr().cast::<c_char>(),
                bytes.len(),
                &mut state,
            )
        };
        if status == fmi2Status::fmi2OK {
            assert!(!state.is_null());
            Ok(Snapshot(state))
        } else {
            Err(status)
        }
    }

    /// Runs `rest` twice from the current point: once straight on, and once
    /// more after restoring a serialized and deserialized snapshot of this
    /// point (`buffer` holds the bytes); both results, for a bitwise comparison.
    pub fn run_twice_from_here<T>(
        &mut self,
        buffer: &mut Vec<u8>,
        mut rest: impl FnMut(&mut Self) -> T,
    ) -> [T; 2] {
        let snapshot = self.get_state();
        self.serialize(&snapshot, buffer);
        let restored = self
            .try_deserialize(buffer)
            .expect("fmi2DeSerializeFMUstate");
        let direct = rest(self);
        ok(self.set_state(&restored), "fmi2SetFMUstate");
        let again = rest(self);
        self.free_state(snapshot);
        self.free_state(restored);
        [direct, again]
    }
}

/// An FMU state made by [`Slave::get_state`] or [`Slave::try_deserialize`];
/// give it back with [`Slave::free_state`] (to the same instance).
#[derive(Debug)]
pub struct Snapshot(fmi2FMUstate);

impl Drop for Slave<'_> {
    fn drop(&mut self) {
        // SAFETY: created by this Api's fmi2Instantiate, freed once.
        unsafe { (self.api.fmi2FreeInstance)(self.c) }
    }
}

// ---------------------------------------------------------------------------
// The closed loop

/// What the closed loop needs of a Co-Simulation slave.
pub trait CoSim {
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]);
    fn set_real(&mut self, vrs: &[u32], values: &[f64]);
    fn do_step(&mut self, t: f64, h: f64);
}

impl CoSim for Slave<'_> {
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) {
        ok(self.try_get_real(vrs, out), "fmi2GetReal");
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) {
        ok(self.try_set_real(vrs, values), "fmi2SetReal");
    }
    fn do_step(&mut self, t: f64, h: f64) {
        let status = self.try_do_step(t, h);
        assert_eq!(status, fmi2Status::fmi2OK, "fmi2DoStep(t = {t}, h = {h})");
    }
}

/// Value references of the connections.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoopRefs {
    /// Plant outputs theta1, theta2, omega1, omega2.
    pub plant_x: [u32; 4],
    /// Plant input u.
    pub plant_u: u32,
    /// Controller inputs theta1, theta2, omega1, omega2.
    pub controller_x: [u32; 4],
    /// Controller output u.
    pub controller_u: u32,
}

/// The value reference of the variable `name` of a model's table.
#[track_caller]
pub fn vr(info: &ModelInfo, name: &str) -> u32 {
    info.index_of(name)
        .unwrap_or_else(|| panic!("{} has no variable {name}", info.model_name)) as u32
}

const STATE_NAMES: [&str; 4] = ["theta1", "theta2", "omega1", "omega2"];

impl LoopRefs {
    /// The loop's value references, each found by its name in the plant's and the
    /// controller's tables.
    pub fn by_name(plant: &ModelInfo, controller: &ModelInfo) -> LoopRefs {
        LoopRefs {
            plant_x: STATE_NAMES.map(|name| vr(plant, name)),
            plant_u: vr(plant, "u"),
            controller_x: STATE_NAMES.map(|name| vr(controller, name)),
            controller_u: vr(controller, "u"),
        }
    }
}

/// The recorded signals at every communication point `t_k = k h`, k = 0..=n.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    pub t: Vec<f64>,
    pub x: Vec<[f64; 4]>,
    pub u: Vec<f64>,
}

impl Trajectory {
    /// The first sample where `self` and `other` differ in any bit
    /// (`Some(len)` if only the lengths differ).
    pub fn first_bit_difference(&self, other: &Trajectory) -> Option<usize> {
        let n = self.t.len().min(other.t.len());
        let bits = |x: &[f64; 4]| x.map(f64::to_bits);
        (0..n)
            .find(|&k| {
                self.t[k].to_bits() != other.t[k].to_bits()
                    || bits(&self.x[k]) != bits(&other.x[k])
                    || self.u[k].to_bits() != other.u[k].to_bits()
            })
            .or((self.t.len() != other.t.len()).then_some(n))
    }

    /// The largest absolute difference of x and u over the run.
    pub fn max_abs_difference(&self, other: &Trajectory) -> f64 {
        let mut worst = 0.0f64;
        for (a, b) in self.x.iter().zip(&other.x) {
            for (p, q) in a.iter().zip(b) {
                worst = worst.max((p - q).abs());
            }
        }
        for (p, q) in self.u.iter().zip(&other.u) {
            worst = worst.max((p - q).abs());
        }
        worst
    }
}

/// Runs `n` communication steps of length `h` from t = 0 (both slaves are
/// initialized). At each `t_k = k h`: read the plant outputs theta1 theta2
/// omega1 omega2, set them on the controller, read the controller's u, set
/// the plant's u, record, then step the plant and the controller (the
/// "gauss-seidel" ordering of `scripts/rip/fmpy_master.py`, with the same t_k).
pub fn closed_loop(
    plant: &mut impl CoSim,
    controller: &mut impl CoSim,
    refs: &LoopRefs,
    h: f64,
    n: usize,
) -> Trajectory {
    let mut run = Trajectory {
        t: Vec::with_capacity(n + 1),
        x: Vec::with_capacity(n + 1),
        u: Vec::with_capacity(n + 1),
    };
    for k in 0..=n {
        let t = k as f64 * h;
        let mut x = [0.0; 4];
        plant.get_real(&refs.plant_x, &mut x);
        controller.set_real(&refs.controller_x, &x);
        let mut u = [0.0];
        controller.get_real(&[refs.controller_u], &mut u);
        plant.set_real(&[refs.plant_u], &u);
        run.t.push(t);
        run.x.push(x);
        run.u.push(u[0]);
        if k < n {
            plant.do_step(t, h);
            controller.do_step(t, h);
        }
    }
    run
}

/// The two FMUs of the loop, in process: their function tables, GUIDs and
/// the value references the loop needs.
pub struct Pair {
    pub plant: Api,
    pub plant_guid: String,
    pub controller: Api,
    pub controller_guid: String,
    pub refs: LoopRefs,
    /// Plant parameters theta1_0, theta2_0, omega1_0, omega2_0.
    pub plant_x0: [u32; 4],
}

/// One closed-loop run: the trajectory and the final serialized FMU state of
/// each instance (which holds everything that evolves: time, values, the
/// solver's step size, the controller's sampling state, effort and cost).
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    pub trajectory: Trajectory,
    pub plant_state: Vec<u8>,
    pub controller_state: Vec<u8>,
}

fn serialized_state(slave: &mut Slave) -> Vec<u8> {
    let state = slave.get_state();
    let mut bytes = Vec::new();
    slave.serialize(&state, &mut bytes);
    slave.free_state(state);
    bytes
}

impl Pair {
    /// The plant `P` and the controller `C` in process, through the functions their
    /// binaries export.
    pub fn of<P: Model, C: Model>() -> Pair {
        Pair {
            plant: Api::of::<P>(),
            plant_guid: P::INFO.guid(),
            controller: Api::of::<C>(),
            controller_guid: C::INFO.guid(),
            refs: LoopRefs::by_name(P::INFO, C::INFO),
            plant_x0: ["theta1_0", "theta2_0", "omega1_0", "omega2_0"]
                .map(|name| vr(P::INFO, name)),
        }
    }

    /// Both instances, initialized at t = 0 with the plant released from `x0`
    /// and every other parameter at its start value.
    pub fn start(&self, x0: [f64; 4]) -> (Slave<'_>, Slave<'_>) {
        let mut plant = Slave::instantiate(&self.plant, "plant", &self.plant_guid)
            .expect("fmi2Instantiate of the plant returned NULL");
        let mut controller =
            Slave::instantiate(&self.controller, "controller", &self.controller_guid)
                .expect("fmi2Instantiate of the controller returned NULL");
        ok(plant.try_set_real(&self.plant_x0, &x0), "fmi2SetReal(x0)");
        for slave in [&mut plant, &mut controller] {
            slave.setup_and_enter_initialization(0.0);
            ok(slave.exit_initialization(), "fmi2ExitInitializationMode");
        }
        (plant, controller)
    }

    /// [`closed_loop`] from `x0`, `n` steps of `h`, then both final states.
    pub fn run(&self, x0: [f64; 4], h: f64, n: usize) -> Run {
        let (mut plant, mut controller) = self.start(x0);
        let trajectory = closed_loop(&mut plant, &mut controller, &self.refs, h, n);
        let run = Run {
            trajectory,
            plant_state: serialized_state(&mut plant),
            controller_state: serialized_state(&mut controller),
        };
        ok(plant.terminate(), "fmi2Terminate(plant)");
        ok(controller.terminate(), "fmi2Terminate(controller)");
        run
    }

    /// [`Pair::run`] in `threads` threads at once, each with its own instances.
    pub fn run_in_threads(&self, threads: usize, x0: [f64; 4], h: f64, n: usize) -> Vec<Run> {
        let barrier = std::sync::Barrier::new(threads);
        std::thread::scope(|scope| {
            let handles: Vec<_> = (0..threads)
                .map(|_| {
                    scope.spawn(|| {
                        barrier.wait();
                        self.run(x0, h, n)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("a closed-loop thread panicked"))
                .collect()
        })
    }
}

/// Panics unless `a` and `b` agree in every bit: trajectories and final states.
#[track_caller]
pub fn assert_bit_identical(a: &Run, b: &Run, what: &str) {
    if let Some(k) = a.trajectory.first_bit_difference(&b.trajectory) {
        panic!(
            "{what}: the trajectories differ first at sample {k} (max |difference| {:e})",
            a.trajectory.max_abs_difference(&b.trajectory)
        );
    }
    assert!(
        a.plant_state == b.plant_state,
        "{what}: final plant states differ"
    );
    assert!(
        a.controller_state == b.controller_state,
        "{what}: final controller states differ"
    );
}

// ---------------------------------------------------------------------------
// Leak checks

/// What [`lifecycles_leak_nothing`] measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Leaks {
    /// What the warm-up cycle kept (one-time allocations: the host's buffers, lazy statics).
    pub warm_up: (isize, isize),
    /// Bytes and blocks an instance holding one FMU state takes.
    pub instance_with_a_state: (isize, isize),
    /// Allocations of each cycle after the warm-up.
    pub allocations: Vec<u64>,
}

impl Leaks {
    /// The report of a run of [`lifecycles_leak_nothing`] on `model`: `cycles` cycles of
    /// `steps` steps each, the host's snapshot buffer (its capacity is what the warm-up
    /// kept for it, its length the serialized state), and the allocations per cycle
    /// (`allocations`, as the test words them).
    pub fn summary(
        &self,
        model: &str,
        cycles: usize,
        steps: usize,
        buffer: &Vec<u8>,
        allocations: &str,
    ) -> String {
        format!(
            "{model}: an instance with one snapshot holds {} bytes in {} blocks; {cycles} cycles \
             of {steps} steps each; warm-up kept {} bytes in {} blocks (the host's buffer of {} \
             bytes); then live bytes and blocks back to the baseline after every cycle; \
             allocations per cycle: {allocations}; serialized state {} bytes",
            self.instance_with_a_state.0,
            self.instance_with_a_state.1,
            self.warm_up.0,
            self.warm_up.1,
            buffer.capacity(),
            buffer.len(),
        )
    }
}

/// Runs `cycle(i)` for `i` in `0..cycles`: each a full lifecycle that returns the
/// outputs it reached directly and again from a deserialized snapshot. Asserts that,
/// after the warm-up (cycle 0), the thread's live bytes and blocks are back at their
/// baseline after every cycle and the two outputs agree bit for bit (`label(i)` names
/// the cycle in the messages); then that the counters do see an instance of `api`
/// holding one FMU state (the negative control). Needs a [`CountingAllocator`].
pub fn lifecycles_leak_nothing<const N: usize>(
    cycles: usize,
    api: &Api,
    guid: &str,
    label: impl Fn(usize) -> String,
    mut cycle: impl FnMut(usize) -> [[f64; N]; 2],
) -> Leaks {
    // Allocated before the baseline, which it is part of.
    let mut allocations = Vec::with_capacity(cycles);
    let before_warm_up = counts();
    let [direct, again] = cycle(0);
    let baseline = counts();
    assert_eq!(
        direct.map(f64::to_bits),
        again.map(f64::to_bits),
        "{}",
        label(0)
    );
    for i in 1..cycles {
        let start = counts();
        let [direct, again] = cycle(i);
        let end = counts();
        assert_eq!(
            (end.live_bytes, end.live_blocks),
            (baseline.live_bytes, baseline.live_blocks),
            "{}: live bytes and blocks differ from the baseline after the warm-up",
            label(i)
        );
        assert_eq!(
            direct.map(f64::to_bits),
            again.map(f64::to_bits),
            "{}: the run resumed from the deserialized snapshot differs",
            label(i)
        );
        allocations.push(end.allocations - start.allocations);
    }
    // The negative control: the counters do see the FMU's own allocations.
    let mut slave = Slave::instantiate(api, "negative control", guid).expect("fmi2Instantiate");
    let snapshot = slave.get_state();
    let held = counts();
    slave.free_state(snapshot);
    drop(slave);
    assert!(held.live_bytes > baseline.live_bytes && held.live_blocks > baseline.live_blocks);
    assert_eq!(counts().live_bytes, baseline.live_bytes);
    Leaks {
        warm_up: (
            baseline.live_bytes - before_warm_up.live_bytes,
            baseline.live_blocks - before_warm_up.live_blocks,
        ),
        instance_with_a_state: (
            held.live_bytes - baseline.live_bytes,
            held.live_blocks - baseline.live_blocks,
        ),
        allocations,
    }
}

// ---------------------------------------------------------------------------
// Counting allocations

thread_local! {
    static LIVE_BYTES: Cell<isize> = const { Cell::new(0) };
    static LIVE_BLOCKS: Cell<isize> = const { Cell::new(0) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

/// The allocation counters of the calling thread.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Counts {
    /// Bytes allocated and not yet freed by this thread.
    pub live_bytes: isize,
    /// Blocks allocated and not yet freed by this thread.
    pub live_blocks: isize,
    /// Allocations (alloc, alloc_zeroed, realloc) made by this thread so far.
    pub allocations: u64,
}

/// The calling thread's counters (they only move while a [`CountingAllocator`]
/// is the global allocator).
pub fn counts() -> Counts {
    Counts {
        live_bytes: LIVE_BYTES.with(Cell::get),
        live_blocks: LIVE_BLOCKS.with(Cell::get),
        allocations: ALLOCATIONS.with(Cell::get),
    }
}

/// [`System`], counting per thread. Install it in a test binary with
/// `#[global_allocator] static A: CountingAllocator = CountingAllocator;`.
/// Memory freed by another thread than the one that allocated it moves both
/// threads' counters; the leak checks run single-threaded.
pub struct CountingAllocator;

fn record(bytes: isize, blocks: isize, allocations: u64) {
    // try_with: the thread-locals may already be gone while a thread exits.
    let _ = LIVE_BYTES.try_with(|c| c.set(c.get() + bytes));
    let _ = LIVE_BLOCKS.try_with(|c| c.set(c.get() + blocks));
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + allocations));
}

// SAFETY: every call is forwarded to System with the same arguments.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            record(layout.size() as isize, 1, 1);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            record(layout.size() as isize, 1, 1);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        record(-(layout.size() as isize), -1, 0);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            record(new_size as isize - layout.size() as isize, 0, 1);
        }
        p
    }
}
