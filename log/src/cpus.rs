//! Where a log's writer runs: off the core of the run it writes for.
//!
//! Left to the scheduler, a writer (process or thread) often spends part of a run on the
//! run's own core (likely because the run wakes it at hand-overs, and the kernel tends to
//! wake a task on its waker's core: the mechanism is not measured here, its cost is). The
//! two then take turns on one core while the other idles: a logged standstill held on one
//! core costs several times what it costs on two.
//!
//! So the writer keeps to the CPUs the run's thread may use, less the one that thread is on
//! when the log is created ([`WriterCpus::off_this_one`], applied by the writer itself).
//! The figures, before and after, are in `docs/measurements.md`.
//!
//! The run's own affinity is never touched: an operator who pins the control loop
//! (`taskset`, isolated cores) keeps it where it was put, and the writer keeps off that
//! core. Where the run may use only one CPU, nothing changes (the writer shares it).

/// A set of CPUs for a log's writer, or none (leave it where the scheduler puts it).
#[derive(Clone, Copy)]
pub(crate) struct WriterCpus(Option<libc::cpu_set_t>);

impl WriterCpus {
    /// The calling thread's allowed CPUs without the one it runs on, if that leaves any
    /// (none when the thread may use one CPU only, or the system does not say).
    pub(crate) fn off_this_one() -> Self {
        // SAFETY: `cpu_set_t` is plain bits (all zero is the empty set); the calls only
        // write into `set`, whose size they are given.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            let size = std::mem::size_of::<libc::cpu_set_t>();
            if libc::sched_getaffinity(0, size, &mut set) != 0 {
                return Self(None);
            }
            let Ok(here) = usize::try_from(libc::sched_getcpu()) else {
                return Self(None);
            };
            if here >= 8 * size || !libc::CPU_ISSET(here, &set) {
                return Self(None);
            }
            libc::CPU_CLR(here, &mut set);
            Self((libc::CPU_COUNT(&set) > 0).then_some(set))
        }
    }

    /// How many CPUs the set holds (0: none, the writer is left free).
    #[cfg(test)]
    pub(crate) fn count(&self) -> usize {
        // SAFETY: counts the bits of a valid set.
        self.0
            .map_or(0, |set| unsafe { libc::CPU_COUNT(&set) } as usize)
    }

    /// Whether the set holds `cpu`.
    #[cfg(test)]
    pub(crate) fn holds(&self, cpu: usize) -> bool {
        // SAFETY: reads a bit of a valid set (CPU_ISSET checks the bound).
        self.0
            .is_some_and(|set| unsafe { libc::CPU_ISSET(cpu, &set) })
    }

    /// Keep the calling thread (the writer process's only one, or the recording thread) to
    /// these CPUs. Best effort: a refusal leaves it free, as before.
    pub(crate) fn apply(self) {
        if let Some(set) = self.0 {
            // SAFETY: sets the calling thread's affinity from a valid set.
            unsafe {
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
            }
        }
    }
}

/// The CPUs thread or process `pid` (0: the calling thread) may run on.
#[cfg(test)]
pub(crate) fn allowed(pid: libc::pid_t) -> Vec<usize> {
    // SAFETY: as in `off_this_one`.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let size = std::mem::size_of::<libc::cpu_set_t>();
        assert_eq!(libc::sched_getaffinity(pid, size, &mut set), 0, "pid {pid}");
        (0..8 * size)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// The CPUs the calling thread may use, if there are two or more (else it says the test
/// that asked is skipped).
#[cfg(test)]
pub(crate) fn two_or_more() -> Option<Vec<usize>> {
    let cpus = allowed(0);
    if cpus.len() < 2 {
        eprintln!("skipped: this process may use only CPU {cpus:?}");
        return None;
    }
    Some(cpus)
}

/// Keep the calling thread to `cpus` until the guard is dropped, which gives it back the
/// CPUs it had (a test leaves the thread as it found it, even if it fails).
#[cfg(test)]
#[must_use]
pub(crate) fn keep_to(cpus: &[usize]) -> KeptTo {
    let before = KeptTo(allowed(0));
    set_allowed(cpus);
    before
}

/// Gives the calling thread back the CPUs it had before [`keep_to`], when dropped.
#[cfg(test)]
pub(crate) struct KeptTo(Vec<usize>);

#[cfg(test)]
impl Drop for KeptTo {
    fn drop(&mut self) {
        set_allowed(&self.0);
    }
}

#[cfg(test)]
fn set_allowed(cpus: &[usize]) {
    // SAFETY: as in `off_this_one`.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        let size = std::mem::size_of::<libc::cpu_set_t>();
        assert_eq!(libc::sched_setaffinity(0, size, &set), 0, "{cpus:?}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_on_one_cpu_leaves_its_writer_where_it_is() {
        let cpus = allowed(0);
        {
            let _kept = keep_to(&cpus[..1]);
            let writer = WriterCpus::off_this_one();
            assert_eq!(writer.count(), 0);
            assert!(!writer.holds(cpus[0]));
        }
        // The thread has its CPUs back.
        assert_eq!(allowed(0), cpus);
    }

    #[test]
    fn a_thread_on_two_cpus_sends_its_writer_to_the_other() {
        let Some(cpus) = two_or_more() else { return };
        let _kept = keep_to(&cpus[..2]);
        let writer = WriterCpus::off_this_one();
        // The thread may have moved between the two since: the writer has exactly one
        // of them, never a CPU the thread may not use.
        assert_eq!(writer.count(), 1);
        assert!(writer.holds(cpus[0]) != writer.holds(cpus[1]));
        // And the writer thread that applies it keeps to it.
        let (a, b) = (cpus[0], cpus[1]);
        let inside = std::thread::spawn(move || {
            writer.apply();
            allowed(0)
        })
        .join()
        .expect("the thread");
        assert_eq!(inside.len(), 1);
        assert!(inside[0] == a || inside[0] == b, "{inside:?}");
        assert!(writer.holds(inside[0]));
    }
}
