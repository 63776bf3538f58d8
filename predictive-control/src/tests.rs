use super::*;
use state_feedback as sf;

/// An unstable second-order plant `y'' = 10 y + u` sampled at 10 ms, with its DLQR.
fn problem(horizon: usize, u_max: f64, state_max: f64) -> Problem {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 10.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let (ad, bd) = sf::c2d_zoh(&a, &b, 0.01).unwrap();
    let q = vec![10.0, 1.0];
    let r = 0.1;
    let s = sf::dare(
        &ad,
        &bd,
        &DMatrix::from_diagonal(&DVector::from_column_slice(&q)),
        &DMatrix::from_element(1, 1, r),
    )
    .unwrap();
    Problem {
        a: ad,
        b: bd,
        q,
        r,
        terminal: s.x,
        gain: s.k.iter().copied().collect(),
        horizon,
        u_max,
        bounded_state: 0,
        state_max,
        slack_penalty: 1e4,
        max_iterations: 100,
    }
}

/// The QP's first move, whatever the unconstrained check would say.
fn qp_move(mpc: &mut Mpc, x: &[f64]) -> f64 {
    let qp = mpc.qp.as_mut().unwrap();
    let solver = qp.set_state(x).unwrap();
    solver.solve();
    assert_eq!(solver.solution.status, SolverStatus::Solved);
    solver.solution.x[0]
}

#[test]
fn without_an_active_bound_the_qp_optimum_is_the_lqr_move() {
    let mut mpc = Mpc::new(problem(20, 100.0, 10.0)).unwrap();
    for x in [[0.01, 0.0], [-0.02, 0.1], [0.0, -0.05]] {
        let m = mpc.first_move(&x);
        assert_eq!(m.status, Status::Unconstrained);
        assert_eq!(m.u.to_bits(), mpc.lqr_move(&x).to_bits());
        // The QP itself agrees: the terminal weight makes the LQR sequence optimal.
        let u = qp_move(&mut mpc, &x);
        assert!(
            (u - m.u).abs() <= 1e-6 * (1.0 + m.u.abs()),
            "{u} vs {}",
            m.u
        );
    }
}

#[test]
fn a_one_step_horizon_with_an_input_bound_clips_the_lqr_move() {
    // With N = 1 the cost is a parabola in u[0] with its vertex at the LQR move.
    let mut mpc = Mpc::new(problem(1, 2.0, f64::INFINITY)).unwrap();
    for x in [[0.5, 0.0], [-0.3, 1.0], [0.05, 0.0]] {
        let m = mpc.first_move(&x);
        let expected = mpc.lqr_move(&x).clamp(-2.0, 2.0);
        assert!((m.u - expected).abs() <= 1e-7, "{m:?} vs {expected}");
        assert!(m.u.abs() <= 2.0);
    }
}

/// The controller of horizon 30 with |u| <= 3 and |y| <= 0.3, and its first move from `x`,
/// which must come from a solved QP.
fn solved_move(x: [f64; 2]) -> (Mpc, Move) {
    let mut mpc = Mpc::new(problem(30, 3.0, 0.3)).unwrap();
    let m = mpc.first_move(&x);
    assert_eq!(m.status, Status::Solved, "{m:?}");
    (mpc, m)
}

#[test]
fn active_bounds_are_kept_and_the_solution_is_optimal() {
    let x = [0.25, 0.5];
    let (mpc, m) = solved_move(x);
    assert!(m.iterations > 0);
    assert!(m.u.abs() <= 3.0);
    // No feasible perturbation of the optimum lowers the cost (first-order check).
    let qp = mpc.qp.as_ref().unwrap();
    let z = &qp.solver.as_ref().unwrap().solution.x;
    let cost = |z: &[f64]| {
        let z = DVector::from_column_slice(z);
        0.5 * (z.transpose() * &qp.p_dense * &z)[0] + (DVector::from_column_slice(&qp.q).dot(&z))
    };
    let feasible = |z: &[f64]| {
        let z = DVector::from_column_slice(z);
        (&qp.a_dense * z)
            .iter()
            .zip(&qp.b)
            .all(|(a, b)| *a <= *b + 1e-12)
    };
    let best = cost(z);
    for j in 0..z.len() {
        for step in [1e-4, -1e-4] {
            let mut trial = z.clone();
            trial[j] += step;
            if feasible(&trial) {
                assert!(
                    cost(&trial) >= best - 1e-9,
                    "moving z[{j}] by {step} lowers the cost"
                );
            }
        }
    }
}

#[test]
fn a_copy_solves_bit_for_bit_as_the_original() {
    let mut mpc = Mpc::new(problem(25, 3.0, 0.3)).unwrap();
    let states = [[0.25, 0.5], [-0.2, 0.9], [0.1, -1.5]];
    let first: Vec<Move> = states.iter().map(|x| mpc.first_move(x)).collect();
    let mut copy = mpc.clone();
    // In the reverse order: no solve depends on the one before.
    for (x, m) in states.iter().zip(&first).rev() {
        let again = copy.first_move(x);
        assert_eq!(again.u.to_bits(), m.u.to_bits());
        assert_eq!(again.iterations, m.iterations);
    }
}

#[test]
fn the_slope_of_the_move_matches_finite_differences() {
    let x = [0.2, 0.3];
    let (mut mpc, m) = solved_move(x);
    let slope = mpc.move_gradient(&x, &m).unwrap();
    for i in 0..2 {
        let h = 1e-6;
        let mut up = x;
        up[i] += h;
        let mut down = x;
        down[i] -= h;
        let fd = (mpc.first_move(&up).u - mpc.first_move(&down).u) / (2.0 * h);
        assert!(
            (fd - slope[i]).abs() <= 1e-3 * (1.0 + fd.abs()),
            "d u / d x{i}: {} vs finite difference {fd}",
            slope[i]
        );
    }
}

#[test]
fn a_solve_cut_short_falls_back_to_the_limited_lqr_move() {
    let mut p = problem(30, 3.0, 0.3);
    p.max_iterations = 1;
    let mut mpc = Mpc::new(p).unwrap();
    let x = [0.25, 0.5];
    let m = mpc.first_move(&x);
    let Status::Failed(why) = &m.status else {
        panic!("{m:?}")
    };
    assert!(why.contains("MaxIterations"), "{why}");
    assert_eq!(m.u, mpc.lqr_move(&x).clamp(-3.0, 3.0));
}

#[test]
fn bad_data_are_refused_with_the_reason() {
    type Spoil = fn(&mut Problem);
    let cases: [(Spoil, &str); 5] = [
        (|p| p.horizon = 0, "horizon"),
        (|p| p.u_max = 0.0, "u_max = 0"),
        (|p| p.state_max = f64::NAN, "state bound"),
        (|p| p.slack_penalty = f64::INFINITY, "slack_penalty"),
        (|p| p.q.push(1.0), "sizes"),
    ];
    for (spoil, reason) in cases {
        let mut p = problem(10, 3.0, 0.3);
        spoil(&mut p);
        let why = Mpc::new(p).unwrap_err();
        assert!(why.contains(reason), "{why}");
    }
    let mut huge = problem(10, 3.0, 0.3);
    huge.a *= 1e100;
    assert!(Mpc::new(huge).unwrap_err().contains("shorter horizon"));
}

#[test]
fn a_state_that_is_not_finite_falls_back() {
    let mut mpc = Mpc::new(problem(10, 3.0, 0.3)).unwrap();
    let m = mpc.first_move(&[f64::NAN, 0.0]);
    assert!(matches!(m.status, Status::Failed(_)));
}

mod allocations {
    use super::*;
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    /// Counts the allocations of the current thread (other tests run on other threads).
    struct Counting;
    thread_local! {
        static COUNT: Cell<usize> = const { Cell::new(0) };
    }
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) }
        }
    }
    #[global_allocator]
    static ALLOCATOR: Counting = Counting;

    fn allocations(f: impl FnOnce()) -> usize {
        let before = COUNT.with(|c| c.get());
        f();
        COUNT.with(|c| c.get()) - before
    }

    #[test]
    fn a_sample_allocates_nothing_but_one_table_of_clarabels_timers() {
        let mut mpc = Mpc::new(problem(30, 3.0, 0.3)).unwrap();
        let mut status = Status::Failed(String::new());
        let unconstrained = allocations(|| status = mpc.first_move(&[0.001, 0.0]).status);
        assert_eq!((unconstrained, &status), (0, &Status::Unconstrained));
        // The first solve allocates twice inside Clarabel (once per solver); the following ones not.
        let first = allocations(|| status = mpc.first_move(&[0.25, 0.5]).status);
        assert_eq!(&status, &Status::Solved);
        assert!(first <= 2, "{first} allocations");
        // Every solve then allocates once, in Clarabel: its timers clear the table of the
        // iteration's sub-timers at the start of a solve and insert into a new one.
        for i in 0..20 {
            let x = [0.2 + 0.002 * f64::from(i), 0.3];
            let solve = allocations(|| status = mpc.first_move(&x).status);
            assert_eq!((solve, &status), (1, &Status::Solved));
        }
    }
}
