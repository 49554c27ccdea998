//! Fixtures shared by the integration tests: a seeded RNG and random systems and states.
#![allow(dead_code, non_snake_case)]

use nalgebra::{Matrix3, Vector3};
use skyhose::math::so3;
use skyhose::model::{Inputs, QuadrotorSpec, State, SystemParams, SystemSpec};

/// SplitMix64: tiny, seeded, good enough for test inputs.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    pub fn vector(&mut self, scale: f64) -> Vector3<f64> {
        Vector3::new(self.uniform(-scale, scale), self.uniform(-scale, scale), self.uniform(-scale, scale))
    }
    pub fn unit(&mut self) -> Vector3<f64> {
        loop {
            let v = self.vector(1.0);
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                return v / n;
            }
        }
    }
}

pub fn paper_quad(index: usize) -> QuadrotorSpec {
    QuadrotorSpec { index, mass: 0.85, inertia: Matrix3::from_diagonal(&Vector3::new(0.0557, 0.0557, 0.1050)) }
}

/// A system with random link lengths and masses and quadrotors at `attach`.
pub fn random_system(rng: &mut Rng, n: usize, attach: &[usize], tether: bool) -> SystemParams {
    let lengths = (0..n).map(|_| rng.uniform(0.05, 0.3)).collect();
    let mut masses: Vec<f64> = (0..=n).map(|_| rng.uniform(0.02, 0.2)).collect();
    if tether {
        masses[0] = 0.0;
    }
    let quadrotors = attach
        .iter()
        .map(|&k| {
            let mut q = paper_quad(k);
            q.mass = rng.uniform(0.5, 1.5);
            let a = rng.vector(0.01);
            q.inertia += Matrix3::new(0.0, a.x, a.y, a.x, 0.0, a.z, a.y, a.z, 0.0);
            q
        })
        .collect();
    let spec = SystemSpec { lengths, masses, quadrotors, gravity: 9.81, tether: tether.then(Vector3::zeros) };
    SystemParams::new(spec).expect("random system is valid")
}

/// A random state on the manifold (ω_i ⊥ q_i).
pub fn random_state(rng: &mut Rng, p: &SystemParams) -> State {
    let mut s = State::hanging_straight(p, rng.vector(1.0));
    if !p.is_tethered() {
        s.v0 = rng.vector(1.0);
    }
    for i in 0..p.n() {
        s.q[i] = rng.unit();
        s.omega[i] = rng.vector(2.0);
    }
    s.project_omega();
    for j in 0..p.n_q() {
        s.R[j] = so3::exp(&rng.vector(2.0));
        s.Omega[j] = rng.vector(1.0);
    }
    s
}

pub fn random_inputs(rng: &mut Rng, p: &SystemParams) -> Inputs {
    Inputs {
        f: (0..p.n_q()).map(|_| rng.uniform(2.0, 20.0)).collect(),
        M: (0..p.n_q()).map(|_| rng.vector(0.1)).collect(),
    }
}

/// The paper's two-quadrotor hose: n links, 1 m, 1 kg, quadrotors at both ends.
pub fn two_quad(n: usize) -> SystemParams {
    let spec = SystemSpec {
        lengths: vec![1.0 / n as f64; n],
        masses: vec![1.0 / (n + 1) as f64; n + 1],
        quadrotors: vec![paper_quad(0), paper_quad(n)],
        gravity: 9.81,
        tether: None,
    };
    SystemParams::new(spec).unwrap()
}

/// The shipped scenario files, by name.
pub fn scenario(name: &str) -> skyhose::config::Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/scenarios").join(format!("{name}.toml"));
    skyhose::config::Scenario::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"))
}

pub const SHIPPED: [&str; 3] = ["setpoint-2quad", "setpoint-3quad", "trajectory-2quad"];

/// The python with pymavlink that scripts/test.sh installs (SKYHOSE_PYTHON); None skips a
/// peer test, unless SKYHOSE_REQUIRE_PEERS is set (as the test script sets it), then panics.
pub fn python() -> Option<String> {
    match std::env::var("SKYHOSE_PYTHON") {
        Ok(p) => Some(p),
        Err(_) if std::env::var("SKYHOSE_REQUIRE_PEERS").is_ok() => panic!("SKYHOSE_PYTHON is not set"),
        Err(_) => {
            eprintln!("skipping: SKYHOSE_PYTHON (a python with pymavlink) is not set; ./scripts/test.sh sets it");
            None
        }
    }
}

/// The playwright-core install that scripts/test.sh makes (SKYHOSE_WEB_MODULES, beside
/// Debian's Chromium); None skips a browser test unless SKYHOSE_REQUIRE_PEERS is set.
#[allow(dead_code)]
pub fn web_modules() -> Option<String> {
    match std::env::var("SKYHOSE_WEB_MODULES") {
        Ok(p) => Some(p),
        Err(_) if std::env::var("SKYHOSE_REQUIRE_PEERS").is_ok() => panic!("SKYHOSE_WEB_MODULES is not set"),
        Err(_) => {
            eprintln!("skipping: SKYHOSE_WEB_MODULES (playwright-core) is not set; ./scripts/test.sh sets it");
            None
        }
    }
}

/// Starts `skyhose serve ARGS` (stderr dropped) and returns it with its API address (the
/// host:port it prints as "API on http://…"); its later output is drained.
#[allow(dead_code)]
pub fn spawn_serve(args: &[&str]) -> (std::process::Child, String) {
    spawn_api(&[&["serve"], args].concat())
}

/// Starts `skyhose ARGS` that serves the API (serve, replay), as [`spawn_serve`].
#[allow(dead_code)]
pub fn spawn_api(args: &[&str]) -> (std::process::Child, String) {
    use std::io::BufRead;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_skyhose"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let addr = loop {
        let line = lines.next().expect("serve printed its API address").unwrap();
        if let Some(rest) = line.strip_prefix("API on http://") {
            break rest.trim_end_matches("/api/v1/status").to_string();
        }
    };
    std::thread::spawn(move || for _ in lines {});
    (child, addr)
}

/// The body of `GET path` on `addr` (HTTP/1.1, connection closed).
#[allow(dead_code)]
pub fn http_get(addr: &str, path: &str) -> String {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(10))).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut raw = String::new();
    let _ = s.read_to_string(&mut raw);
    raw.split("\r\n\r\n").nth(1).unwrap_or("").to_string()
}
