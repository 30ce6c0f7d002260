//! The control law allocates nothing per frame.

use nalgebra::Point2;
use servo::{DepthMode, Gain, InteractionAt, PointFeature, Task};

#[global_allocator]
static GLOBAL: ravs_tests::Counting = ravs_tests::Counting;

#[test]
fn the_per_frame_servo_work_allocates_nothing() {
    let desired: Vec<PointFeature> = (0..8)
        .map(|i| PointFeature { n: Point2::new(0.1 * (i % 4) as f64 - 0.15, 0.1 * (i / 4) as f64), z: 0.8 })
        .collect();
    let current: Vec<PointFeature> =
        desired.iter().map(|f| PointFeature { n: f.n + nalgebra::Vector2::new(0.02, -0.01), z: 0.9 }).collect();
    let task = Task::new(
        desired,
        Gain::Adaptive { at_zero: 2.0, at_infinity: 0.4, slope_at_zero: 30.0 },
        InteractionAt::Mean,
        DepthMode::Current,
    )
    .unwrap();
    // The counter sees an allocation on this thread.
    let probe = ravs_tests::thread_allocations();
    drop(std::hint::black_box(Vec::<u8>::with_capacity(8)));
    assert_eq!(ravs_tests::thread_allocations() - probe, 1);
    let before = ravs_tests::thread_allocations();
    let mut sum = 0.0;
    for _ in 0..1000 {
        sum += task.compute(&current).unwrap().twist.norm();
    }
    assert_eq!(ravs_tests::thread_allocations() - before, 0);
    assert!(sum > 0.0);
    correspondence_and_target_motion_allocate_nothing();
}

// Not a #[test] of its own: the allocation counter is global, so the two checks run in turn.
fn correspondence_and_target_motion_allocate_nothing() {
    use nalgebra::Vector2;
    let square: Vec<Point2<f64>> =
        [(0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)].iter().map(|&(x, y)| Point2::new(x, y)).collect();
    let mut c = servo::Correspondence::new(4, 10.0, 32);
    c.acquire(&square);
    let mut m = servo::TargetMotion::new(4, servo::MotionNoise::default());
    let mut corners = square.clone();
    corners.extend((0..20).map(|i| Point2::new(300.0 + i as f64, 300.0)));
    let mut out = vec![Point2::origin(); 4];
    let errors = vec![Vector2::new(0.001, 0.0); 4];
    let before = ravs_tests::thread_allocations();
    for k in 0..1000 {
        for p in corners[..4].iter_mut() {
            p.x += 0.1;
        }
        assert_eq!(c.update(&corners, &mut out), servo::MatchState::Matched);
        m.update(&errors, &errors, if k == 0 { 0.0 } else { 0.01 });
    }
    assert_eq!(ravs_tests::thread_allocations() - before, 0);
}
