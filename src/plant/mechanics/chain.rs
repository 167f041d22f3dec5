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
//!
//! # Two steppers, one model
//! Every joint is prismatic along x and rotations are locked, so in the multibody's joint
//! coordinates q (q₀ = x_base, qᵢ = xᵢ − xᵢ₋₁) the mass matrix is M = Tᵀ diag(m) T with T
//! the lower-triangular matrix of ones (x = T q), constant in time, and the generalised
//! force is Tᵀ F. Rapier's multibody step is then v ← v + h M⁻¹ Tᵀ F, q ← q + h v, which
//! in body coordinates is exactly vᵢ ← vᵢ + h Fᵢ/mᵢ, xᵢ ← xᵢ + h vᵢ (the test
//! `rapier_mass_matrix_is_the_reduced_one` reads M⁻¹ back from rapier).
//! [`MechanicsStepper::Reduced`] integrates that directly with the masses read from the
//! rapier bodies, and treats the table's end stops as rapier's joint limit does (an
//! inelastic velocity constraint between base and table). [`MechanicsStepper::Rapier`]
//! runs rapier's whole `PhysicsWorld::step`, whose per-step pipeline (islands, broad
//! phase, constraint assembly, solver set-up) costs ≈ 6 µs even for two bodies. The two
//! agree to round-off (`reduced_stepper_matches_rapier_pipeline`).

pub use crate::scene::MechanicsStepper;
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
    /// Rapier's full pipeline or its multibody equations stepped directly.
    pub stepper: MechanicsStepper,
}

impl Default for ChainParams {
    fn default() -> Self {
        Self {
            masses_kg: vec![2000.0, 500.0],
            heights_m: vec![0.0, 0.3],
            table_stroke_m: None,
            dt_s: 1.0 / 8192.0,
            fixed_leading: 0,
            stepper: MechanicsStepper::Reduced,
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
    stepper: MechanicsStepper,
    /// Reduced stepper: inverse masses (0 for a fixed body), 1/kg, and velocities, m/s.
    inv_mass: Vec<f64>,
    vel: Vec<f64>,
    stroke: Option<f64>,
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
        // The reduced stepper takes its mass properties from the rapier bodies themselves
        // (rapier folds the additional mass properties in at the first step; do it now).
        let inv_mass = bodies
            .iter()
            .map(|h| {
                let colliders = &world.colliders;
                let Some(rb) = world.bodies.get_mut(*h) else {
                    return 0.0;
                };
                rb.recompute_mass_properties_from_colliders(colliders);
                if rb.is_dynamic() && rb.mass() > 0.0 {
                    1.0 / rb.mass()
                } else {
                    0.0
                }
            })
            .collect();
        Some(Self {
            world,
            bodies,
            x0,
            x_before: vec![0.0; n],
            x_now: vec![0.0; n],
            dt: p.dt_s,
            stepper: p.stepper,
            inv_mass,
            vel: vec![0.0; n],
            stroke: p.table_stroke_m,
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
        match self.stepper {
            MechanicsStepper::Reduced => self.step_reduced(forces),
            MechanicsStepper::Rapier => self.step_rapier(forces),
        }
    }

    /// The multibody's symplectic Euler step in its own coordinates (see the module docs).
    fn step_reduced(&mut self, forces: &[f64]) {
        let h = self.dt;
        for ((v, &im), &f) in self.vel.iter_mut().zip(&self.inv_mass).zip(forces) {
            *v += h * f * im;
        }
        // Table end stops: rapier's joint limit is an inelastic velocity constraint on the
        // base–table joint coordinate; the impulse acts on those two bodies only.
        if let Some(s) = self.stroke
            && self.vel.len() > 1
        {
            let q = self.x_now[1] - self.x_now[0];
            let qd = self.vel[1] - self.vel[0];
            let q_next = q + h * qd;
            let target = if q_next > s {
                Some((s - q).max(0.0) / h)
            } else if q_next < -s {
                Some((-s - q).min(0.0) / h)
            } else {
                None
            };
            let w = self.inv_mass[0] + self.inv_mass[1];
            if let Some(qd_ok) = target
                && w > 0.0
            {
                let impulse = (qd_ok - qd) / w;
                self.vel[1] += impulse * self.inv_mass[1];
                self.vel[0] -= impulse * self.inv_mass[0];
            }
        }
        std::mem::swap(&mut self.x_before, &mut self.x_now);
        for ((now, before), v) in self.x_now.iter_mut().zip(&self.x_before).zip(&self.vel) {
            *now = before + h * v;
        }
    }

    /// Rapier's full pipeline step.
    fn step_rapier(&mut self, forces: &[f64]) {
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

    fn params(stepper: MechanicsStepper) -> ChainParams {
        ChainParams {
            masses_kg: vec![2000.0, 500.0, 300.0, 300.0, 300.0],
            heights_m: vec![0.0, 0.3, 0.9, 1.5, 2.1],
            table_stroke_m: Some(0.08),
            stepper,
            ..ChainParams::default()
        }
    }

    /// Why: the reduced stepper claims to integrate rapier's own multibody equations; the
    /// mass matrix rapier assembles must be Tᵀ diag(m) T in its joint coordinates.
    #[test]
    fn rapier_mass_matrix_is_the_reduced_one() {
        let p = params(MechanicsStepper::Rapier);
        let mut c = Chain::new(&p).expect("chain");
        c.step(&[0.0; 5]);
        let mb = c
            .world
            .multibody_joints
            .multibodies()
            .next()
            .expect("one multibody");
        assert_eq!(mb.ndofs(), 5);
        // Rapier's joint coordinates: 5 prismatic dofs (the root link is fixed ground);
        // `inv_augmented_mass` is the LU factorisation of the augmented mass matrix.
        let lu = mb.inv_augmented_mass();
        let n = 5;
        let t = nalgebra::DMatrix::<f64>::from_fn(n, n, |i, j| if j <= i { 1.0 } else { 0.0 });
        let m = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_vec(p.masses_kg.clone()));
        let mq = t.transpose() * m * t;
        // M_rapier⁻¹ · M_reduced must be the identity.
        let prod = lu.solve(&mq).expect("invertible");
        assert_eq!(prod.nrows(), n);
        let err = (&prod - nalgebra::DMatrix::<f64>::identity(n, n))
            .abs()
            .max();
        assert!(err < 1e-9, "M_rapier⁻¹ M_reduced = {prod:.6}");
    }

    /// Why: the fast stepper must be the same mechanics as rapier's pipeline, or the
    /// fidelity checks would guard the wrong model. Free of the end stops, the two agree
    /// to round-off.
    #[test]
    fn reduced_stepper_matches_rapier_pipeline() {
        let free = |stepper| ChainParams {
            table_stroke_m: None,
            ..params(stepper)
        };
        let mut a = Chain::new(&free(MechanicsStepper::Rapier)).expect("chain");
        let mut b = Chain::new(&free(MechanicsStepper::Reduced)).expect("chain");
        let (mut xa, mut xb, mut va, mut vb) =
            (vec![0.0; 5], vec![0.0; 5], vec![0.0; 5], vec![0.0; 5]);
        let mut worst: f64 = 0.0;
        for k in 0..8192 {
            let t = k as f64 / 8192.0;
            let fa = 3000.0 * (7.0 * t).sin();
            let f = [-fa - 1e5 * xa[0], fa, 50.0 * (30.0 * t).sin(), 0.0, -20.0];
            a.step(&f);
            b.step(&f);
            a.positions(&mut xa);
            b.positions(&mut xb);
            a.velocities(&mut va);
            b.velocities(&mut vb);
            for i in 0..5 {
                worst = worst
                    .max((xa[i] - xb[i]).abs())
                    .max((va[i] - vb[i]).abs() * 1e-3);
            }
        }
        assert!(xa[1].abs() > 1e-3, "nothing moved");
        assert!(worst < 1e-12, "steppers differ by {worst:e} m");
    }

    /// Why: at the end stops both steppers must stop the table at the stroke limit (rapier
    /// treats the limit as a soft constraint, the reduced stepper as an inelastic one, so
    /// they agree to within the cushion, not to round-off).
    #[test]
    fn both_steppers_hold_the_table_at_its_end_stop() {
        let mut a = Chain::new(&params(MechanicsStepper::Rapier)).expect("chain");
        let mut b = Chain::new(&params(MechanicsStepper::Reduced)).expect("chain");
        let (mut xa, mut xb, mut va, mut vb) =
            (vec![0.0; 5], vec![0.0; 5], vec![0.0; 5], vec![0.0; 5]);
        let mut worst: f64 = 0.0;
        for k in 0..8192 {
            let t = k as f64 / 8192.0;
            // A push that drives the table into its +8 cm end stop at ≈ 0.5 s.
            let fa = 6000.0 * (1.0 + (7.0 * t).sin());
            let f = [-fa, fa, 50.0 * (30.0 * t).sin(), 0.0, -20.0];
            a.step(&f);
            b.step(&f);
            a.positions(&mut xa);
            b.positions(&mut xb);
            a.velocities(&mut va);
            b.velocities(&mut vb);
            for i in 0..5 {
                worst = worst
                    .max((xa[i] - xb[i]).abs())
                    .max((va[i] - vb[i]).abs() * 1e-3);
            }
        }
        for (name, x) in [("rapier", &xa), ("reduced", &xb)] {
            let q = x[1] - x[0];
            assert!(
                (q - 0.08).abs() < 2e-3,
                "{name}: table at {q} m, stop at 0.08 m"
            );
        }
        assert!(worst < 5e-3, "steppers differ by {worst:e} m at the stop");
    }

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
