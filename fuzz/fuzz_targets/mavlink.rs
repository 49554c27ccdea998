//! MAVLink datagrams into the flight manager (skyhose::fuzzing::MavlinkTarget).
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::cell::RefCell;

thread_local! {
    static TARGET: RefCell<skyhose::fuzzing::MavlinkTarget> = RefCell::new(Default::default());
}

fuzz_target!(|data: &[u8]| {
    TARGET.with(|t| t.borrow_mut().run(data));
});
