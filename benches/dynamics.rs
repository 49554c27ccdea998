//! `cargo bench --bench dynamics`: the same figures as `skyhose bench dynamics`.
//! (A plain harness: it only measures when cargo passes `--bench`.)

fn main() {
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let rows = skyhose::bench::dynamics_table(&[5, 10, 20, 50, 100, 200, 500, 1000], 1e-3, |n| eprintln!("n = {n}"));
    print!("{}", skyhose::bench::dynamics_report(&rows, 1e-3));
}
