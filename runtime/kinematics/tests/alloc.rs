//! One control cycle (Jacobian, DLS with the guard, limits) allocates nothing.

use kinematics::dls::solve_at;
use kinematics::{DlsParams, Joints, Limiter, Twist, kr16};

#[global_allocator]
static GLOBAL: ravs_tests::Counting = ravs_tests::Counting;

#[test]
fn a_cycle_allocates_nothing() {
    let c = kr16::chain();
    let lim = Limiter::new(*c.limits(), 0.001).unwrap();
    let p = DlsParams::default();
    let mut q = Joints::new(0.1, -1.3, 1.5, 0.2, 0.05, 0.0);
    let mut prev = Joints::zeros();
    let twist = Twist::new(0.05, -0.02, 0.03, 0.0, 0.1, -0.05);
    let before = ravs_tests::thread_allocations();
    let mut moved = 0.0;
    for _ in 0..2000 {
        let s = solve_at(&c, &q, &twist, &p);
        let (qd, _) = lim.limit(&q, &prev, &s.qd);
        q += qd * 0.001;
        moved += qd.norm();
        prev = qd;
    }
    assert_eq!(ravs_tests::thread_allocations() - before, 0);
    assert!(moved > 0.0);
}
