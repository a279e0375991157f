//! What a run tells a progress sink (the binary's bar, a test's probe,
//! or nothing): the phases and the designs done. Below the runner and the
//! pipeline, which both report through it.

/// The phases of a run, for a progress sink.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Grid,
    Frontier,
    Pictures,
}

/// Progress reporting, implemented by the binary (indicatif) or not at all.
pub trait Progress: Sync {
    /// A new phase of the run begins.
    fn phase(&self, _phase: Phase) {}
    fn start(&self, _total: u64, _done: u64) {}
    fn advance(&self, _n: u64) {}
    fn finish(&self) {}
}

/// No progress output.
pub struct NoProgress;
impl Progress for NoProgress {}
