//! The batch ring between the tick that records and the log's writer: a few fixed-size
//! slots in one shared memory mapping, each holding the ticks of one MCAP chunk.
//!
//! One producer (the recorder, on the control thread) fills a slot in place and publishes
//! it; one consumer (the writer: a thread of this process, or a writer process forked
//! from it, see [`crate::writer`]) writes the published slots in order and marks
//! them consumed. The mapping is `MAP_SHARED | MAP_ANONYMOUS`, so a forked writer sees
//! every slot the recorder publishes, and keeps seeing them after the recorder's process
//! is gone: that is what lets a killed run's log lose only the slot being filled.
//!
//! Two counters in the mapping's header say who owns what: batches `consumed..published`
//! (counted from the start) are the writer's, every other slot is the recorder's. The
//! recorder publishes with a release store after filling a slot; the writer reads the
//! slot after an acquire load, and hands it back the same way.
//!
//! Which slot holds a batch is the recorder's choice, written in the mapping's table of
//! places (indexed by the batch's number modulo the slot count) before the batch is
//! published: it takes the slot the writer handed back last. While the writer keeps up,
//! the recorder so cycles through two or three slots whose pages are mapped already,
//! rather than through all of them: every first touch of a page of shared memory is a page
//! fault, and a 64-slot ring's first lap cost up to a third of a 10 s standstill's dry run
//! (`docs/measurements.md`).
//!
//! A slot holds plain `Copy` data only ([`TickCopy`], [`EventCopy`], text bytes): the
//! record's borrowed fields are left empty (the empty `&'static str` and `&[]`), which the
//! forked writer, a copy of this process, reads at the same addresses.

use std::cell::UnsafeCell;
use std::io;
use std::mem::{align_of, size_of};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use draisine_engine::record::{EventKind, TickRecord};

/// One tick as the writer gets it: the record's values, its borrowed text (a new mode's
/// name, the events' messages) copied into the slot's text.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TickCopy {
    /// The record's values (its `mode` and `events` are left empty: they are below).
    pub record: TickRecord<'static>,
    /// The new mode's name (a span of the slot's text), when the mode changed at this tick.
    pub mode: Option<(u32, u32)>,
    /// This tick's events: a span of the slot's events.
    pub events: (u32, u32),
    /// The numeric groups are written for this tick (decimation).
    pub groups: bool,
}

/// An event of a [`TickCopy`]: its kind and its message (a span of the slot's text).
#[derive(Debug, Clone, Copy)]
pub(crate) struct EventCopy {
    pub kind: EventKind,
    pub message: (u32, u32),
    /// The cause's name (an empty span: none).
    pub cause: (u32, u32),
}

/// What the writer does with a slot once its ticks are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub(crate) enum SlotKind {
    /// Close the chunk and hand it to the operating system.
    Chunk = 0,
    /// End the log: the `draisine.end` record (from the slot's end fields) and the
    /// summary section.
    Close = 1,
    /// End the log without an end record (the recorder was dropped unfinished): the
    /// summary section only.
    Abandon = 2,
}

/// The fixed part of a slot.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
struct SlotHeader {
    /// A [`SlotKind`] (kept as its number: the writer reads what the recorder wrote).
    kind: u32,
    ticks: u32,
    events: u32,
    text: u32,
    /// For [`SlotKind::Close`]: the end record's fields (its strings follow the batch's
    /// text in the slot's text area).
    dropped_batches: u64,
    wall_time_s: f64,
    outcome_len: u32,
    reason_len: u32,
    expected: bool,
}

/// What a [`SlotKind::Close`] slot carries besides its ticks.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SlotEnd<'a> {
    pub outcome: &'a str,
    pub reason: &'a str,
    pub expected: bool,
    pub wall_time_s: f64,
    pub dropped_batches: u64,
}

/// The writer is still writing.
pub(crate) const RUNNING: u32 = 0;
/// The writer ended the log.
pub(crate) const ENDED: u32 = 1;
/// The writer stopped at an error (its text is in the header).
pub(crate) const FAILED: u32 = 2;

/// Bytes of an error's text kept in the header.
const ERROR_BYTES: usize = 1024;

/// The mapping's header: the two counters and what the writer reports when it stops.
#[repr(C)]
struct Header {
    published: AtomicU64,
    consumed: AtomicU64,
    state: AtomicU32,
    /// Non-zero once the writer has written the log's start (a writer process writes it
    /// itself, see `fork_writer`).
    started: AtomicU32,
    error_len: AtomicU32,
    messages: AtomicU64,
    /// Written by the writer through a shared reference (hence the cell), once, before
    /// the release store of `error_len`.
    error: UnsafeCell<[u8; ERROR_BYTES]>,
}

/// Events one slot holds (a batch holds a few: transitions, segment ends, failsafes).
pub(crate) const SLOT_EVENTS: usize = 1024;
/// Text bytes one slot holds (mode names and event messages).
pub(crate) const SLOT_TEXT: usize = 64 * 1024;

const fn align_up(n: usize, a: usize) -> usize {
    n.div_ceil(a) * a
}

/// The shared mapping: a header, the table of places, then `slots` slots of
/// `ticks_per_slot` ticks each.
pub(crate) struct Ring {
    base: *mut u8,
    len: usize,
    slots: u64,
    ticks_per_slot: usize,
    slot_bytes: usize,
    /// Where the table of places starts (after the header): for batch `seq`, the slot
    /// that holds it at `seq % slots`, written by the recorder before it publishes.
    places_at: usize,
    /// Where the first slot starts (after the table), bytes from the mapping's start.
    slots_at: usize,
    /// Where a slot's ticks, events and text start, bytes from the slot's start.
    ticks_at: usize,
    events_at: usize,
    text_at: usize,
    /// The recorder's own bookkeeping of free slots (never read by the writer).
    free: Mutex<FreeSlots>,
}

/// The slots the writer has handed back, the last one on top.
struct FreeSlots {
    stack: Vec<u32>,
    /// Batches before this one have had their slots put back on the stack.
    reclaimed: u64,
}

// The mapping is shared by design; who may touch which slot is decided by the header's
// atomic counters (see the module's doc).
unsafe impl Send for Ring {}
unsafe impl Sync for Ring {}

impl Ring {
    /// Map a ring of `slots` slots of `ticks_per_slot` ticks each (zeroed pages, touched
    /// only as they are used).
    pub fn new(slots: usize, ticks_per_slot: usize) -> io::Result<Ring> {
        let a = 64;
        let places_at = align_up(size_of::<Header>(), a);
        let header = align_up(places_at + slots * size_of::<AtomicU32>(), a);
        let ticks_at = align_up(size_of::<SlotHeader>(), align_of::<TickCopy>().max(16));
        let events_at = align_up(
            ticks_at + ticks_per_slot * size_of::<TickCopy>(),
            align_of::<EventCopy>().max(16),
        );
        let text_at = align_up(events_at + SLOT_EVENTS * size_of::<EventCopy>(), 16);
        let slot_bytes = align_up(text_at + SLOT_TEXT, a);
        let len = header + slots * slot_bytes;
        // SAFETY: a new anonymous mapping; no existing memory is affected.
        let base = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED | libc::MAP_ANONYMOUS,
                -1,
                0,
            )
        };
        if base == libc::MAP_FAILED {
            return Err(io::Error::last_os_error());
        }
        Ok(Ring {
            base: base.cast(),
            len,
            slots: slots as u64,
            ticks_per_slot,
            slot_bytes,
            places_at,
            slots_at: header,
            ticks_at,
            events_at,
            text_at,
            free: Mutex::new(FreeSlots {
                stack: (0..slots as u32).rev().collect(),
                reclaimed: 0,
            }),
        })
    }

    /// The first slot to fill (batch 0). The recorder calls this once.
    pub fn start(&self) -> Filling {
        self.fill(0)
    }

    /// The entry of the table of places for batch `seq`.
    fn place_entry(&self, seq: u64) -> &AtomicU32 {
        // SAFETY: the table lies inside the mapping, aligned, zeroed at first (valid
        // atomics); `seq % slots` is within it.
        unsafe {
            &*self
                .base
                .add(self.places_at)
                .cast::<AtomicU32>()
                .add((seq % self.slots) as usize)
        }
    }

    /// A slot for batch `seq` (`consumed..seq` are the writer's, so a slot is free): the
    /// one the writer handed back last, whose pages are mapped and warm.
    fn fill(&self, seq: u64) -> Filling {
        let mut free = self.free.lock().unwrap_or_else(|e| e.into_inner());
        let consumed = self.consumed();
        // Put back the slots of the batches written since the last call, in order, so
        // that the last written is on top. Read before `seq`'s entry is written below: it
        // may be the entry of batch `seq - slots`.
        while free.reclaimed < consumed {
            let place = self.place_entry(free.reclaimed).load(Ordering::Relaxed);
            free.stack.push(place);
            free.reclaimed += 1;
        }
        // Not empty: at most `slots - 1` batches are the writer's (the recorder waits for
        // room before it publishes), so one of the `slots` slots is free. Slot 0 is the
        // fallback for a broken count (`slot_base` keeps every place inside the ring).
        debug_assert!(!free.stack.is_empty(), "no free slot for batch {seq}");
        let place = free.stack.pop().unwrap_or(0);
        self.place_entry(seq).store(place, Ordering::Relaxed);
        Filling::new(seq, place)
    }

    fn header(&self) -> &Header {
        // SAFETY: the mapping starts with a zeroed (valid: atomics and bytes) header.
        unsafe { &*self.base.cast::<Header>() }
    }

    /// Slots the recorder has published.
    pub fn published(&self) -> u64 {
        self.header().published.load(Ordering::Acquire)
    }

    /// Slots the writer has written and handed back.
    pub fn consumed(&self) -> u64 {
        self.header().consumed.load(Ordering::Acquire)
    }

    /// The writer's state ([`RUNNING`], [`ENDED`], [`FAILED`]).
    pub fn state(&self) -> u32 {
        self.header().state.load(Ordering::Acquire)
    }

    /// The writer has written the log's start.
    pub fn started(&self) -> bool {
        self.header().started.load(Ordering::Acquire) != 0
    }

    /// The writer says it has written the log's start.
    pub fn set_started(&self) {
        self.header().started.store(1, Ordering::Release);
    }

    /// Messages the writer wrote (complete once it has ended).
    pub fn messages(&self) -> u64 {
        self.header().messages.load(Ordering::Acquire)
    }

    /// The writer's error text, once it has [`FAILED`].
    pub fn error(&self) -> String {
        let n = (self.header().error_len.load(Ordering::Acquire) as usize).min(ERROR_BYTES);
        // SAFETY: the writer wrote these bytes before the release store of `error_len`.
        let bytes =
            unsafe { std::slice::from_raw_parts(self.header().error.get().cast::<u8>(), n) };
        String::from_utf8_lossy(bytes).into_owned()
    }

    /// The writer stops: record its message count and, for a failure, its error.
    pub fn set_ended(&self, messages: u64, error: Option<&str>) {
        let h = self.header();
        h.messages.store(messages, Ordering::Release);
        if let Some(e) = error {
            let n = floor_char_boundary(e, ERROR_BYTES);
            // SAFETY: only the writer writes the error bytes, once, before it stops.
            unsafe {
                std::ptr::copy_nonoverlapping(e.as_ptr(), h.error.get().cast::<u8>(), n);
            }
            h.error_len.store(n as u32, Ordering::Release);
            h.state.store(FAILED, Ordering::Release);
        } else {
            h.state.store(ENDED, Ordering::Release);
        }
    }

    /// Number of slots.
    pub fn slots(&self) -> u64 {
        self.slots
    }

    /// Where slot `place` starts, bytes from the mapping's start (taken modulo the slot
    /// count: whatever a place says, it is inside the ring).
    fn slot_base(&self, place: u32) -> usize {
        self.slots_at + (u64::from(place) % self.slots) as usize * self.slot_bytes
    }

    fn slot_header(&self, place: u32) -> *mut SlotHeader {
        // SAFETY: inside the mapping, 64-byte aligned.
        unsafe { self.base.add(self.slot_base(place)).cast() }
    }

    fn ticks_ptr(&self, place: u32) -> *mut TickCopy {
        // SAFETY: inside the mapping, aligned for `TickCopy` (see `Ring::new`).
        unsafe { self.base.add(self.ticks_at + self.slot_base(place)).cast() }
    }

    fn events_ptr(&self, place: u32) -> *mut EventCopy {
        // SAFETY: inside the mapping, aligned for `EventCopy`.
        unsafe { self.base.add(self.events_at + self.slot_base(place)).cast() }
    }

    fn text_ptr(&self, place: u32) -> *mut u8 {
        // SAFETY: inside the mapping.
        unsafe { self.base.add(self.text_at + self.slot_base(place)) }
    }

    /// Publish the slot `fill` filled, with `kind` (and the end fields for
    /// [`SlotKind::Close`]): it becomes the writer's. Returns the next slot to fill.
    pub fn publish(&self, mut fill: Filling, kind: SlotKind, end: Option<&SlotEnd<'_>>) -> Filling {
        debug_assert_eq!(fill.seq, self.header().published.load(Ordering::Relaxed));
        let mut header = SlotHeader {
            kind: kind as u32,
            ticks: fill.ticks,
            events: fill.events,
            text: fill.text,
            dropped_batches: 0,
            wall_time_s: f64::NAN,
            outcome_len: 0,
            reason_len: 0,
            expected: false,
        };
        if let Some(end) = end {
            header.dropped_batches = end.dropped_batches;
            header.wall_time_s = end.wall_time_s;
            header.expected = end.expected;
            header.outcome_len = self
                .push_text(&mut fill, end.outcome)
                .map_or(0, |(a, b)| b - a);
            header.reason_len = self
                .push_text(&mut fill, end.reason)
                .map_or(0, |(a, b)| b - a);
        }
        // SAFETY: the slot is the recorder's until the store below.
        unsafe { self.slot_header(fill.place).write(header) };
        self.header()
            .published
            .store(fill.seq + 1, Ordering::Release);
        self.fill(fill.seq + 1)
    }

    /// The slot `fill` has room for one more tick with `events` events and `text` bytes
    /// of text.
    pub fn has_room(&self, fill: &Filling, events: usize, text: usize) -> bool {
        (fill.ticks as usize) < self.ticks_per_slot
            && fill.events as usize + events <= SLOT_EVENTS
            && fill.text as usize + text <= SLOT_TEXT
    }

    /// Copy `s` into the text of the slot `fill` fills (cut at a character boundary where
    /// it does not fit); its span, `None` when nothing of it fits.
    pub fn push_text(&self, fill: &mut Filling, s: &str) -> Option<(u32, u32)> {
        let room = SLOT_TEXT - fill.text as usize;
        let n = floor_char_boundary(s, room);
        let start = fill.text;
        // SAFETY: the slot is the recorder's (see `Filling`); `start + n <= SLOT_TEXT`.
        unsafe {
            std::ptr::copy_nonoverlapping(
                s.as_ptr(),
                self.text_ptr(fill.place).add(start as usize),
                n,
            );
        }
        fill.text += n as u32;
        (n > 0 || s.is_empty()).then_some((start, fill.text))
    }

    /// Add an event to the slot `fill` fills (dropped when it has no room for more
    /// events: more than [`SLOT_EVENTS`] in one tick).
    pub fn push_event(&self, fill: &mut Filling, kind: EventKind, message: &str, cause: &str) {
        if fill.events as usize >= SLOT_EVENTS {
            return;
        }
        let message = self
            .push_text(fill, message)
            .unwrap_or((fill.text, fill.text));
        let cause = if cause.is_empty() {
            (fill.text, fill.text)
        } else {
            self.push_text(fill, cause)
                .unwrap_or((fill.text, fill.text))
        };
        // SAFETY: the slot is the recorder's; `events < SLOT_EVENTS`.
        unsafe {
            self.events_ptr(fill.place)
                .add(fill.events as usize)
                .write(EventCopy {
                    kind,
                    message,
                    cause,
                });
        }
        fill.events += 1;
    }

    /// Add a tick to the slot `fill` fills (dropped when the slot is full: the recorder
    /// checks [`Ring::has_room`] first).
    pub fn push_tick(&self, fill: &mut Filling, tick: TickCopy) {
        if fill.ticks as usize >= self.ticks_per_slot {
            return;
        }
        // SAFETY: the slot is the recorder's; `ticks < ticks_per_slot`.
        unsafe {
            self.ticks_ptr(fill.place)
                .add(fill.ticks as usize)
                .write(tick);
        }
        fill.ticks += 1;
    }

    /// The writer's view of slot `seq` (published, not yet consumed).
    ///
    /// # Safety
    /// Only the writer calls this, for a slot in `consumed..published`.
    pub unsafe fn slot_ref(&self, seq: u64) -> SlotRef<'_> {
        // The recorder wrote the entry before publishing the batch (the caller's acquire
        // load of `published` saw that).
        let place = self.place_entry(seq).load(Ordering::Relaxed);
        // SAFETY: the recorder wrote the header before publishing the slot.
        let header = unsafe { self.slot_header(place).read() };
        SlotRef {
            ring: self,
            place,
            header,
        }
    }

    /// Hand slot `seq` back to the recorder.
    pub fn consume(&self, seq: u64) {
        self.header().consumed.store(seq + 1, Ordering::Release);
    }
}

impl Drop for Ring {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `Ring::new`, unmapped once.
        unsafe {
            libc::munmap(self.base.cast(), self.len);
        }
    }
}

/// The largest `n' <= n` at a character boundary of `s` (`s.len()` when shorter).
fn floor_char_boundary(s: &str, n: usize) -> usize {
    if n >= s.len() {
        return s.len();
    }
    (0..=n).rev().find(|&i| s.is_char_boundary(i)).unwrap_or(0)
}

/// The slot the recorder is filling: its sequence number and how much it holds.
///
/// Only the recorder makes one, for the slot after the last it published; the writer
/// does not touch that slot until it is published (the recorder waits for room first).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Filling {
    seq: u64,
    /// The slot that holds it.
    place: u32,
    ticks: u32,
    events: u32,
    text: u32,
}

impl Filling {
    /// Batch `seq`, empty, in slot `place`.
    fn new(seq: u64, place: u32) -> Filling {
        Filling {
            seq,
            place,
            ticks: 0,
            events: 0,
            text: 0,
        }
    }

    /// The slot's sequence number.
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// Ticks in the slot.
    pub fn ticks(&self) -> usize {
        self.ticks as usize
    }

    /// Events in the slot.
    pub fn events(&self) -> u32 {
        self.events
    }

    /// Empty the slot (a dropped batch), to fill it again.
    pub fn clear(&mut self) {
        *self = Filling::new(self.seq, self.place);
    }
}

/// The writer's view of a published slot.
pub(crate) struct SlotRef<'a> {
    ring: &'a Ring,
    place: u32,
    header: SlotHeader,
}

impl SlotRef<'_> {
    /// What to do after the ticks.
    pub fn kind(&self) -> SlotKind {
        match self.header.kind {
            0 => SlotKind::Chunk,
            1 => SlotKind::Close,
            _ => SlotKind::Abandon,
        }
    }

    /// The slot's ticks.
    pub fn ticks(&self) -> &[TickCopy] {
        let n = (self.header.ticks as usize).min(self.ring.ticks_per_slot);
        // SAFETY: the recorder wrote `n` ticks before publishing the slot.
        unsafe { std::slice::from_raw_parts(self.ring.ticks_ptr(self.place), n) }
    }

    /// The slot's events.
    pub fn events(&self) -> &[EventCopy] {
        let n = (self.header.events as usize).min(SLOT_EVENTS);
        // SAFETY: the recorder wrote `n` events before publishing the slot.
        unsafe { std::slice::from_raw_parts(self.ring.events_ptr(self.place), n) }
    }

    fn text_bytes(&self) -> &[u8] {
        let h = &self.header;
        let n = (h.text as usize + h.outcome_len as usize + h.reason_len as usize).min(SLOT_TEXT);
        // SAFETY: the recorder wrote `n` text bytes before publishing the slot.
        unsafe { std::slice::from_raw_parts(self.ring.text_ptr(self.place), n) }
    }

    /// A span of the slot's text ("" for a span that is not text: never written so).
    pub fn text(&self, span: (u32, u32)) -> &str {
        self.text_bytes()
            .get(span.0 as usize..span.1 as usize)
            .and_then(|b| std::str::from_utf8(b).ok())
            .unwrap_or("")
    }

    /// The end fields of a [`SlotKind::Close`] slot.
    pub fn end(&self) -> SlotEnd<'_> {
        let h = &self.header;
        let text = h.text;
        let outcome = (text, text + h.outcome_len);
        let reason = (outcome.1, outcome.1 + h.reason_len);
        SlotEnd {
            outcome: self.text(outcome),
            reason: self.text(reason),
            expected: h.expected,
            wall_time_s: h.wall_time_s,
            dropped_batches: h.dropped_batches,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use draisine_engine::behaviour::{BehaviourStatus, Reference};
    use draisine_engine::plant::{Command, Observation};

    fn tick(t_s: f64) -> TickCopy {
        TickCopy {
            record: TickRecord {
                t_s,
                mode: "",
                observation: Observation::default(),
                truth: None,
                reference: Reference::default(),
                command_requested: Command::default(),
                command_applied: Command::default(),
                status: BehaviourStatus::default(),
                distance_m: 0.0,
                truth_track: None,
                events: &[],
            },
            mode: None,
            events: (0, 0),
            groups: true,
        }
    }

    /// Publish `batches` batches of 3 ticks (tick `j` of batch `b` at `b * 10 + j`, its
    /// event's text "b"), the writer handing back the batches older than `lag(b)` behind
    /// before batch `b` is filled; check that the writer reads each batch as it was
    /// filled, in order, and return the slots used.
    fn run(
        slots: usize,
        batches: u64,
        lag: impl Fn(u64) -> u64,
    ) -> std::collections::BTreeSet<u32> {
        let ring = Ring::new(slots, 3).expect("maps");
        let mut fill = ring.start();
        let mut used = std::collections::BTreeSet::new();
        let mut next_read = 0u64;
        let read = |seq: u64| {
            // SAFETY: `seq` is published and not yet consumed (the test is both sides).
            let slot = unsafe { ring.slot_ref(seq) };
            let ticks: Vec<f64> = slot.ticks().iter().map(|t| t.record.t_s).collect();
            let base = seq as f64 * 10.0;
            assert_eq!(ticks, vec![base, base + 1.0, base + 2.0], "batch {seq}");
            assert_eq!(slot.events().len(), 1, "batch {seq}");
            assert_eq!(slot.text(slot.events()[0].message), seq.to_string());
            ring.consume(seq);
        };
        for b in 0..batches {
            assert_eq!(fill.seq(), b);
            used.insert(fill.place);
            for j in 0..3 {
                ring.push_tick(&mut fill, tick(b as f64 * 10.0 + j as f64));
            }
            ring.push_event(&mut fill, EventKind::Info, &b.to_string(), "");
            // The recorder's wait before it publishes (`McapRecorder::hand_over`): fewer
            // than `slots - 1` batches are the writer's, so that the next has a slot.
            let keep = lag(b).min(slots as u64 - 2);
            while next_read + keep < b {
                read(next_read);
                next_read += 1;
            }
            fill = ring.publish(fill, SlotKind::Chunk, None);
        }
        while next_read < batches {
            read(next_read);
            next_read += 1;
        }
        used
    }

    #[test]
    fn a_writer_that_keeps_up_gets_its_batches_in_the_same_few_slots() {
        // Written as soon as published, or one behind: two or three slots of 64, so the
        // recorder touches no new page after the first few batches.
        assert_eq!(run(64, 500, |_| 0).len(), 2);
        assert_eq!(run(64, 500, |_| 1).len(), 3);
    }

    #[test]
    fn a_writer_that_falls_behind_gets_every_batch_in_order() {
        // Lags that grow to the ring's limit and shrink again, and a lag that jumps about:
        // no slot is refilled before the writer has handed it back.
        let used = run(8, 400, |b| (b / 10) % 9);
        assert_eq!(used.len(), 8);
        run(8, 400, |b| (b * 7919) % 13);
        run(2, 50, |_| 0);
    }

    #[test]
    fn text_is_cut_at_a_character_boundary() {
        assert_eq!(floor_char_boundary("héllo", 2), 1);
        assert_eq!(floor_char_boundary("héllo", 3), 3);
        assert_eq!(floor_char_boundary("abc", 10), 3);
    }
}
