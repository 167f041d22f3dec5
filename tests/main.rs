//! One integration-test binary; modules are named by the invariant family they guard.

mod cli;
mod cluster;
mod common;
mod compensation;
mod emphasis;
mod fidelity;
mod properties;
mod records;
mod specimens;
mod sweep;
mod tracking;
mod trajectory;
mod viewers;
mod workflows;
