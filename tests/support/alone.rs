//! Tests that need the process to themselves. Each crate's integration tests
//! share one test binary, and Burn's device RNG and rayon's global pool are
//! process-wide: a test whose draws must repeat (a training compared with a
//! resumed one, an overfit with a fixed seed) reruns itself alone in a fresh
//! process of the same binary, the way it ran when it had a binary of its own.
#![allow(dead_code)]

use std::process::Command;

/// Set in the child to the one test it runs.
const CHILD: &str = "RDSR_TEST_ALONE";

/// In the test process: reruns `module::name` (`module_path!()` of the
/// caller) alone in a child process, shows its output, fails when it failed
/// or ran no test, and returns true: the caller then returns. In the child:
/// returns false, and the caller runs its body.
pub fn rerun_alone(module: &str, name: &str) -> bool {
    // module_path!() starts with the test crate's name, which libtest's test names do not.
    let test = match module.split_once("::") {
        Some((_, m)) => format!("{m}::{name}"),
        None => name.to_string(),
    };
    if std::env::var(CHILD).as_deref() == Ok(test.as_str()) {
        return false;
    }
    let exe = std::env::current_exe().expect("the test binary's path");
    let out = Command::new(exe)
        .args([test.as_str(), "--exact", "--nocapture", "--test-threads=1", "--include-ignored"])
        .env(CHILD, &test)
        .output()
        .expect("the test binary starts again");
    // Through print!, so that libtest shows it with the test's own output (on failure, or --nocapture).
    print!("{}", String::from_utf8_lossy(&out.stdout));
    eprint!("{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{test} failed in its own process ({})", out.status);
    assert!(stdout.contains("test result: ok. 1 passed"), "{test} did not run in its own process");
    true
}
