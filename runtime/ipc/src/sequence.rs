//! Counting what was lost between samples from their sequence numbers.

/// Gap counter over a stream of sequence numbers that grow by one per sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Gaps {
    last: Option<u64>,
    /// Samples missed (sequence numbers skipped).
    pub missed: u64,
    /// Times the sequence went backwards or repeated: the publisher restarted.
    pub restarts: u64,
    /// Samples seen.
    pub seen: u64,
}

impl Gaps {
    /// Records `sequence`; returns how many were missed just before it.
    pub fn record(&mut self, sequence: u64) -> u64 {
        self.seen += 1;
        let missed = match self.last {
            Some(last) if sequence > last => sequence - last - 1,
            Some(_) => {
                self.restarts += 1;
                0
            }
            None => 0,
        };
        self.missed += missed;
        self.last = Some(sequence);
        missed
    }
}
