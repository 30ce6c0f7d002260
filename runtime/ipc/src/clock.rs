//! CLOCK_MONOTONIC in nanoseconds: the time base every timestamp in shared memory uses, the
//! same in every process of the machine.

/// Now, CLOCK_MONOTONIC nanoseconds.
pub fn now_ns() -> u64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}
