//! Service, scenario and vehicles files (skyhose::fuzzing::config).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    skyhose::fuzzing::config(data);
});
