//! shakebench: a physics-based digital twin of a servo-hydraulic shake table with its
//! specimen, for designing and comparing table controllers (ATTC vs DFCS, PID) before
//! they meet hardware.
//!
//! Data flows one way (see `README.md` for the picture):
//! `records` → reference; `ident` → fitted models; `control` designs from fits only;
//! `sim` steps `plant` + controller at the control rate inside a bevy_ecs schedule;
//! `io` stores runs (HDF5). Only `sim` knows bevy_ecs and only `io` knows HDF5.

pub mod cli;
pub mod control;
pub mod ident;
pub mod io;
pub mod lab;
pub mod plant;
pub mod records;
pub mod scene;
pub mod signal;
pub mod sim;
pub mod textfile;

/// Version string stored in every run file.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
