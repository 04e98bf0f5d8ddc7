//! A team of worker threads kept awake for the length of one `World::run`.
//!
//! A time step has four parallel stages (body sweep, particle contacts, cross-block forces, wall contacts) of
//! 0.05-1 ms each. Between them rayon's idle workers fall asleep and must be woken by a futex call, which is
//! slow in a virtual machine: at N = 40 000 on 2 threads about a tenth of the run went to sleeping, waking and
//! waiting. The team's helpers spin between stages instead, and while they wait they run any other pending
//! rayon work (such as the parallel neighbour-list rebuild), so nothing else loses its threads.
//!
//! A stage is a list of tasks, cut into one contiguous share per thread. Tasks follow the storage order of the
//! bodies in every stage, so a thread works on the same bodies in the integration sweep and in the contact passes
//! and their data stays in its core's cache (claimed from one shared counter, most element data would move
//! between the cores every stage). Even threads walk their share forwards, odd ones backwards; a thread done with
//! its share takes tasks from the fullest one at the end its owner reaches last. Results come back in task order,
//! whichever thread ran them, so they do not depend on the thread count.

use std::cell::UnsafeCell;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;

type Task<'a> = &'a (dyn Fn(usize) + Sync);

/// Spin iterations between two `std::thread::yield_now` calls of a waiting thread (lets the OS run
/// something else when the machine is oversubscribed).
const SPINS_PER_OS_YIELD: u32 = 64;

pub(crate) struct Team {
    helpers: usize,
    /// Number of stages published so far; a helper runs stage `epoch` once it sees it.
    epoch: AtomicUsize,
    /// The current stage's tasks not yet claimed, one share per thread (the leader's first).
    shares: Box<[Share]>,
    /// Helpers that joined so far: a helper's share is its joining order.
    joined: AtomicUsize,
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
            shares: (0..=helpers).map(|_| Share::default()).collect(),
            joined: AtomicUsize::new(0),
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
        debug_assert!(
            n as u64 <= u32::MAX as u64,
            "a stage has fewer than 2^32 tasks"
        );
        let threads = self.shares.len();
        for (t, share) in self.shares.iter().enumerate() {
            share.set(t * n / threads, (t + 1) * n / threads);
        }
        let e = self.epoch.fetch_add(1, Ordering::Release) + 1;
        let mine = catch_unwind(AssertUnwindSafe(|| self.claim_tasks(0, task)));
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

    /// Run thread `me`'s share of the stage (forwards for even `me`, backwards for odd), then tasks of the fullest
    /// share from the end its owner reaches last, until none is left.
    fn claim_tasks(&self, me: usize, task: Task<'_>) {
        while let Some(i) = self.shares[me].take(me % 2 == 1) {
            task(i);
        }
        loop {
            let (owner, fullest) = self
                .shares
                .iter()
                .enumerate()
                .max_by_key(|(_, s)| s.left())
                .expect("a share per thread");
            if fullest.left() == 0 {
                return;
            }
            if let Some(i) = fullest.take(owner % 2 == 0) {
                task(i);
            }
        }
    }

    /// A helper's loop: run each new stage's tasks, otherwise help rayon or spin, until the leader stops.
    fn help(&self) {
        let me = self.joined.fetch_add(1, Ordering::Relaxed) + 1;
        let mut seen = 0;
        let mut spins = 0;
        loop {
            let e = self.epoch.load(Ordering::Acquire);
            if e != seen {
                seen = e;
                // SAFETY: published before `epoch` (release), and kept until every helper reports done
                let task = unsafe { (*self.task.get()).expect("stage task") };
                if let Err(p) = catch_unwind(AssertUnwindSafe(|| self.claim_tasks(me, task))) {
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

/// The unclaimed tasks `front..back` of one thread's share, packed in one word so that its owner and a thief
/// (from opposite ends) claim with one compare-and-swap; a cache line of its own.
#[derive(Default)]
#[repr(align(128))]
struct Share(AtomicU64);

impl Share {
    fn set(&self, front: usize, back: usize) {
        self.0
            .store(front as u64 | (back as u64) << 32, Ordering::Relaxed);
    }

    fn left(&self) -> u64 {
        let v = self.0.load(Ordering::Relaxed);
        (v >> 32).saturating_sub(v & 0xffff_ffff)
    }

    /// Claim the front task (or the back one); None once the share is empty.
    fn take(&self, back: bool) -> Option<usize> {
        let mut cur = self.0.load(Ordering::Relaxed);
        loop {
            let (f, b) = (cur & 0xffff_ffff, cur >> 32);
            if f >= b {
                return None;
            }
            let (next, i) = if back {
                (f | (b - 1) << 32, b - 1)
            } else {
                ((f + 1) | b << 32, f)
            };
            match self
                .0
                .compare_exchange_weak(cur, next, Ordering::Relaxed, Ordering::Relaxed)
            {
                Ok(_) => return Some(i as usize),
                Err(now) => cur = now,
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
    fn every_task_runs_once_when_shares_are_stolen() {
        for threads in [2, 3, 4] {
            let runs: Vec<AtomicUsize> = (0..61).map(|_| AtomicUsize::new(0)).collect();
            let out = pool(threads).install(|| {
                Team::run(|team| {
                    team.map(runs.len(), |i| {
                        // the first share is slow, so the other threads finish theirs and steal from it
                        if i < 61 / threads {
                            std::thread::sleep(std::time::Duration::from_micros(200));
                        }
                        runs[i].fetch_add(1, Ordering::Relaxed);
                        i
                    })
                })
            });
            assert_eq!(out, (0..61).collect::<Vec<_>>());
            assert!(runs.iter().all(|r| r.load(Ordering::Relaxed) == 1));
        }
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
