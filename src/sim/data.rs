//! Columns recorded by a run (one value per control tick).

/// How a run ended.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum RunStatus {
    #[default]
    Completed,
    /// An interlock tripped at `tick`; the run ended after a controlled stop.
    Tripped { reason: String, tick: u64 },
    /// SIGINT/SIGTERM at `tick`; the run ended after the same controlled stop.
    Interrupted { tick: u64 },
}

impl RunStatus {
    pub fn name(&self) -> &'static str {
        match self {
            RunStatus::Completed => "completed",
            RunStatus::Tripped { .. } => "tripped",
            RunStatus::Interrupted { .. } => "interrupted",
        }
    }
}

/// Run-file dataset path and units of each column of [`RunData`], in field order.
pub const COLUMNS: [(&str, &str); 20] = [
    ("/reference/acceleration", "m/s^2"),
    ("/reference/displacement", "m"),
    ("/table/acceleration", "m/s^2"),
    ("/table/acceleration_true", "m/s^2"),
    ("/table/displacement_true", "m"),
    ("/actuator/displacement", "m"),
    ("/actuator/displacement_true", "m"),
    ("/actuator/displacement_estimate", "m"),
    ("/actuator/displacement_reference", "m"),
    ("/actuator/force", "N"),
    ("/actuator/force_true", "N"),
    ("/actuator/pressure_1", "Pa"),
    ("/actuator/pressure_2", "Pa"),
    ("/valve/command", "V"),
    ("/valve/held", "V"),
    ("/command/feedforward", "V"),
    ("/command/feedback", "V"),
    ("/base/displacement", "m"),
    ("/actuator/pressure_1_measured", "Pa"),
    ("/actuator/pressure_2_measured", "Pa"),
];

/// Run-file dataset path and units of the floors × samples matrices.
pub const MATRICES: [(&str, &str); 4] = [
    ("/specimen/floor_acceleration", "m/s^2"),
    ("/specimen/drift", "m"),
    ("/specimen/floor_displacement", "m"),
    ("/specimen/story_force", "N"),
];

/// Run-file dataset path and units of a free-standing block's series (recorded only when
/// the specimen is a block).
pub const BLOCK_COLUMNS: [(&str, &str); 3] = [
    ("/specimen/block/slip_m", "m"),
    ("/specimen/block/rotation_rad", "rad"),
    ("/specimen/block/uplift", "1"),
];

/// Everything a run records, sampled at the control rate. Tick k holds the state at
/// t = k/fs (before `u[k]` acts) and the command `u[k]` computed from it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunData {
    pub fs_hz: f64,
    pub status: RunStatus,
    /// Ticks by which the transducers' readings (`table_acceleration`, …) lag the truth
    /// (`table_acceleration_true`, …): what a noise-free reading of the truth is delayed by.
    pub sensor_delay_samples: usize,
    pub reference_acceleration: Vec<f64>,
    pub reference_displacement: Vec<f64>,
    pub table_acceleration: Vec<f64>,
    pub table_acceleration_true: Vec<f64>,
    pub table_displacement_true: Vec<f64>,
    pub actuator_displacement: Vec<f64>,
    pub actuator_displacement_true: Vec<f64>,
    pub actuator_displacement_estimate: Vec<f64>,
    pub actuator_displacement_reference: Vec<f64>,
    pub actuator_force: Vec<f64>,
    pub actuator_force_true: Vec<f64>,
    pub chamber_pressure_1: Vec<f64>,
    pub chamber_pressure_2: Vec<f64>,
    pub valve_command: Vec<f64>,
    pub valve_held: Vec<f64>,
    pub command_feedforward: Vec<f64>,
    pub command_feedback: Vec<f64>,
    pub base_displacement: Vec<f64>,
    /// Chamber pressures as the transducers read them, Pa.
    pub pressure_1_measured: Vec<f64>,
    pub pressure_2_measured: Vec<f64>,
    /// Mean of the supply-minus-return pressure reading over the run, Pa (the span the
    /// valve's square-root law is read against; not a series of the run file).
    pub pressure_span_measured_pa: f64,
    /// floors × samples.
    pub floor_acceleration: Vec<Vec<f64>>,
    /// floors × samples.
    pub story_drift: Vec<Vec<f64>>,
    /// floors × samples.
    pub floor_displacement: Vec<Vec<f64>>,
    /// floors × samples: story restoring force (viscous part excluded).
    pub story_force: Vec<Vec<f64>>,
    /// Energy dissipated by each story's hysteresis over the run, J.
    pub hysteretic_energy_j: Vec<f64>,
    /// A block's slip relative to the table (m), rotation (rad) and uplift (0/1); empty
    /// without a block.
    pub block_slip: Vec<f64>,
    pub block_rotation: Vec<f64>,
    pub block_uplift: Vec<f64>,
}

impl RunData {
    /// The load-pressure reading P₁ − P₂ (Pa), sample by sample, from the measured chamber
    /// pressures.
    pub fn load_pressure_measured(&self) -> Vec<f64> {
        self.pressure_1_measured
            .iter()
            .zip(&self.pressure_2_measured)
            .map(|(a, b)| a - b)
            .collect()
    }

    pub fn with_capacity(n: usize, floors: usize, fs_hz: f64) -> Self {
        let v = || Vec::with_capacity(n);
        Self {
            fs_hz,
            status: RunStatus::Completed,
            sensor_delay_samples: 0,
            reference_acceleration: v(),
            reference_displacement: v(),
            table_acceleration: v(),
            table_acceleration_true: v(),
            table_displacement_true: v(),
            actuator_displacement: v(),
            actuator_displacement_true: v(),
            actuator_displacement_estimate: v(),
            actuator_displacement_reference: v(),
            actuator_force: v(),
            actuator_force_true: v(),
            chamber_pressure_1: v(),
            chamber_pressure_2: v(),
            valve_command: v(),
            valve_held: v(),
            command_feedforward: v(),
            command_feedback: v(),
            base_displacement: v(),
            pressure_1_measured: v(),
            pressure_2_measured: v(),
            pressure_span_measured_pa: 0.0,
            floor_acceleration: (0..floors).map(|_| v()).collect(),
            story_drift: (0..floors).map(|_| v()).collect(),
            floor_displacement: (0..floors).map(|_| v()).collect(),
            story_force: (0..floors).map(|_| v()).collect(),
            hysteretic_energy_j: vec![0.0; floors],
            block_slip: Vec::new(),
            block_rotation: Vec::new(),
            block_uplift: Vec::new(),
        }
    }

    /// Samples recorded.
    pub fn len(&self) -> usize {
        self.valve_command.len()
    }

    pub fn is_empty(&self) -> bool {
        self.valve_command.is_empty()
    }

    /// Keep the first `n` samples of every column.
    pub fn truncate(&mut self, n: usize) {
        for (_, _, c) in self.columns_mut() {
            c.truncate(n);
        }
        for (_, _, rows) in self.matrices_mut() {
            for r in rows.iter_mut() {
                r.truncate(n);
            }
        }
        for (_, _, c) in self.block_columns_mut() {
            c.truncate(n);
        }
    }

    /// A block's series with their dataset path and units (empty vectors without a block).
    pub fn block_columns(&self) -> [(&'static str, &'static str, &Vec<f64>); 3] {
        let [a, b, c] = BLOCK_COLUMNS;
        [
            (a.0, a.1, &self.block_slip),
            (b.0, b.1, &self.block_rotation),
            (c.0, c.1, &self.block_uplift),
        ]
    }

    /// As [`RunData::block_columns`], mutable.
    pub fn block_columns_mut(&mut self) -> [(&'static str, &'static str, &mut Vec<f64>); 3] {
        let [a, b, c] = BLOCK_COLUMNS;
        [
            (a.0, a.1, &mut self.block_slip),
            (b.0, b.1, &mut self.block_rotation),
            (c.0, c.1, &mut self.block_uplift),
        ]
    }

    /// The per-tick columns with their run-file dataset path and units (one table shared
    /// by the writer, the reader and the viewers).
    pub fn columns(&self) -> [(&'static str, &'static str, &Vec<f64>); 20] {
        let [a, b, c, d, e, f, g, h, i, j, k, l, m, n, o, p, q, r, s, t] = COLUMNS;
        [
            (a.0, a.1, &self.reference_acceleration),
            (b.0, b.1, &self.reference_displacement),
            (c.0, c.1, &self.table_acceleration),
            (d.0, d.1, &self.table_acceleration_true),
            (e.0, e.1, &self.table_displacement_true),
            (f.0, f.1, &self.actuator_displacement),
            (g.0, g.1, &self.actuator_displacement_true),
            (h.0, h.1, &self.actuator_displacement_estimate),
            (i.0, i.1, &self.actuator_displacement_reference),
            (j.0, j.1, &self.actuator_force),
            (k.0, k.1, &self.actuator_force_true),
            (l.0, l.1, &self.chamber_pressure_1),
            (m.0, m.1, &self.chamber_pressure_2),
            (n.0, n.1, &self.valve_command),
            (o.0, o.1, &self.valve_held),
            (p.0, p.1, &self.command_feedforward),
            (q.0, q.1, &self.command_feedback),
            (r.0, r.1, &self.base_displacement),
            (s.0, s.1, &self.pressure_1_measured),
            (t.0, t.1, &self.pressure_2_measured),
        ]
    }

    /// As [`RunData::columns`], mutable (same order).
    pub fn columns_mut(&mut self) -> [(&'static str, &'static str, &mut Vec<f64>); 20] {
        let [a, b, c, d, e, f, g, h, i, j, k, l, m, n, o, p, q, r, s, t] = COLUMNS;
        [
            (a.0, a.1, &mut self.reference_acceleration),
            (b.0, b.1, &mut self.reference_displacement),
            (c.0, c.1, &mut self.table_acceleration),
            (d.0, d.1, &mut self.table_acceleration_true),
            (e.0, e.1, &mut self.table_displacement_true),
            (f.0, f.1, &mut self.actuator_displacement),
            (g.0, g.1, &mut self.actuator_displacement_true),
            (h.0, h.1, &mut self.actuator_displacement_estimate),
            (i.0, i.1, &mut self.actuator_displacement_reference),
            (j.0, j.1, &mut self.actuator_force),
            (k.0, k.1, &mut self.actuator_force_true),
            (l.0, l.1, &mut self.chamber_pressure_1),
            (m.0, m.1, &mut self.chamber_pressure_2),
            (n.0, n.1, &mut self.valve_command),
            (o.0, o.1, &mut self.valve_held),
            (p.0, p.1, &mut self.command_feedforward),
            (q.0, q.1, &mut self.command_feedback),
            (r.0, r.1, &mut self.base_displacement),
            (s.0, s.1, &mut self.pressure_1_measured),
            (t.0, t.1, &mut self.pressure_2_measured),
        ]
    }

    /// The per-floor matrices (floors × samples) with dataset path and units.
    pub fn matrices(&self) -> [(&'static str, &'static str, &Vec<Vec<f64>>); 4] {
        let [a, b, c, d] = MATRICES;
        [
            (a.0, a.1, &self.floor_acceleration),
            (b.0, b.1, &self.story_drift),
            (c.0, c.1, &self.floor_displacement),
            (d.0, d.1, &self.story_force),
        ]
    }

    /// As [`RunData::matrices`], mutable.
    pub fn matrices_mut(&mut self) -> [(&'static str, &'static str, &mut Vec<Vec<f64>>); 4] {
        let [a, b, c, d] = MATRICES;
        [
            (a.0, a.1, &mut self.floor_acceleration),
            (b.0, b.1, &mut self.story_drift),
            (c.0, c.1, &mut self.floor_displacement),
            (d.0, d.1, &mut self.story_force),
        ]
    }

    /// Time of each sample, s (from the integer tick).
    pub fn time_s(&self) -> Vec<f64> {
        (0..self.len()).map(|k| k as f64 / self.fs_hz).collect()
    }
}
