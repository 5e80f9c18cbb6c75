#![no_main]
//! Session files: any text.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = limbfuse_io::session::parse_session(&String::from_utf8_lossy(data), "fuzz.session");
});
