//! The multibody chain: ground → base (prismatic x) → table (prismatic x, the linear
//! guides) → floor 1 → … → floor n (each prismatic x relative to the floor below: a shear
//! building). Bodies carry mass without colliders; sleeping is off; gravity is −9.81 m/s²
//! along y, perpendicular to the shaking direction, so it loads only the joints.
//!
//! Force elements (base spring-damper, actuator, guide friction, story springs and
//! dampers) are computed by `plant::twin` and applied as equal-and-opposite body forces;
//! rapier integrates the chain with its semi-implicit (symplectic) Euler step: velocities
//! from forces at t_n, then positions from the new velocities. Read as leapfrog, the
//! velocities returned after a step are those at t_n + h/2. Rapier's internal solver
//! substepping is disabled (one iteration per step): with forces held over internal
//! substeps the spring forces would lag the positions and pump energy in.

use rapier3d_f64::prelude::*;

/// Masses and geometry of the chain.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainParams {
    /// Body masses, kg: [base, table, floor 1, …].
    pub masses_kg: Vec<f64>,
    /// Heights of the bodies' centres above the base (drawing only), m.
    pub heights_m: Vec<f64>,
    /// Table stroke limits relative to the base (±), m; `None` for no end stops.
    pub table_stroke_m: Option<f64>,
    /// Step length, s.
    pub dt_s: f64,
    /// How many leading bodies are held fixed (0: none; 1: rigid base; 2: locked table).
    pub fixed_leading: usize,
}

impl Default for ChainParams {
    fn default() -> Self {
        Self {
            masses_kg: vec![2000.0, 500.0],
            heights_m: vec![0.0, 0.3],
            table_stroke_m: None,
            dt_s: 1.0 / 8192.0,
            fixed_leading: 0,
        }
    }
}

/// The rapier world holding the chain.
pub struct Chain {
    world: PhysicsWorld,
    bodies: Vec<RigidBodyHandle>,
    x0: Vec<f64>,
    /// Positions before and after the last step (absolute, m).
    x_before: Vec<f64>,
    x_now: Vec<f64>,
    dt: f64,
}

impl std::fmt::Debug for Chain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Chain")
            .field("bodies", &self.bodies.len())
            .finish()
    }
}

impl Chain {
    /// Build the chain. Returns `None` if rapier refuses a joint (it cannot for a chain).
    pub fn new(p: &ChainParams) -> Option<Self> {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, -9.81, 0.0);
        world.integration_parameters.dt = p.dt_s;
        // Rapier's solver splits a step into `num_solver_iterations` internal substeps with
        // the user forces held; our force elements must be re-evaluated every substep to
        // keep the leapfrog pairing, so one iteration per step (we substep ourselves).
        world.integration_parameters.num_solver_iterations = 1;
        let ground = world.insert_body(RigidBodyBuilder::fixed());
        let mut bodies = Vec::with_capacity(p.masses_kg.len());
        let mut parent = ground;
        let mut parent_y = 0.0;
        for (i, (&m, &y)) in p.masses_kg.iter().zip(&p.heights_m).enumerate() {
            // A box-like inertia keeps the mass matrix regular; rotations are locked anyway.
            let inertia = m * 0.1;
            let mprops =
                MassProperties::new(Vector::ZERO, m, Vector::new(inertia, inertia, inertia));
            let fixed = i < p.fixed_leading;
            let builder = if fixed {
                RigidBodyBuilder::fixed()
            } else {
                RigidBodyBuilder::dynamic()
            };
            let rb = builder
                .translation(Vector::new(0.0, y, 0.0))
                .additional_mass_properties(mprops)
                .can_sleep(false);
            let h = world.insert_body(rb);
            if fixed {
                bodies.push(h);
                parent = h;
                parent_y = y;
                continue;
            }
            let mut joint = PrismaticJointBuilder::new(Vector::X)
                .local_anchor1(Vector::new(0.0, y - parent_y, 0.0))
                .local_anchor2(Vector::ZERO);
            if i == 1
                && let Some(s) = p.table_stroke_m
            {
                joint = joint.limits([-s, s]);
            }
            world.insert_multibody_joint(parent, h, joint)?;
            bodies.push(h);
            parent = h;
            parent_y = y;
        }
        let x0: Vec<f64> = bodies
            .iter()
            .map(|h| world.bodies[*h].translation().x)
            .collect();
        let n = x0.len();
        Some(Self {
            world,
            bodies,
            x0,
            x_before: vec![0.0; n],
            x_now: vec![0.0; n],
            dt: p.dt_s,
        })
    }

    pub fn len(&self) -> usize {
        self.bodies.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bodies.is_empty()
    }

    /// Absolute displacements along x from the initial configuration, m.
    pub fn positions(&self, out: &mut [f64]) {
        out[..self.x_now.len()].copy_from_slice(&self.x_now);
    }

    /// Mid-step velocities v_{n+½} = (x_{n+1} − x_n)/h of the last step, m/s.
    ///
    /// Taken from the position increment, which is exactly the velocity the symplectic
    /// step moved the bodies with: rapier's `linvel()` read right after a step still
    /// reports the velocity of the step before (measured), which would make the hydraulics
    /// see a velocity one step late and pump energy into the oil column.
    pub fn velocities(&self, out: &mut [f64]) {
        for ((o, now), before) in out.iter_mut().zip(&self.x_now).zip(&self.x_before) {
            *o = (now - before) / self.dt;
        }
    }

    /// Advance one step of `dt_s` under body forces along x (N).
    pub fn step(&mut self, forces: &[f64]) {
        for (h, &f) in self.bodies.iter().zip(forces) {
            if let Some(rb) = self.world.bodies.get_mut(*h) {
                rb.reset_forces(false);
                rb.add_force(Vector::new(f, 0.0, 0.0), false);
            }
        }
        self.world.step();
        std::mem::swap(&mut self.x_before, &mut self.x_now);
        for (i, h) in self.bodies.iter().enumerate() {
            self.x_now[i] = self.world.bodies[*h].translation().x - self.x0[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A constant force on a free body gives x = F t²/(2m) (within the Euler step's O(h)).
    #[test]
    fn constant_force_gives_uniform_acceleration() {
        let p = ChainParams::default();
        let mut c = Chain::new(&p).expect("chain");
        let n = 4096;
        let mut x = vec![0.0; 2];
        for _ in 0..n {
            c.step(&[0.0, 1000.0]);
        }
        c.positions(&mut x);
        let t = n as f64 * p.dt_s;
        // The table's force reacts on nothing here (no actuator pair): table and base move
        // independently along x in absolute terms.
        let expect = 1000.0 / 500.0 * t * t / 2.0;
        assert!(
            (x[1] - expect).abs() / expect < 1e-3,
            "{} vs {expect}",
            x[1]
        );
        assert!(x[0].abs() < 1e-9, "base moved {}", x[0]);
    }

    /// The reported velocity is the one the last step moved the bodies with.
    #[test]
    fn velocity_is_the_last_steps_position_increment() {
        let p = ChainParams::default();
        let mut c = Chain::new(&p).expect("chain");
        let (mut x, mut v) = (vec![0.0; 2], vec![0.0; 2]);
        c.step(&[0.0, 500.0]);
        c.velocities(&mut v);
        c.positions(&mut x);
        // Symplectic Euler: v₁ = a·h, x₁ = v₁·h.
        assert!((v[1] - p.dt_s).abs() < 1e-15, "{}", v[1]);
        assert!((x[1] - p.dt_s * p.dt_s).abs() < 1e-18);
    }
}
