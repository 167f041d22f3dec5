//! How progress bars and live viewers follow an experiment without the experiment knowing
//! them: the library calls an [`Observer`] at each phase and as the run records samples.

use crate::sim::RunData;

/// A phase of a run, in the order they happen.
#[derive(Clone, Debug, PartialEq)]
pub enum Phase {
    /// The next run of a multi-run experiment (compare, report) begins: its lane.
    Lane { index: usize, name: String },
    /// Identifying the open loop and fitting (`from_file`: only reading and fitting an
    /// identification file).
    Identifying { from_file: bool },
    /// The tick loop: `ticks` at `fs_hz`.
    Running { ticks: u64, fs_hz: f64 },
    /// The tick loop is over (completed, tripped or interrupted).
    RunDone,
    /// A plain ATTC run's trial of another displacement-loop crossover, Hz, begins: a
    /// second tick loop on the same reference ([`super::LoopTrial`]), kept where its J2 is
    /// measurably lower.
    LoopTrial { crossover_hz: f64 },
}

/// Follows a run. Every method has an empty default, so an observer implements only what
/// it shows.
///
/// ```
/// use shakebench::lab::{Observer, Phase};
/// use shakebench::sim::RunData;
/// #[derive(Default)]
/// struct Count { phases: usize, last: u64 }
/// impl Observer for Count {
///     fn phase(&mut self, _: &Phase) { self.phases += 1; }
///     fn progress(&mut self, _: &RunData, done: u64, _: u64) { self.last = done; }
/// }
/// let mut c = Count::default();
/// c.phase(&Phase::RunDone);
/// assert_eq!(c.phases, 1);
/// ```
pub trait Observer {
    /// A new phase begins.
    fn phase(&mut self, _phase: &Phase) {}
    /// The run has recorded `done` of `total` ticks; `data` holds them.
    fn progress(&mut self, _data: &RunData, _done: u64, _total: u64) {}
}

/// Observes nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl Observer for NoObserver {}

/// Two observers, both told everything (e.g. a progress bar and a live viewer).
pub struct Both<'a, A: Observer + ?Sized, B: Observer + ?Sized>(pub &'a mut A, pub &'a mut B);

impl<A: Observer + ?Sized, B: Observer + ?Sized> Observer for Both<'_, A, B> {
    fn phase(&mut self, p: &Phase) {
        self.0.phase(p);
        self.1.phase(p);
    }
    fn progress(&mut self, d: &RunData, done: u64, total: u64) {
        self.0.progress(d, done, total);
        self.1.progress(d, done, total);
    }
}
