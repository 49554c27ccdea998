//! The math core makes no I/O, clock, thread or async calls (STYLE: pure core).

use std::path::Path;

const CORE: [&str; 10] =
    ["math", "model", "flatness", "linearize", "control", "estimate", "sim", "scenario", "mission", "safety"];
const FORBIDDEN: [&str; 10] = [
    "std::fs",
    "std::net",
    "std::thread",
    "Instant",
    "SystemTime",
    "tokio",
    "println!",
    "eprintln!",
    "std::io",
    "axum",
];

fn scan(dir: &Path, hits: &mut Vec<String>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries {
        let path = entry.unwrap().path();
        if path.is_dir() {
            scan(&path, hits);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&path).unwrap();
            for (line_no, line) in text.lines().enumerate() {
                let code = line.split("//").next().unwrap_or("");
                for word in FORBIDDEN {
                    if code.contains(word) {
                        hits.push(format!("{}:{}: {word}", path.display(), line_no + 1));
                    }
                }
            }
        }
    }
}

#[test]
fn the_core_is_pure() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut hits = Vec::new();
    for module in CORE {
        scan(&src.join(module), &mut hits);
    }
    assert!(hits.is_empty(), "I/O or clocks in the core:\n{}", hits.join("\n"));
}
