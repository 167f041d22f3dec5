//! One integration-test binary; modules are named by the invariant family they guard.

mod common;
mod fidelity;
