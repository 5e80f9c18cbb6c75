#![no_main]
//! Serial lines: any bytes, split at newlines as the reader splits them.
use libfuzzer_sys::fuzz_target;
use limbfuse_io::serial::line::{Line, LineParser, StreamConfig};

fuzz_target!(|data: &[u8]| {
    let mut parser = LineParser::new(StreamConfig::default());
    for line in data.split(|&b| b == b'\n') {
        if let Line::Sample(s) = parser.parse(&String::from_utf8_lossy(line)) {
            assert!(s.accel.is_finite() && s.gyro.is_finite());
        }
    }
});
