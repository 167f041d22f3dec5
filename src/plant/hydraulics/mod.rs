//! Servo-valve and actuator chambers: pure ODE cores (no rapier, no scheduler).
//!
//! Coupling order (see `plant::twin`): within each physics substep of length h the
//! mechanics advance first with the actuator force F(t_n) held; the hydraulic ODE is then
//! integrated over the same [t_n, t_n + h] by RK4 with the piston velocity of that
//! mechanics step (the leapfrog mid-step velocity) held and the piston position moving
//! linearly. This is the Störmer–Verlet pairing of (x, F) with v, second-order accurate
//! and free of numerical damping for the oil spring.

mod actuator;
mod valve;

pub use actuator::{ActuatorParams, HydraulicState, LinearActuator, NonlinearActuator};
pub use valve::{DeadTime, ValveParams};
