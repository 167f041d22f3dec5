//! A rigid block standing free on the table, simulated by rapier's contact pipeline: a box
//! collider on the table's top face, Coulomb friction and restitution. The motion is in
//! the vertical x–y plane (x horizontal, y up) by symmetry: the block is a free 3D body
//! (rapier's friction vanishes on a body with locked axes, so none are locked) excited
//! along x only. The table is a kinematic body that follows the twin's table; the block's
//! horizontal contact force is what loads the table back (through [`Block::step`]).

use rapier3d_f64::prelude::*;

/// A free-standing rigid block.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockParams {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Half-width b along the motion, m.
    pub half_width_m: f64,
    /// Half-height h, m.
    pub half_height_m: f64,
    /// Coulomb friction coefficient μ between block and table.
    pub friction: f64,
    /// Restitution of the contact (0: no bounce).
    pub restitution: f64,
}

impl Default for BlockParams {
    fn default() -> Self {
        Self {
            mass_kg: 200.0,
            half_width_m: 0.25,
            half_height_m: 0.5,
            friction: 0.5,
            restitution: 0.0,
        }
    }
}

/// The block's state relative to the table.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BlockState {
    /// Horizontal position of the block's centre relative to where it stood on the table, m.
    pub slip_m: f64,
    /// Rotation about the out-of-plane axis, rad (positive: counter-clockwise, x to y).
    pub rotation_rad: f64,
    /// 1 if the block's base has lifted off the table (a corner or the whole base), else 0.
    pub uplift: f64,
    /// Horizontal force the block puts on the table, N.
    pub force_on_table_n: f64,
    /// That force beyond what a block fixed to the table would put on it,
    /// m·(a_table − a_block), N: zero while it sticks. The twin carries the block's mass
    /// on the table and adds this, so the explicit coupling only passes what sliding and
    /// rocking change.
    pub excess_force_n: f64,
}

/// Half-depth of the block and table boxes out of the plane, m (any: the motion is planar).
const DEPTH_M: f64 = 0.25;
/// Half-thickness of the table's top plate collider, m.
const TABLE_PLATE_M: f64 = 0.05;
/// Lift of the base above the table that counts as uplift, m.
const UPLIFT_M: f64 = 1e-4;

/// The block's rapier world.
pub struct Block {
    world: PhysicsWorld,
    table: RigidBodyHandle,
    block: RigidBodyHandle,
    params: BlockParams,
    dt: f64,
    /// Table position the block stood at (its initial x), m.
    x0: f64,
    table_x: f64,
    vx_prev: f64,
    /// The table's velocity over the last step as rapier moved it, m/s.
    table_v: f64,
    state: BlockState,
}

impl std::fmt::Debug for Block {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Block")
            .field("params", &self.params)
            .field("state", &self.state)
            .finish()
    }
}

impl Block {
    /// A block at rest on the table (at table position `table_x_m`), stepped every `dt_s`.
    pub fn new(p: &BlockParams, table_x_m: f64, dt_s: f64) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, -9.81, 0.0);
        world.integration_parameters.dt = dt_s;
        world.integration_parameters.friction_model = FrictionModel::Coulomb;
        world.integration_parameters.friction_in_bias_pass = true;
        let table = world.insert_body(
            RigidBodyBuilder::kinematic_position_based().translation(Vector::new(
                table_x_m,
                -TABLE_PLATE_M,
                0.0,
            )),
        );
        // A plate much wider than any slip; the top face is y = 0.
        let plate = ColliderBuilder::cuboid(50.0, TABLE_PLATE_M, 2.0 * DEPTH_M)
            .friction(p.friction)
            .restitution(p.restitution)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .restitution_combine_rule(CoefficientCombineRule::Min);
        world.insert_collider(plate, Some(table));
        let block = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(table_x_m, p.half_height_m, 0.0))
                .can_sleep(false),
        );
        let volume = 8.0 * p.half_width_m * p.half_height_m * DEPTH_M;
        let bx = ColliderBuilder::cuboid(p.half_width_m, p.half_height_m, DEPTH_M)
            .density(p.mass_kg / volume)
            .friction(p.friction)
            .restitution(p.restitution)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .restitution_combine_rule(CoefficientCombineRule::Min);
        world.insert_collider(bx, Some(block));
        Self {
            world,
            table,
            block,
            params: p.clone(),
            dt: dt_s,
            x0: table_x_m,
            table_x: table_x_m,
            vx_prev: 0.0,
            table_v: 0.0,
            state: BlockState::default(),
        }
    }

    pub fn params(&self) -> &BlockParams {
        &self.params
    }

    /// Move the table to `table_x_m` over one step and step the contact world; returns the
    /// block's state after it (its force on the table is its momentum change over the step:
    /// contact is the only horizontal force on it).
    pub fn step(&mut self, table_x_m: f64) -> BlockState {
        let table_v = (table_x_m - self.table_x) / self.dt;
        let table_a = (table_v - self.table_v) / self.dt;
        self.table_v = table_v;
        self.table_x = table_x_m;
        if let Some(t) = self.world.bodies.get_mut(self.table) {
            t.set_next_kinematic_translation(Vector::new(table_x_m, -TABLE_PLATE_M, 0.0));
        }
        self.world.step();
        let (x, y, q, vx) = match self.world.bodies.get(self.block) {
            Some(b) => {
                let t = b.translation();
                (t.x, t.y, *b.rotation(), b.linvel().x)
            }
            None => return self.state,
        };
        let theta = 2.0 * q.z.atan2(q.w);
        let (b, h) = (self.params.half_width_m, self.params.half_height_m);
        // Base corners at y ± b·sin θ − h·cos θ: uplift when the higher one leaves the table.
        let (s, c) = theta.sin_cos();
        let highest = y + b * s.abs() - h * c;
        let lifted = if highest > UPLIFT_M { 1.0 } else { 0.0 };
        let block_a = (vx - self.vx_prev) / self.dt;
        let force = -self.params.mass_kg * block_a;
        self.vx_prev = vx;
        self.state = BlockState {
            slip_m: (x - self.x0) - (table_x_m - self.x0),
            rotation_rad: theta,
            uplift: lifted,
            force_on_table_n: force,
            excess_force_n: self.params.mass_kg * (table_a - block_a),
        };
        self.state
    }

    /// The state after the last step.
    pub fn state(&self) -> BlockState {
        self.state
    }

    /// Rotation rate about z, rad/s.
    pub fn angular_velocity(&self) -> f64 {
        self.world
            .bodies
            .get(self.block)
            .map_or(0.0, |b| b.angvel().z)
    }

    /// Tilt the block at rest by `theta` (rad, > 0) about its left base corner, the right
    /// one lifted: a free-rocking start.
    pub fn tilt(&mut self, theta: f64) {
        let (b, h) = (self.params.half_width_m, self.params.half_height_m);
        let (s, c) = theta.sin_cos();
        let cx = self.table_x - b + b * c - h * s;
        let cy = b * s + h * c;
        if let Some(bd) = self.world.bodies.get_mut(self.block) {
            bd.set_translation(Vector::new(cx, cy, 0.0), true);
            bd.set_rotation(
                rapier3d_f64::math::rotation_from_angle(Vector::new(0.0, 0.0, theta)),
                true,
            );
            bd.set_linvel(Vector::ZERO, true);
            bd.set_angvel(Vector::ZERO, true);
        }
        self.x0 = self.table_x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.81;

    /// Drive the table with a = rate·t from rest and return the table acceleration at which
    /// `moved` first holds of the block's state.
    fn onset(p: &BlockParams, rate: f64, moved: impl Fn(&BlockState) -> bool) -> Option<f64> {
        let dt = 1.0 / 4096.0;
        let mut blk = Block::new(p, 0.0, dt);
        // Settle on the table first.
        for _ in 0..2048 {
            blk.step(0.0);
        }
        let (mut x, mut v) = (0.0, 0.0);
        for k in 0..(4096 * 8) {
            let a = rate * k as f64 * dt;
            v += a * dt;
            x += v * dt;
            let st = blk.step(x);
            if moved(&st) {
                return Some(a);
            }
        }
        None
    }

    /// A wide block starts to slide when the table acceleration passes μg.
    #[test]
    fn wide_block_slides_at_mu_g() {
        let p = BlockParams {
            half_width_m: 0.5,
            half_height_m: 0.1,
            friction: 0.3,
            ..Default::default()
        };
        let a = onset(&p, 1.0, |s| s.slip_m.abs() > 2e-4).expect("slides");
        let want = p.friction * G;
        eprintln!("slid at {a:.4} m/s², μg = {want:.4}");
        assert!(
            (a - want).abs() < 0.05 * want,
            "slid at {a:.3} m/s², μg = {want:.3}"
        );
    }

    /// A slender block starts to rock when the table acceleration passes g·b/h.
    #[test]
    fn slender_block_rocks_at_g_b_over_h() {
        let p = BlockParams {
            half_width_m: 0.1,
            half_height_m: 0.5,
            friction: 0.8,
            ..Default::default()
        };
        let a = onset(&p, 1.0, |s| s.rotation_rad.abs() > 1e-3).expect("rocks");
        let want = G * p.half_width_m / p.half_height_m;
        eprintln!("rocked at {a:.4} m/s², g·b/h = {want:.4}");
        assert!(
            (a - want).abs() < 0.05 * want,
            "rocked at {a:.3} m/s², g·b/h = {want:.3}"
        );
    }

    /// Free rocking from rest at θ₀: the first impact keeps the sense of rotation and
    /// scales the rate by e, so the energy left, m·g·R·(cos(α − θ₁) − cos α) at the next
    /// peak θ₁, is e² of the first. Housner's e = 1 − (3/2)·sin²α for a rectangular block
    /// (no bounce, no slip, angular momentum about the new corner conserved).
    #[test]
    fn free_rocking_decays_as_housner_predicts() {
        let p = BlockParams {
            half_width_m: 0.1,
            half_height_m: 0.5,
            friction: 0.8,
            ..Default::default()
        };
        let alpha = (p.half_width_m / p.half_height_m).atan();
        let dt = 1.0 / 4096.0;
        let mut blk = Block::new(&p, 0.0, dt);
        let theta0 = 0.5 * alpha;
        blk.tilt(theta0);
        let thetas: Vec<f64> = (0..4096 * 2).map(|_| blk.step(0.0).rotation_rad).collect();
        // The first peak on the other side.
        let cross = thetas
            .windows(2)
            .position(|w| w[0] > 0.0 && w[1] <= 0.0)
            .expect("an impact");
        let theta1 = thetas[cross..]
            .windows(2)
            .find(|w| w[1] > w[0])
            .map(|w| w[0].abs())
            .expect("a peak after the impact");
        let energy = |t: f64| (alpha - t).cos() - alpha.cos();
        let e = (energy(theta1) / energy(theta0)).sqrt();
        let housner = 1.0 - 1.5 * alpha.sin().powi(2);
        eprintln!("θ₀ {theta0:.4} → θ₁ {theta1:.4} rad: e = {e:.4}, Housner {housner:.4}");
        assert!(e < 1.0, "rocking decays (e = {e})");
        assert!(
            (e - housner).abs() < 0.03,
            "e = {e:.4} vs Housner's {housner:.4}"
        );
    }
}
