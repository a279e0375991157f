//! What a run tells a progress sink (the binary's bar, a test's probe,
//! or nothing): the phases and the designs done; and the stop token that
//! carries a stop into the LPs under way. Below the runner and the
//! pipeline, which both report through it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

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

/// Runs `f` with a token that follows `stop`: a watcher thread raises it
/// (within 20 ms) once `stop` is raised. The LPs solved inside
/// [`crate::core::lp::cancel::with_cancel`] scopes of the token stop at
/// their next iteration, so that a stop is not held up by a long LP (an
/// m* LP may take seconds). The token is an `Arc`, which clarabel's
/// callback needs; the watcher ends with `f`.
pub fn with_stop_token<R>(stop: &AtomicBool, f: impl FnOnce(&Arc<AtomicBool>) -> R) -> R {
    let token = Arc::new(AtomicBool::new(stop.load(Ordering::SeqCst)));
    let finished = AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| {
            while !finished.load(Ordering::SeqCst) {
                if stop.load(Ordering::SeqCst) {
                    token.store(true, Ordering::SeqCst);
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
        });
        // the watcher ends however `f` ends
        struct Finish<'a>(&'a AtomicBool);
        impl Drop for Finish<'_> {
            fn drop(&mut self) {
                self.0.store(true, Ordering::SeqCst);
            }
        }
        let _finish = Finish(&finished);
        f(&token)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The token follows a stop raised while `f` runs, and the watcher
    /// ends with `f` when no stop comes.
    #[test]
    fn the_stop_token_follows_the_stop_flag() {
        let stop = AtomicBool::new(false);
        let seen = with_stop_token(&stop, |token| {
            assert!(!token.load(Ordering::SeqCst));
            stop.store(true, Ordering::SeqCst);
            let t0 = std::time::Instant::now();
            while !token.load(Ordering::SeqCst) && t0.elapsed().as_secs() < 10 {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            token.load(Ordering::SeqCst)
        });
        assert!(seen);
        let calm = AtomicBool::new(false);
        assert!(!with_stop_token(&calm, |token| token.load(Ordering::SeqCst)));
    }
}
