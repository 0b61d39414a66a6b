//! The drivers' trouble changes as events of the run's log.
//!
//! [`watch`] splits one job between a [`Plant`] and a [`Recorder`], which the runner
//! borrows separately: [`Watched`] runs the [`RobotPlant`] and hands every new
//! [`TroubleChange`] of its watchdog to [`TroubleRecorder`], which adds each to the next
//! tick it records as a `drivers` event (`heartbeat lost (node 3)`). The
//! change of a cycle so lands in the tick that observes it: the tick whose failsafe it
//! causes, before the failsafe's own event.
//!
//! Nothing allocates while all is well: the queue has the trouble log's fixed capacity,
//! and the messages are formatted only for a tick that has changes to record.

use std::cell::RefCell;
use std::rc::Rc;

use draisine_engine::record::{Event, EventKind, Recorder, TickRecord};
use draisine_engine::{Command, Observation, Plant, PlantConfig, PlantError};

use crate::plant::{RobotPlant, TROUBLE_LOG_CAPACITY, TroubleChange};
use crate::transport::CanBus;

type Queue = Rc<RefCell<Vec<TroubleChange>>>;

/// The robot plant, passing its watchdog's changes on to a [`TroubleRecorder`].
pub struct Watched<'p, B: CanBus> {
    plant: &'p mut RobotPlant<B>,
    seen: usize,
    queue: Queue,
}

/// A recorder that adds the drivers' trouble changes to the ticks it passes on.
pub struct TroubleRecorder<R: Recorder> {
    inner: R,
    queue: Queue,
    messages: Vec<String>,
}

/// The plant and recorder pair for one run of `plant` recorded into `recorder`.
pub fn watch<B: CanBus, R: Recorder>(
    plant: &mut RobotPlant<B>,
    recorder: R,
) -> (Watched<'_, B>, TroubleRecorder<R>) {
    let queue: Queue = Rc::new(RefCell::new(Vec::with_capacity(TROUBLE_LOG_CAPACITY)));
    let seen = plant.trouble_log().len();
    (
        Watched {
            plant,
            seen,
            queue: Rc::clone(&queue),
        },
        TroubleRecorder {
            inner: recorder,
            queue,
            messages: Vec::new(),
        },
    )
}

impl<B: CanBus> Watched<'_, B> {
    /// The true state of the robot where the bus emulates it ([`CanBus::truth`]).
    pub fn truth(&self) -> Option<draisine_engine::Observation> {
        self.plant.bus().truth()
    }

    /// The robot plant.
    pub fn plant(&self) -> &RobotPlant<B> {
        self.plant
    }
}

impl<B: CanBus> Plant for Watched<'_, B> {
    fn observe(&mut self) -> Observation {
        self.plant.observe()
    }

    fn enter_mode(&mut self, config: &PlantConfig) {
        self.plant.enter_mode(config);
    }

    fn actuate(&mut self, command: &Command) {
        self.plant.actuate(command);
    }

    fn advance(&mut self, dt: f64) -> Result<(), PlantError> {
        let result = self.plant.advance(dt);
        let log = self.plant.trouble_log();
        if log.len() > self.seen {
            let mut q = self.queue.borrow_mut();
            for c in &log[self.seen..] {
                if q.len() < q.capacity() {
                    q.push(*c);
                }
            }
            self.seen = log.len();
        }
        result
    }
}

impl<R: Recorder> TroubleRecorder<R> {
    /// The recorder inside (to finish it).
    pub fn into_inner(self) -> R {
        self.inner
    }
}

impl<R: Recorder> Recorder for TroubleRecorder<R> {
    fn record(&mut self, tick: &TickRecord<'_>) {
        let mut q = self.queue.borrow_mut();
        if q.is_empty() {
            drop(q);
            self.inner.record(tick);
            return;
        }
        self.messages.clear();
        for c in q.drain(..) {
            self.messages.push(c.describe());
        }
        drop(q);
        let mut events: Vec<Event<'_>> = self
            .messages
            .iter()
            .map(|m| Event {
                kind: EventKind::Drivers,
                message: m,
                cause: None,
            })
            .collect();
        events.extend_from_slice(tick.events);
        self.inner.record(&TickRecord {
            events: &events,
            ..*tick
        });
    }
}
