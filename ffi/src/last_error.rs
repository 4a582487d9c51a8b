//! What a status code cannot say, per thread (hosted builds): the line and
//! field of a file error, the setting out of range, the rule a frame broke.
//! Every C entry point clears it when it starts (`guard`) and records a
//! message when it fails; `lumped_last_error` reads it. `try_with`: a call
//! from a thread being torn down gets no message rather than a panic.

use crate::types::LumpedStatus;
use core::fmt::Display;

#[cfg(feature = "std")]
std::thread_local! {
    static LAST: core::cell::RefCell<String> = const { core::cell::RefCell::new(String::new()) };
}

/// Records `what` as this thread's message (hosted builds; nothing otherwise).
pub(crate) fn record(what: &dyn Display) {
    #[cfg(feature = "std")]
    let _ = LAST.try_with(|m| {
        use core::fmt::Write;
        let mut m = m.borrow_mut();
        m.clear();
        let _ = write!(m, "{what}");
    });
    #[cfg(not(feature = "std"))]
    let _ = what;
}

/// Puts `name` (a field) before the message recorded so far, or before the
/// status's own message if there is none.
pub(crate) fn within(name: &dyn Display, s: LumpedStatus) {
    #[cfg(feature = "std")]
    let _ = LAST.try_with(|m| {
        let mut m = m.borrow_mut();
        let inner = if m.is_empty() { s.message().trim_end_matches('\0').to_string() } else { core::mem::take(&mut *m) };
        use core::fmt::Write;
        let _ = write!(m, "{name}: {inner}");
    });
    #[cfg(not(feature = "std"))]
    let _ = (name, s);
}

/// Starts a call: no message.
pub(crate) fn clear() {
    #[cfg(feature = "std")]
    let _ = LAST.try_with(|m| m.borrow_mut().clear());
}

/// Ends a failed call: the status's own message unless a more precise one
/// was recorded.
pub(crate) fn failed(s: LumpedStatus) {
    #[cfg(feature = "std")]
    if LAST.try_with(|m| m.borrow().is_empty()).unwrap_or(false) {
        record(&s.message().trim_end_matches('\0'));
    }
    #[cfg(not(feature = "std"))]
    let _ = s;
}

/// `status`, with the error's message recorded: `.map_err(told(Parse))`.
pub(crate) fn told<E: Display>(status: LumpedStatus) -> impl FnOnce(E) -> LumpedStatus {
    move |e| {
        record(&e);
        status
    }
}

/// Copies this thread's message into `buf` (UTF-8, NUL-terminated, cut at
/// a character boundary to fit `len` bytes) and returns its whole length in
/// bytes without the NUL, as `snprintf` does: call again with a larger
/// buffer if the result is `len` or more.
#[cfg(feature = "std")]
pub(crate) fn copy_to(buf: *mut u8, len: usize) -> usize {
    LAST.try_with(|m| {
        let m = m.borrow();
        if !buf.is_null() && len > 0 {
            let mut n = m.len().min(len - 1);
            while !m.is_char_boundary(n) {
                n -= 1;
            }
            // SAFETY: non-null; C promises `len` writable bytes at `buf`;
            // n + 1 <= len.
            unsafe {
                core::ptr::copy_nonoverlapping(m.as_ptr(), buf, n);
                *buf.add(n) = 0;
            }
        }
        m.len()
    })
    .unwrap_or(0)
}
