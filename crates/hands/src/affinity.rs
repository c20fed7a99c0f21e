//! CPU pinning of the inference threads: the thread that runs the graph on one CPU while it runs
//! it, each model's XNNPACK worker threads on the others.
//!
//! Why: with a live source the graph idles between frames; when it wakes the workers, the scheduler
//! evidently runs them on the waking thread's CPU, and on a 2-CPU machine the 2-thread models then run at
//! 1-thread speed: a clip paced at 25 fps took 9.5–10 ms per frame unpinned, 5.6–5.9 ms pinned
//! (docs/performance.md, "Thread pinning"). Pinning keeps the threads on separate CPUs. Linux (`/proc`, `sched_setaffinity`).

use crate::HandsError;

/// The threads of this process (`/proc/self/task`), as kernel thread ids; empty when unreadable.
pub fn threads() -> Vec<i32> {
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return Vec::new();
    };
    let mut ids: Vec<i32> = dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok()).collect();
    ids.sort_unstable();
    ids
}

/// The name (`comm`) of one of this process's threads.
fn thread_name(tid: i32) -> Option<String> {
    std::fs::read_to_string(format!("/proc/self/task/{tid}/comm")).ok().map(|s| s.trim().to_string())
}

/// The threads in `after` that are not in `before` and carry the name of the calling thread:
/// the workers a runtime started meanwhile (threads that other libraries started and named, such
/// as GStreamer's streaming threads, are left out).
pub fn new_workers(before: &[i32], after: &[i32]) -> Vec<i32> {
    // SAFETY: gettid has no preconditions.
    let own = thread_name(unsafe { libc::gettid() });
    after.iter().copied().filter(|t| !before.contains(t) && thread_name(*t) == own).collect()
}

/// The CPUs the calling thread may run on, in order.
pub fn allowed_cpus() -> Result<Vec<usize>, HandsError> {
    // SAFETY: cpu_set_t is plain data; sched_getaffinity writes at most its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Err(HandsError::Inference(format!(
                "sched_getaffinity: {}",
                std::io::Error::last_os_error()
            )));
        }
        Ok((0..libc::CPU_SETSIZE as usize).filter(|&c| libc::CPU_ISSET(c, &set)).collect())
    }
}

/// A CPU set holding `cpus`.
fn cpu_set(cpus: impl IntoIterator<Item = usize>) -> libc::cpu_set_t {
    // SAFETY: cpu_set_t is plain data; every cpu comes from `allowed_cpus` (< CPU_SETSIZE).
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        set
    }
}

/// Sets the affinity of thread `tid` (0: the calling thread).
fn set_affinity(tid: i32, set: &libc::cpu_set_t) -> std::io::Result<()> {
    // SAFETY: `set` is a valid cpu_set_t of the size given.
    match unsafe { libc::sched_setaffinity(tid, std::mem::size_of::<libc::cpu_set_t>(), set) } {
        0 => Ok(()),
        _ => Err(std::io::Error::last_os_error()),
    }
}

/// Pins the calling thread to `cpu` (for a helper thread of the graph, such as the second hand's
/// landmark thread of `parallel_hands`). Best effort: a failure leaves the thread where it was.
pub fn run_on(cpu: usize) {
    let _ = set_affinity(0, &cpu_set([cpu]));
}

/// What [`pin`] did, and how to hold the graph thread on its CPU while it runs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pinned {
    /// The CPU of the thread that runs the graph, while it runs it.
    pub main: usize,
    /// Each worker's thread id and CPU.
    pub workers: Vec<(i32, usize)>,
    /// The CPUs the graph thread may use outside the graph (its affinity when [`pin`] ran).
    pub allowed: Vec<usize>,
}

impl std::fmt::Display for Pinned {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut cpus: Vec<usize> = self.workers.iter().map(|w| w.1).collect();
        cpus.sort_unstable();
        cpus.dedup();
        let cpus: Vec<String> = cpus.iter().map(|c| c.to_string()).collect();
        write!(
            f,
            "graph thread on CPU {}, {} worker(s) on CPU {}",
            self.main,
            self.workers.len(),
            cpus.join(",")
        )
    }
}

/// While alive, the calling thread runs on [`Pinned::main`] only; dropped, it gets its whole
/// allowed set back — so that threads it starts between frames (a video pipeline's, say) are not
/// confined to the graph's CPU.
pub struct Hold {
    restore: libc::cpu_set_t,
}

impl Drop for Hold {
    fn drop(&mut self) {
        // Best effort: only a cpuset changed under the process could make this fail.
        let _ = set_affinity(0, &self.restore);
    }
}

impl Pinned {
    /// A CPU other than `main`, for a helper thread (the first of the workers' CPUs).
    pub fn spare(&self) -> usize {
        self.allowed[1]
    }

    /// Holds the calling thread on `main` until the returned guard is dropped. Allocates nothing
    /// (it runs for every frame).
    pub fn hold(&self) -> Hold {
        let restore = cpu_set(self.allowed.iter().copied());
        let _ = set_affinity(0, &cpu_set([self.main]));
        Hold { restore }
    }
}

/// Pins each model's workers (`models`: one list per model, as [`new_workers`] found them)
/// round-robin to the calling thread's allowed CPUs other than the first, which is kept for the
/// graph thread ([`Pinned::hold`]). `None` when there is nothing to separate: no workers, or a
/// single allowed CPU.
pub fn pin(models: &[Vec<i32>]) -> Result<Option<Pinned>, HandsError> {
    let cpus = allowed_cpus()?;
    if cpus.len() < 2 || models.iter().all(|m| m.is_empty()) {
        return Ok(None);
    }
    let (main, rest) = (cpus[0], &cpus[1..]);
    let mut workers = Vec::new();
    for model in models {
        for (k, &tid) in model.iter().enumerate() {
            let cpu = rest[k % rest.len()];
            set_affinity(tid, &cpu_set([cpu])).map_err(|e| {
                HandsError::Inference(format!("pinning worker thread {tid} to CPU {cpu}: {e}"))
            })?;
            workers.push((tid, cpu));
        }
    }
    Ok(Some(Pinned { main, workers, allowed: cpus }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spawned_thread_is_found_and_pinned_apart_from_the_graph_thread() {
        let cpus = allowed_cpus().unwrap();
        let before = threads();
        assert!(!before.is_empty(), "/proc/self/task lists this thread");
        let (tx, rx) = std::sync::mpsc::channel();
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        let h = std::thread::Builder::new()
            .spawn(move || {
                // SAFETY: no preconditions.
                tx.send(unsafe { libc::gettid() }).unwrap();
                done_rx.recv().ok();
                allowed_cpus().unwrap()
            })
            .unwrap();
        let tid = rx.recv().unwrap();
        // An unnamed thread carries its creator's name, as XNNPACK's workers do.
        assert_eq!(new_workers(&before, &threads()), vec![tid]);
        let pinned = pin(&[vec![tid]]).unwrap();
        match &pinned {
            Some(p) => {
                assert!(cpus.len() >= 2);
                assert_eq!(
                    p,
                    &Pinned { main: cpus[0], workers: vec![(tid, cpus[1])], allowed: cpus.clone() }
                );
                assert_eq!(p.spare(), cpus[1]);
                assert_eq!(allowed_cpus().unwrap(), cpus, "pin leaves the calling thread alone");
                {
                    let _hold = p.hold();
                    assert_eq!(allowed_cpus().unwrap(), vec![cpus[0]], "held on the graph CPU");
                }
                assert_eq!(allowed_cpus().unwrap(), cpus, "released: the whole set again");
            }
            None => assert_eq!(cpus.len(), 1, "only a single CPU leaves nothing to pin"),
        }
        done_tx.send(()).unwrap();
        let theirs = h.join().unwrap();
        if pinned.is_some() {
            assert_eq!(theirs, vec![cpus[1]], "the worker runs on the other CPU");
        }
        assert_eq!(pin(&[vec![], vec![]]).unwrap(), None, "no workers, nothing pinned");
    }
}
