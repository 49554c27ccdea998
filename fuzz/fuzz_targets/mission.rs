//! Missions, validated from where the team stands (skyhose::fuzzing::MissionTarget).
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::cell::RefCell;

thread_local! {
    static TARGET: RefCell<skyhose::fuzzing::MissionTarget> = RefCell::new(Default::default());
}

fuzz_target!(|data: &[u8]| {
    TARGET.with(|t| t.borrow_mut().run(data));
});
