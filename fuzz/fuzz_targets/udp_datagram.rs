#![no_main]
//! Skeleton datagrams: any bytes.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(datagram) = limbfuse_io::udp::decode_skeleton(data) {
        let again = limbfuse_io::udp::encode_skeleton(&datagram.frame, datagram.floor);
        assert_eq!(again.len(), data.len());
    }
});
