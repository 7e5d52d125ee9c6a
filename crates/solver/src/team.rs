//! A team of worker threads that spin between the step loop's parallel
//! loops instead of sleeping.
//!
//! Why not rayon alone: on the 2-core VM this project is measured on,
//! handing work to a rayon worker costs tens of microseconds (the worker has
//! gone to sleep and must be woken by the kernel), and the step loop's
//! parallel loops are that short: a 2-way rayon split of 86 µs of arithmetic
//! took 98 µs, a spinning helper thread 43 µs (measured with a stand-alone
//! micro-benchmark, 2,000 repetitions). A helper spins for `SPIN` after its
//! last job, then parks; so an idle simulation costs no CPU.
//!
//! Work is cut into parts by the caller (fixed sizes, never by the team's
//! size), and every part is computed the same way whichever thread takes
//! it, so results do not depend on the thread count.

use std::cell::Cell;
use std::marker::PhantomData;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

/// How long a helper spins without work before it parks.
const SPIN: Duration = Duration::from_millis(2);

/// Busy-wait iterations before a waiting thread also yields its core each
/// time round: with more runnable threads than cores (two simulations at
/// once, say), a pure spin would hold the core the awaited thread needs.
const SPINS_BEFORE_YIELD: u32 = 2000;

#[inline]
fn spin_or_yield(spins: &mut u32) {
    *spins = spins.saturating_add(1);
    if *spins > SPINS_BEFORE_YIELD {
        thread::yield_now();
    } else {
        std::hint::spin_loop();
    }
}

struct Job {
    /// The caller's closure, its lifetime erased: the caller does not return
    /// before every helper has acknowledged the job.
    f: *const (dyn Fn(usize) + Sync),
    parts: usize,
    next: AtomicUsize,
    panicked: AtomicBool,
}

impl Job {
    /// Take parts until none is left; a panic is recorded, not propagated,
    /// so that the caller always learns when the job is over.
    fn run_parts(&self) {
        // SAFETY: the closure outlives the job (see `Team::for_parts`).
        let f = unsafe { &*self.f };
        loop {
            let p = self.next.fetch_add(1, Ordering::Relaxed);
            if p >= self.parts {
                return;
            }
            if catch_unwind(AssertUnwindSafe(|| f(p))).is_err() {
                self.panicked.store(true, Ordering::Release);
            }
        }
    }
}

struct Shared {
    epoch: AtomicUsize,
    job: AtomicUsize,
    acks: AtomicUsize,
    shutdown: AtomicBool,
    sleeping: Vec<AtomicBool>,
}

/// A team of `threads` threads: the caller and `threads - 1` helpers.
pub struct Team {
    shared: Arc<Shared>,
    helpers: Vec<JoinHandle<()>>,
    /// Not Sync: a closure run by the team cannot start another team job.
    _not_sync: PhantomData<Cell<()>>,
}

impl Team {
    pub fn new(threads: usize) -> Team {
        let n_helpers = threads.max(1) - 1;
        let shared = Arc::new(Shared {
            epoch: AtomicUsize::new(0),
            job: AtomicUsize::new(0),
            acks: AtomicUsize::new(0),
            shutdown: AtomicBool::new(false),
            sleeping: (0..n_helpers).map(|_| AtomicBool::new(false)).collect(),
        });
        let helpers = (0..n_helpers)
            .map(|me| {
                let shared = shared.clone();
                thread::Builder::new()
                    .name(format!("isph-team-{}", me + 1))
                    .spawn(move || helper(&shared, me))
                    .expect("a team thread")
            })
            .collect();
        Team {
            shared,
            helpers,
            _not_sync: PhantomData,
        }
    }

    pub fn threads(&self) -> usize {
        self.helpers.len() + 1
    }

    /// Run f(part) for every part in 0..parts, spread over the team, and
    /// return when all are done. A panic in any part is raised here.
    pub fn for_parts(&self, parts: usize, f: &(dyn Fn(usize) + Sync)) {
        if self.helpers.is_empty() || parts <= 1 {
            (0..parts).for_each(f);
            return;
        }
        // SAFETY of the lifetime erasure: this function does not return (or
        // unwind) before every helper has acknowledged the job, after which
        // no helper touches `job` or `f` again.
        let f: *const (dyn Fn(usize) + Sync + '_) = f;
        #[allow(clippy::missing_transmute_annotations)]
        let f: *const (dyn Fn(usize) + Sync) = unsafe { std::mem::transmute(f) };
        let job = Job {
            f,
            parts,
            next: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
        };
        let sh = &*self.shared;
        sh.acks.store(0, Ordering::Relaxed);
        sh.job.store(&job as *const Job as usize, Ordering::Release);
        sh.epoch.fetch_add(1, Ordering::SeqCst);
        for (i, s) in sh.sleeping.iter().enumerate() {
            if s.load(Ordering::SeqCst) {
                self.helpers[i].thread().unpark();
            }
        }
        job.run_parts();
        let mut spins = 0u32;
        while sh.acks.load(Ordering::Acquire) < self.helpers.len() {
            spin_or_yield(&mut spins);
        }
        if job.panicked.load(Ordering::Acquire) {
            resume_unwind(Box::new("a part of a team job panicked"));
        }
    }

    /// f(start, chunk) for consecutive chunks of `chunk` elements.
    pub fn chunks_mut<T: Send>(
        &self,
        data: &mut [T],
        chunk: usize,
        f: impl Fn(usize, &mut [T]) + Sync,
    ) {
        let n = data.len();
        let chunk = chunk.max(1);
        let base = SendPtr(data.as_mut_ptr());
        self.for_parts(n.div_ceil(chunk), &|p| {
            let start = p * chunk;
            let len = chunk.min(n - start);
            // SAFETY: parts cover disjoint ranges of `data`, which is
            // borrowed mutably for the whole call.
            let part = unsafe { std::slice::from_raw_parts_mut(base.get().add(start), len) };
            f(start, part);
        });
    }

    /// f(start, [chunks of each slice]) for consecutive chunks of `chunk`
    /// elements of K equal-length slices; part p's return value goes to
    /// results[p] (one per part), so that reductions can be summed in part
    /// order, whatever thread ran the part.
    pub fn chunks_mut_many<T: Send, R: Send, const K: usize>(
        &self,
        data: [&mut [T]; K],
        chunk: usize,
        results: &mut [R],
        f: impl Fn(usize, [&mut [T]; K]) -> R + Sync,
    ) {
        let n = data.first().map_or(0, |d| d.len());
        assert!(data.iter().all(|d| d.len() == n), "slices of one length");
        let chunk = chunk.max(1);
        let parts = n.div_ceil(chunk);
        assert_eq!(results.len(), parts, "one result per part");
        let bases = data.map(|d| SendPtr(d.as_mut_ptr()));
        let out = SendPtr(results.as_mut_ptr());
        self.for_parts(parts, &|p| {
            let start = p * chunk;
            let len = chunk.min(n - start);
            // SAFETY: parts cover disjoint ranges of every slice, each
            // borrowed mutably for the whole call; result p is part p's.
            let chunks = std::array::from_fn(|k| unsafe {
                std::slice::from_raw_parts_mut(bases[k].get().add(start), len)
            });
            let r = f(start, chunks);
            unsafe { *out.get().add(p) = r };
        });
    }

    /// f(p, &mut a[bounds[p]..bounds[p + 1]], &mut b[same range]) for every
    /// part p (bounds non-decreasing, within both slices): variable-length
    /// ranges, such as the entries of consecutive rows of a CSR matrix.
    pub fn ranges_mut2<A: Send, B: Send>(
        &self,
        a: &mut [A],
        b: &mut [B],
        bounds: &[usize],
        f: impl Fn(usize, &mut [A], &mut [B]) + Sync,
    ) {
        assert!(bounds.windows(2).all(|w| w[0] <= w[1]), "bounds in order");
        assert!(bounds.last().is_none_or(|&e| e <= a.len() && e <= b.len()));
        let (pa, pb) = (SendPtr(a.as_mut_ptr()), SendPtr(b.as_mut_ptr()));
        self.for_parts(bounds.len().saturating_sub(1), &|p| {
            let (s, e) = (bounds[p], bounds[p + 1]);
            // SAFETY: the ranges are disjoint (bounds in order) and inside
            // both slices, which are borrowed mutably for the whole call.
            let (ra, rb) = unsafe {
                (
                    std::slice::from_raw_parts_mut(pa.get().add(s), e - s),
                    std::slice::from_raw_parts_mut(pb.get().add(s), e - s),
                )
            };
            f(p, ra, rb);
        });
    }

    /// f(i, &mut data[i]) for every i, in chunks of `chunk`.
    pub fn for_each_mut<T: Send>(
        &self,
        data: &mut [T],
        chunk: usize,
        f: impl Fn(usize, &mut T) + Sync,
    ) {
        self.chunks_mut(data, chunk, |start, part| {
            for (k, v) in part.iter_mut().enumerate() {
                f(start + k, v);
            }
        });
    }

    /// f(i, &mut a[i], &mut b[i]) for every i, in chunks of `chunk`.
    pub fn for_each_mut2<A: Send, B: Send>(
        &self,
        a: &mut [A],
        b: &mut [B],
        chunk: usize,
        f: impl Fn(usize, &mut A, &mut B) + Sync,
    ) {
        assert_eq!(a.len(), b.len());
        let pb = SendPtr(b.as_mut_ptr());
        self.chunks_mut(a, chunk, |start, part| {
            // SAFETY: the same disjoint range of b as of a.
            let bp = unsafe { std::slice::from_raw_parts_mut(pb.get().add(start), part.len()) };
            for (k, (x, y)) in part.iter_mut().zip(bp).enumerate() {
                f(start + k, x, y);
            }
        });
    }
}

/// Run `f` on every item with `workers` plain threads taking items in
/// order, each item inside a rayon pool of `threads_each` threads (so that
/// a run's `Team` has that many); results in item order. Not a rayon pool
/// of workers: a rayon worker blocked in another pool's `install` runs other
/// jobs of its own pool meanwhile, so more items than `workers` would run
/// at once, each with spinning helpers (measured: per-case wall times of a
/// study 3-30x inflated).
pub fn fan_out<T: Sync, R: Send>(
    items: &[T],
    workers: usize,
    threads_each: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<R>>> =
        items.iter().map(|_| std::sync::Mutex::new(None)).collect();
    thread::scope(|scope| {
        for _ in 0..workers.max(1).min(items.len()) {
            scope.spawn(|| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads_each.max(1))
                    .build()
                    .expect("a thread pool");
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(k) else { break };
                    let r = pool.install(|| f(item));
                    *slots[k].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
                }
            });
        }
    });
    slots
        .into_iter()
        .map(|m| {
            m.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .expect("every item ran")
        })
        .collect()
}

struct SendPtr<T>(*mut T);
// SAFETY: only used to hand disjoint ranges of one slice to team threads.
unsafe impl<T: Send> Sync for SendPtr<T> {}
impl<T> SendPtr<T> {
    fn get(&self) -> *mut T {
        self.0
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        for h in &self.helpers {
            h.thread().unpark();
        }
        for h in self.helpers.drain(..) {
            let _ = h.join();
        }
    }
}

fn helper(sh: &Shared, me: usize) {
    let mut seen = 0;
    loop {
        let mut idle_since = Instant::now();
        let (mut spins, mut rounds) = (0u32, 0u32);
        let epoch = loop {
            let e = sh.epoch.load(Ordering::Acquire);
            if e != seen {
                break e;
            }
            if sh.shutdown.load(Ordering::Acquire) {
                return;
            }
            rounds = rounds.wrapping_add(1);
            if rounds.is_multiple_of(1024) && idle_since.elapsed() > SPIN {
                // Dekker with the caller: it bumps the epoch, then reads
                // `sleeping`; we set `sleeping`, then re-read the epoch.
                sh.sleeping[me].store(true, Ordering::SeqCst);
                if sh.epoch.load(Ordering::SeqCst) == seen && !sh.shutdown.load(Ordering::SeqCst) {
                    thread::park();
                }
                sh.sleeping[me].store(false, Ordering::SeqCst);
                idle_since = Instant::now();
                spins = 0;
            }
            spin_or_yield(&mut spins);
        };
        seen = epoch;
        // SAFETY: the caller keeps the job alive until our acknowledgement.
        let job = unsafe { &*(sh.job.load(Ordering::Acquire) as *const Job) };
        job.run_parts();
        sh.acks.fetch_add(1, Ordering::AcqRel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_part_runs_exactly_once_whatever_the_team_size() {
        for threads in [1, 2, 3] {
            let team = Team::new(threads);
            for n in [0, 1, 7, 1000, 4099] {
                let mut v = vec![0u32; n];
                team.for_each_mut(&mut v, 64, |i, x| *x += i as u32 + 1);
                assert!(v.iter().enumerate().all(|(i, &x)| x == i as u32 + 1));
                let (mut a, mut b) = (vec![0usize; n], vec![0usize; n]);
                team.for_each_mut2(&mut a, &mut b, 10, |i, x, y| {
                    *x = i;
                    *y = 2 * i
                });
                assert!((0..n).all(|i| a[i] == i && b[i] == 2 * i));
            }
            let count = AtomicUsize::new(0);
            for _ in 0..2000 {
                team.for_parts(5, &|_| {
                    count.fetch_add(1, Ordering::Relaxed);
                });
            }
            assert_eq!(count.load(Ordering::Relaxed), 10_000);
        }
    }

    #[test]
    fn fan_out_runs_every_item_once_in_order_with_the_asked_threads() {
        let items: Vec<usize> = (0..17).collect();
        for (workers, each) in [(1, 1), (2, 1), (3, 2)] {
            let running = AtomicUsize::new(0);
            let peak = AtomicUsize::new(0);
            let out = fan_out(&items, workers, each, |&i| {
                let now = running.fetch_add(1, Ordering::SeqCst) + 1;
                peak.fetch_max(now, Ordering::SeqCst);
                thread::sleep(Duration::from_millis(2));
                running.fetch_sub(1, Ordering::SeqCst);
                (i * 10, rayon::current_num_threads())
            });
            assert_eq!(out.len(), items.len());
            assert!(out
                .iter()
                .enumerate()
                .all(|(i, r)| r.0 == i * 10 && r.1 == each));
            assert!(peak.load(Ordering::SeqCst) <= workers);
        }
    }

    #[test]
    fn a_parked_helper_wakes_for_the_next_job() {
        let team = Team::new(2);
        let count = AtomicUsize::new(0);
        team.for_parts(4, &|_| {
            count.fetch_add(1, Ordering::Relaxed);
        });
        thread::sleep(SPIN * 5);
        team.for_parts(4, &|_| {
            count.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(count.load(Ordering::Relaxed), 8);
    }

    #[test]
    fn a_panic_in_a_part_reaches_the_caller_and_the_team_survives() {
        let team = Team::new(2);
        let r = catch_unwind(AssertUnwindSafe(|| {
            team.for_parts(8, &|p| assert!(p != 5, "part 5 fails"));
        }));
        assert!(r.is_err());
        let mut v = vec![0; 100];
        team.for_each_mut(&mut v, 7, |i, x| *x = i);
        assert_eq!(v[99], 99);
    }
}
