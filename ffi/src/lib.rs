//! C ABI over the `lumped` tracker.
//!
//! Only the version call exists so far; the tracker API arrives with the C
//! ABI issue (see the README's roadmap).
#![deny(missing_docs)]

/// The library version as a NUL-terminated string owned by the library
/// (static; never free it).
#[no_mangle]
pub extern "C" fn lumped_version() -> *const core::ffi::c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

#[cfg(test)]
mod tests {
    #[test]
    fn version_matches_the_package() {
        // SAFETY: lumped_version returns a pointer to a static NUL-terminated string.
        let s = unsafe { core::ffi::CStr::from_ptr(super::lumped_version()) };
        assert_eq!(s.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
    }
}
