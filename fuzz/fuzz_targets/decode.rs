//! Fuzz every decoding path of palanquin-proto. The body lives in the library
//! (`palanquin_proto::fuzzing::decode_everything`) so the crate's property tests run the very
//! same code on stable Rust.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    palanquin_proto::fuzzing::decode_everything(data);
});
