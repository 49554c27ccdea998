//! The subcommands of the `skyhose` binary (edges: files, clocks, terminals).

pub mod bench_all;
pub mod bench_load;
pub mod inspect;
pub mod margins;
pub mod progress;
pub mod rehearse;
pub mod replay;
pub mod serve;
pub mod sim;
