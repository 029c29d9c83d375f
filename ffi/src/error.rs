//! Errors, the thread-local last-error message, and the guard that every
//! entry point runs its body in.

use crate::StairStatus;
use std::cell::RefCell;
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

#[derive(Debug, thiserror::Error)]
pub enum FfiError {
    #[error("{0}")]
    NullPointer(String),
    #[error("{0}")]
    Invalid(String),
    #[error("{0}")]
    BufferTooSmall(String),
    #[error("loading the model: {0}")]
    Model(#[from] learn::ModelFileError),
    #[error("detection: {0}")]
    Detect(#[from] detector::DetectError),
    #[error("location: {0}")]
    Locate(#[from] locate::LocateError),
    #[error("internal error: {0}")]
    Internal(String),
}

impl FfiError {
    pub fn status(&self) -> StairStatus {
        match self {
            FfiError::NullPointer(_) => StairStatus::NullPointer,
            FfiError::Invalid(_) => StairStatus::InvalidArgument,
            FfiError::BufferTooSmall(_) => StairStatus::BufferTooSmall,
            FfiError::Model(_) => StairStatus::Model,
            FfiError::Detect(_) => StairStatus::Detect,
            FfiError::Locate(_) => StairStatus::Locate,
            FfiError::Internal(_) => StairStatus::Internal,
        }
    }
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_last_error(message: &str) {
    // An interior NUL would truncate the C string; a message never needs one.
    let c = CString::new(message.replace('\0', "\\0")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = c);
}

/// Runs an entry point's body: clears the last error, turns an `Err` into
/// its status and message, and a panic into `Internal` (unwinding into C is
/// undefined behaviour, so it must stop here).
pub fn guard(body: impl FnOnce() -> Result<(), FfiError>) -> StairStatus {
    set_last_error("");
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => StairStatus::Ok,
        Ok(Err(e)) => {
            set_last_error(&e.to_string());
            e.status()
        }
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            set_last_error(&format!(
                "internal error (a bug in libstair, please report it): {what}"
            ));
            StairStatus::Internal
        }
    }
}

/// The message of the last failed `stair_*` call on this thread ("" if the
/// last call succeeded). The string stays valid until the next `stair_*`
/// call on the same thread; copy it to keep it.
#[no_mangle]
pub extern "C" fn stair_last_error() -> *const c_char {
    // The CString lives in the thread-local until the next set_last_error,
    // which only a later stair_* call on this thread makes.
    LAST_ERROR
        .try_with(|e| e.borrow().as_ptr())
        .unwrap_or(c"(thread is exiting)".as_ptr())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CStr;

    fn last() -> String {
        // SAFETY: stair_last_error returns a valid NUL-terminated string.
        unsafe { CStr::from_ptr(stair_last_error()) }
            .to_string_lossy()
            .into_owned()
    }

    #[test]
    fn a_panic_becomes_internal_with_its_message_and_success_clears_it() {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let status = guard(|| panic!("boom {}", 42));
        std::panic::set_hook(prev);
        assert_eq!(status, StairStatus::Internal);
        assert!(last().contains("boom 42"), "{}", last());
        assert_eq!(guard(|| Ok(())), StairStatus::Ok);
        assert_eq!(last(), "");
    }

    #[test]
    fn errors_keep_their_status_and_message_per_thread() {
        let s = guard(|| Err(FfiError::Invalid("stride is 2".into())));
        assert_eq!(s, StairStatus::InvalidArgument);
        assert_eq!(last(), "stride is 2");
        let other = std::thread::spawn(last).join().unwrap();
        assert_eq!(other, "", "the message is thread-local");
    }
}
