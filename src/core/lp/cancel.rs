//! Cancelling LPs under way: [`with_cancel`] scopes a flag over the LPs a
//! thread solves; the interior point, clarabel and the constraint
//! generation poll it ([`cancelled`]) and stop at their next iteration.

use std::cell::RefCell;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

thread_local! {
    /// The cancellation flag of the LPs this thread solves (see
    /// [`with_cancel`]).
    static CANCEL: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// Runs `f` with `flag` as the cancellation flag of every LP it solves on
/// this thread: once the flag is raised, the interior points and clarabel
/// stop at their next iteration and answer without a solution (and no
/// fallback starts), so that a caller polling a stop flag is not held up
/// by a long LP. Whoever raised the flag must discard what `f` returns.
/// Without a flag (`None`) the LPs run to their end, as they always do
/// outside a scope.
pub fn with_cancel<R>(flag: Option<&Arc<AtomicBool>>, f: impl FnOnce() -> R) -> R {
    let previous = CANCEL.with(|c| c.replace(flag.cloned()));
    // restored however `f` ends
    struct Restore(Option<Arc<AtomicBool>>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let p = self.0.take();
            CANCEL.with(|c| *c.borrow_mut() = p);
        }
    }
    let _restore = Restore(previous);
    f()
}

/// Whether the LPs of this thread are to stop ([`with_cancel`]).
pub(crate) fn cancelled() -> bool {
    CANCEL.with(|c| {
        c.borrow()
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    })
}

/// The cancellation flag in scope, for a solver's own callback.
pub(crate) fn cancel_flag() -> Option<Arc<AtomicBool>> {
    CANCEL.with(|c| c.borrow().clone())
}
