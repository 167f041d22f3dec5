//! Rigid-body mechanics of base, table and specimen floors in rapier3d-f64 (reduced
//! coordinates), and free-standing blocks through rapier's contact pipeline. This module
//! is the one place that speaks rapier's glam-based math; the rest of the plant sees plain
//! `f64` positions, velocities and forces along x.

mod block;
mod chain;

pub use block::{Block, BlockParams, BlockState};
pub use chain::{Chain, ChainParams, MechanicsStepper};
