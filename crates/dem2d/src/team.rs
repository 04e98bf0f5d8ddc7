//! A team of worker threads kept awake for the length of one `World::run`.
//!
//! A time step has four parallel stages (body sweep, particle contacts, cross-block forces, wall contacts) of
//! 0.05-1 ms each. Between them rayon's idle workers fall asleep and must be woken by a futex call, which is
//! slow in a virtual machine: at N = 40 000 on 2 threads about a tenth of the run went to sleeping, waking and
//! waiting. The team's helpers spin between stages instead, and while they wait they run any other pending
//! rayon work (such as the parallel neighbour-list rebuild), so nothing else loses its threads.
//!
//! A stage is a list of tasks claimed from a shared counter; their results come back in task order, whichever
//! thread ran them, so results do not depend on the thread count.

use std::cell::UnsafeCell;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

type Task<'a> = &'a (dyn Fn(usize) + Sync);

/// Spin iterations between two `std::thread::yield_now` calls of a waiting thread (lets the OS run
/// something else when the machine is oversubscribed).
const SPINS_PER_OS_YIELD: u32 = 64;

pub(crate) struct Team {
    helpers: usize,
    /// Number of stages published so far; a helper runs stage `epoch` once it sees it.
    epoch: AtomicUsize,
    /// Next task of the current stage.
    next: AtomicUsize,
    ntasks: AtomicUsize,
    /// Helper completions over all stages: stage e is done when it reaches e x helpers.
    done: AtomicUsize,
    quit: AtomicBool,
    panic: Mutex<Option<Box<dyn std::any::Any + Send>>>,
    /// The current stage's task; written only while no helper is inside a stage.
    task: UnsafeCell<Option<Task<'static>>>,
}

// SAFETY: `task` is written by the leader only between stages (after every helper reported the previous one
// done) and read by helpers only after seeing the new epoch (release / acquire on `epoch`).
unsafe impl Sync for Team {}

impl Team {
    fn new(helpers: usize) -> Self {
        Self {
            helpers,
            epoch: AtomicUsize::new(0),
            next: AtomicUsize::new(0),
            ntasks: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
            quit: AtomicBool::new(false),
            panic: Mutex::new(None),
            task: UnsafeCell::new(None),
        }
    }

    /// A team of the calling thread alone: every stage runs inline.
    pub(crate) fn solo() -> Self {
        Self::new(0)
    }

    /// Run `body` on one thread of the current rayon pool with every other thread of the pool as a helper.
    pub(crate) fn run<R: Send>(body: impl FnOnce(&Team) -> R + Send) -> R {
        let threads = rayon::current_num_threads();
        if threads <= 1 {
            return body(&Team::solo());
        }
        let team = Team::new(threads - 1);
        let body = Mutex::new(Some(body));
        let result = Mutex::new(None);
        let leader_taken = AtomicBool::new(false);
        // broadcast: every pool thread joins, so the leader never waits for a helper that cannot start
        rayon::broadcast(|_| {
            if leader_taken.swap(true, Ordering::AcqRel) {
                team.help();
            } else {
                let body = body.lock().unwrap().take().expect("team body runs once");
                let stop = StopOnDrop(&team);
                let r = body(&team);
                drop(stop);
                *result.lock().unwrap() = Some(r);
            }
        });
        result.into_inner().unwrap().expect("team body ran")
    }

    /// Run `f(0..n)` on the team and return the results in task order.
    pub(crate) fn map<T: Send>(&self, n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
        let mut out: Vec<Option<T>> = (0..n).map(|_| None).collect();
        let slots = SyncPtr(out.as_mut_ptr());
        // SAFETY: every task index is claimed by exactly one thread, and `out` outlives the stage
        let task = move |i: usize| unsafe { *slots.at(i) = Some(f(i)) };
        if self.helpers == 0 || n <= 1 {
            (0..n).for_each(task);
        } else {
            self.stage(n, &task);
        }
        out.into_iter()
            .map(|o| o.expect("every task ran"))
            .collect()
    }

    fn stage(&self, n: usize, task: Task<'_>) {
        // SAFETY: the stage ends (all helpers done) before `task` goes out of scope, see `done` below
        unsafe { *self.task.get() = Some(std::mem::transmute::<Task<'_>, Task<'static>>(task)) };
        self.next.store(0, Ordering::Relaxed);
        self.ntasks.store(n, Ordering::Relaxed);
        let e = self.epoch.fetch_add(1, Ordering::Release) + 1;
        let mine = catch_unwind(AssertUnwindSafe(|| self.claim_tasks(task)));
        let target = e * self.helpers;
        let mut spins = 0;
        while self.done.load(Ordering::Acquire) < target {
            spin(&mut spins);
        }
        unsafe { *self.task.get() = None };
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if let Some(p) = self.panic.lock().unwrap().take() {
            resume_unwind(p);
        }
    }

    fn claim_tasks(&self, task: Task<'_>) {
        let n = self.ntasks.load(Ordering::Relaxed);
        loop {
            let i = self.next.fetch_add(1, Ordering::Relaxed);
            if i >= n {
                return;
            }
            task(i);
        }
    }

    /// A helper's loop: run each new stage's tasks, otherwise help rayon or spin, until the leader stops.
    fn help(&self) {
        let mut seen = 0;
        let mut spins = 0;
        loop {
            let e = self.epoch.load(Ordering::Acquire);
            if e != seen {
                seen = e;
                // SAFETY: published before `epoch` (release), and kept until every helper reports done
                let task = unsafe { (*self.task.get()).expect("stage task") };
                if let Err(p) = catch_unwind(AssertUnwindSafe(|| self.claim_tasks(task))) {
                    *self.panic.lock().unwrap() = Some(p);
                }
                self.done.fetch_add(1, Ordering::Release);
                spins = 0;
            } else if self.quit.load(Ordering::Acquire) {
                return;
            } else if let Some(rayon::Yield::Executed) = rayon::yield_now() {
                spins = 0;
            } else {
                spin(&mut spins);
            }
        }
    }
}

fn spin(spins: &mut u32) {
    *spins += 1;
    if *spins % SPINS_PER_OS_YIELD == 0 {
        std::thread::yield_now();
    } else {
        std::hint::spin_loop();
    }
}

/// Stops the helpers when the leader's body ends, also by a panic (they would otherwise spin forever).
struct StopOnDrop<'a>(&'a Team);

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        self.0.quit.store(true, Ordering::Release);
    }
}

/// A raw pointer that the tasks of one stage share; each task touches only its own indices.
#[derive(Clone, Copy)]
pub(crate) struct SyncPtr<T>(pub(crate) *mut T);
unsafe impl<T> Sync for SyncPtr<T> {}
unsafe impl<T> Send for SyncPtr<T> {}
impl<T> SyncPtr<T> {
    #[inline(always)]
    #[allow(clippy::mut_from_ref)] // a shared pointer handing out disjoint `&mut` is the point; callers own index `i`
    pub(crate) unsafe fn at(&self, i: usize) -> &mut T {
        &mut *self.0.add(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool(n: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    }

    #[test]
    fn stages_return_results_in_task_order_on_any_team() {
        for threads in [1, 2, 3] {
            let sums = pool(threads).install(|| {
                Team::run(|team| {
                    (0..200)
                        .map(|s| team.map(37, |i| i * s).into_iter().sum::<usize>())
                        .collect::<Vec<_>>()
                })
            });
            assert_eq!(sums, (0..200).map(|s| s * 36 * 37 / 2).collect::<Vec<_>>());
        }
    }

    #[test]
    fn rayon_work_inside_a_team_body_completes() {
        use rayon::prelude::*;
        let total = pool(2).install(|| Team::run(|_| (0..10_000u64).into_par_iter().sum::<u64>()));
        assert_eq!(total, 10_000 * 9_999 / 2);
    }

    #[test]
    fn a_panicking_task_reaches_the_caller() {
        let r = std::panic::catch_unwind(|| {
            pool(2).install(|| {
                Team::run(|team| team.map(8, |i| if i == 5 { panic!("task 5") } else { i }))
            })
        });
        assert!(r.is_err());
    }
}
