//! How long runs report progress: the library counts, the caller draws (the CLI's bars).

/// Receives a run's progress: stages of known length, advanced step by step.
pub trait Progress {
    /// A stage named `what` of `total` steps begins.
    fn start(&mut self, what: &str, total: u64);
    /// `steps` more steps are done.
    fn advance(&mut self, steps: u64);
    /// The stage is over.
    fn finish(&mut self);
}

/// Progress nobody watches.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl Progress for Silent {
    fn start(&mut self, _: &str, _: u64) {}
    fn advance(&mut self, _: u64) {}
    fn finish(&mut self) {}
}
