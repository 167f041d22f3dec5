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

/// Everything a run records, sampled at the control rate. Tick k holds the state at
/// t = k/fs (before u[k] acts) and the command u[k] computed from it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunData {
    pub fs_hz: f64,
    pub status: RunStatus,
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
    /// floors × samples.
    pub floor_acceleration: Vec<Vec<f64>>,
    /// floors × samples.
    pub story_drift: Vec<Vec<f64>>,
    /// floors × samples.
    pub floor_displacement: Vec<Vec<f64>>,
}

impl RunData {
    pub fn with_capacity(n: usize, floors: usize, fs_hz: f64) -> Self {
        let v = || Vec::with_capacity(n);
        Self {
            fs_hz,
            status: RunStatus::Completed,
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
            floor_acceleration: (0..floors).map(|_| v()).collect(),
            story_drift: (0..floors).map(|_| v()).collect(),
            floor_displacement: (0..floors).map(|_| v()).collect(),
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
        for c in [
            &mut self.reference_acceleration,
            &mut self.reference_displacement,
            &mut self.table_acceleration,
            &mut self.table_acceleration_true,
            &mut self.table_displacement_true,
            &mut self.actuator_displacement,
            &mut self.actuator_displacement_true,
            &mut self.actuator_displacement_estimate,
            &mut self.actuator_displacement_reference,
            &mut self.actuator_force,
            &mut self.actuator_force_true,
            &mut self.chamber_pressure_1,
            &mut self.chamber_pressure_2,
            &mut self.valve_command,
            &mut self.valve_held,
            &mut self.command_feedforward,
            &mut self.command_feedback,
            &mut self.base_displacement,
        ] {
            c.truncate(n);
        }
        for rows in [
            &mut self.floor_acceleration,
            &mut self.story_drift,
            &mut self.floor_displacement,
        ] {
            for r in rows.iter_mut() {
                r.truncate(n);
            }
        }
    }

    /// Time of each sample, s (from the integer tick).
    pub fn time_s(&self) -> Vec<f64> {
        (0..self.len()).map(|k| k as f64 / self.fs_hz).collect()
    }
}
