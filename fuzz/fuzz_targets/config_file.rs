#![no_main]
//! RON configs: any text; an error always names the file.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Err(e) = limbfuse_io::config::parse_config(&String::from_utf8_lossy(data), "fuzz.ron") {
        assert!(e.to_string().starts_with("fuzz.ron"));
    }
});
