//! A condition that repeats (features stale, frames lost, a stage slower than its budget)
//! logged once when a spell of it starts and once when it ends, with how long it lasted and
//! how often it occurred, instead of once per frame or cycle.
//!
//! A spell ends only when the condition has been absent for a settling time, so a condition
//! that flickers (stale between every frame of a camera slower than its configured rate) is
//! one spell, not one per flicker. Nothing here allocates or blocks: it is called from the
//! cycle and the frame loop.
//!
//! ```
//! use spells::{Spell, Transition};
//! let mut stale = Spell::new("features stale", 1_000_000_000);
//! assert_eq!(stale.observe(true, 0), Some(Transition::Began));
//! assert_eq!(stale.observe(false, 10_000_000), None); // clear, but not for long enough yet
//! assert_eq!(stale.observe(true, 20_000_000), None); // the same spell
//! assert_eq!(stale.observe(false, 30_000_000), None);
//! assert_eq!(stale.observe(false, 1_030_000_000), Some(Transition::Ended { lasted_ns: 20_000_000, occurrences: 2 }));
//! ```
#![deny(missing_docs)]

/// How long a condition is gone before its spell is over, unless a spell says otherwise: long
/// enough to bridge a camera slower than its rate, short enough to say a fault has passed.
pub const SETTLE_NS: u64 = 2_000_000_000;

/// What one observation changed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transition {
    /// A spell began with this observation.
    Began,
    /// The spell ended: from its first to its last occurrence it lasted `lasted_ns`, and the
    /// condition began `occurrences` times in it (counted events, for [`Spell::event`]).
    Ended {
        /// From the first to the last time the condition was seen, ns.
        lasted_ns: u64,
        /// How often the condition began (or happened) within the spell.
        occurrences: u64,
    },
}

/// One repeated condition, by name.
#[derive(Clone, Debug)]
pub struct Spell {
    what: &'static str,
    settle_ns: u64,
    active: Option<Active>,
    present: bool,
}

#[derive(Clone, Copy, Debug)]
struct Active {
    since_ns: u64,
    last_ns: u64,
    occurrences: u64,
}

impl Spell {
    /// A spell of `what` that ends after the condition has been absent for `settle_ns`.
    pub const fn new(what: &'static str, settle_ns: u64) -> Self {
        Self { what, settle_ns, active: None, present: false }
    }

    /// What the condition is called.
    pub fn what(&self) -> &'static str {
        self.what
    }

    /// Whether a spell is on now.
    pub fn active(&self) -> bool {
        self.active.is_some()
    }

    /// The condition is `present` (or not) at `now_ns`: a state, observed every cycle or frame.
    /// Each change from absent to present counts as one occurrence.
    pub fn observe(&mut self, present: bool, now_ns: u64) -> Option<Transition> {
        let rising = present && !self.present;
        self.present = present;
        if present { self.seen(now_ns, u64::from(rising)) } else { self.settle(now_ns) }
    }

    /// The condition happened once at `now_ns` (a lost frame, a rejected sample): an event.
    pub fn event(&mut self, now_ns: u64) -> Option<Transition> {
        self.present = false;
        self.seen(now_ns, 1)
    }

    /// No event at `now_ns`: ends the spell when the last one is `settle_ns` old.
    pub fn settle(&mut self, now_ns: u64) -> Option<Transition> {
        let a = self.active?;
        if self.present || now_ns.saturating_sub(a.last_ns) < self.settle_ns {
            return None;
        }
        self.active = None;
        Some(Transition::Ended { lasted_ns: a.last_ns - a.since_ns, occurrences: a.occurrences })
    }

    fn seen(&mut self, now_ns: u64, count: u64) -> Option<Transition> {
        match &mut self.active {
            Some(a) => {
                a.last_ns = now_ns;
                a.occurrences += count;
                None
            }
            None => {
                self.active = Some(Active { since_ns: now_ns, last_ns: now_ns, occurrences: 1 });
                Some(Transition::Began)
            }
        }
    }

    /// Logs `t` (if any): a warning when the spell began, with `detail`; a note with its length
    /// and count when it ended.
    pub fn log(&self, t: Option<Transition>, detail: std::fmt::Arguments<'_>) {
        match t {
            Some(Transition::Began) => tracing::warn!(condition = self.what, "{}: {detail}", self.what),
            Some(Transition::Ended { lasted_ns, occurrences }) => tracing::info!(
                condition = self.what,
                lasted_s = lasted_ns as f64 / 1e9,
                occurrences,
                "{} no more (the spell lasted {:.1} s, {occurrences} times)",
                self.what,
                lasted_ns as f64 / 1e9
            ),
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_steady_condition_is_one_spell_that_ends_after_the_settling_time() {
        let mut s = Spell::new("x", S);
        assert_eq!(s.observe(false, 0), None);
        assert_eq!(s.observe(true, 5), Some(Transition::Began));
        for t in 6..1000 {
            assert_eq!(s.observe(true, t), None);
        }
        assert_eq!(s.observe(false, 1000), None);
        assert_eq!(s.observe(false, 999 + S - 1), None);
        assert_eq!(s.observe(false, 999 + S), Some(Transition::Ended { lasted_ns: 994, occurrences: 1 }));
        assert!(!s.active());
        // The next spell starts afresh.
        assert_eq!(s.observe(true, 3 * S), Some(Transition::Began));
    }

    #[test]
    fn a_flickering_condition_is_one_spell_counting_each_start() {
        let mut s = Spell::new("x", S);
        let mut transitions = Vec::new();
        // Present for 1 ms in every 10 ms for a second, then gone.
        for ms in 0..3000u64 {
            let present = ms < 1000 && ms % 10 == 0;
            if let Some(t) = s.observe(present, ms * 1_000_000) {
                transitions.push(t);
            }
        }
        assert_eq!(transitions, [Transition::Began, Transition::Ended { lasted_ns: 990_000_000, occurrences: 100 }]);
    }

    #[test]
    fn events_count_and_settle_without_observations() {
        let mut s = Spell::new("x", S);
        assert_eq!(s.event(0), Some(Transition::Began));
        assert_eq!(s.event(10), None);
        assert_eq!(s.event(20), None);
        assert_eq!(s.settle(S), None);
        assert_eq!(s.settle(S + 20), Some(Transition::Ended { lasted_ns: 20, occurrences: 3 }));
        assert_eq!(s.settle(2 * S), None);
    }

    #[test]
    fn a_present_condition_never_settles() {
        let mut s = Spell::new("x", 10);
        assert_eq!(s.observe(true, 0), Some(Transition::Began));
        assert_eq!(s.settle(1_000), None, "still present");
    }
}
