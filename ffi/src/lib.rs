//! C ABI over the `lumped` tracker (work in progress: only the version call so far).
#![no_std]
#![deny(missing_docs)]

/// The library version as a NUL-terminated string, owned by the library.
#[no_mangle]
pub extern "C" fn lumped_version() -> *const core::ffi::c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

#[cfg(not(test))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
