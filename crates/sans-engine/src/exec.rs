//! Serial or parallel: the one switch every per-robot pass goes through.
//!
//! A pass is written once, as a closure over one item (a robot, or a block of robots)
//! of some slices zipped together ([`Lanes`]); [`Exec`] runs it on this thread or across
//! rayon's. Both give the same items to the same closure, so a pass's results do not
//! depend on which ran, provided the `combine` of a reduction is associative and
//! commutative (a maximum, a count) or the parts are combined in order
//! ([`Exec::map_collect`]).

use rayon::prelude::*;

/// Slices that can be walked item by item, on one thread or many: `&mut [T]`, `&[T]`,
/// [`chunks`] of them and [`zip`]s of any two.
pub trait Lanes: Sized + Send {
    /// One item: `&mut T`, a chunk, or a pair.
    type Item: Send;
    /// The serial walk.
    type Serial: Iterator<Item = Self::Item>;
    /// The parallel walk.
    type Parallel: IndexedParallelIterator<Item = Self::Item>;
    /// Walks them on this thread.
    fn serial(self) -> Self::Serial;
    /// Walks them across rayon's threads.
    fn parallel(self) -> Self::Parallel;
}

impl<'a, T: Send + 'a> Lanes for &'a mut [T] {
    type Item = &'a mut T;
    type Serial = std::slice::IterMut<'a, T>;
    type Parallel = rayon::slice::IterMut<'a, T>;
    fn serial(self) -> Self::Serial {
        self.iter_mut()
    }
    fn parallel(self) -> Self::Parallel {
        self.par_iter_mut()
    }
}

impl<'a, T: Sync + 'a> Lanes for &'a [T] {
    type Item = &'a T;
    type Serial = std::slice::Iter<'a, T>;
    type Parallel = rayon::slice::Iter<'a, T>;
    fn serial(self) -> Self::Serial {
        self.iter()
    }
    fn parallel(self) -> Self::Parallel {
        self.par_iter()
    }
}

/// A slice in chunks of a fixed size (the last may be shorter); see [`chunks`].
pub struct Chunks<'a, T>(&'a mut [T], usize);

/// `items` in chunks of `size` (the last may be shorter), each chunk one item.
pub fn chunks<T>(items: &mut [T], size: usize) -> Chunks<'_, T> {
    Chunks(items, size.max(1))
}

impl<'a, T: Send + 'a> Lanes for Chunks<'a, T> {
    type Item = &'a mut [T];
    type Serial = std::slice::ChunksMut<'a, T>;
    type Parallel = rayon::slice::ChunksMut<'a, T>;
    fn serial(self) -> Self::Serial {
        self.0.chunks_mut(self.1)
    }
    fn parallel(self) -> Self::Parallel {
        self.0.par_chunks_mut(self.1)
    }
}

/// Two lanes walked together; see [`zip`].
pub struct Zip<A, B>(A, B);

/// `a` and `b` walked together, as far as the shorter goes.
pub fn zip<A: Lanes, B: Lanes>(a: A, b: B) -> Zip<A, B> {
    Zip(a, b)
}

impl<A: Lanes, B: Lanes> Lanes for Zip<A, B> {
    type Item = (A::Item, B::Item);
    type Serial = std::iter::Zip<A::Serial, B::Serial>;
    type Parallel = rayon::iter::Zip<A::Parallel, B::Parallel>;
    fn serial(self) -> Self::Serial {
        self.0.serial().zip(self.1.serial())
    }
    fn parallel(self) -> Self::Parallel {
        self.0.parallel().zip(self.1.parallel())
    }
}

/// `buffer` emptied and filled from `items`, keeping its allocation (a step's buffers
/// grow once and are then reused).
pub fn refill<T>(buffer: &mut Vec<T>, items: impl Iterator<Item = T>) {
    buffer.clear();
    buffer.extend(items);
}

/// Where a pass runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exec {
    /// On the calling thread.
    Serial,
    /// Across rayon's threads (the current pool's).
    Parallel,
}

impl Exec {
    /// Parallel for `n` robots from [`crate::PARALLEL_MIN_ROBOTS`] on, where the current
    /// pool has more than one thread: below that size the threads' start costs more
    /// than they save, and on one thread rayon's splitting and each task's scratch
    /// are cost alone. Serial and parallel passes give the same results.
    #[must_use]
    pub fn for_robots(n: usize) -> Self {
        if n >= crate::PARALLEL_MIN_ROBOTS && rayon::current_num_threads() > 1 { Exec::Parallel } else { Exec::Serial }
    }

    /// `f(index, item)` for every item.
    pub fn for_each<L: Lanes>(self, lanes: L, f: impl Fn(usize, L::Item) + Sync + Send) {
        match self {
            Exec::Serial => lanes.serial().enumerate().for_each(|(i, x)| f(i, x)),
            Exec::Parallel => lanes.parallel().enumerate().for_each(|(i, x)| f(i, x)),
        }
    }

    /// `f(scratch, index, item)` for every item, folded by `combine` from `identity()`.
    /// A serial walk uses `scratch` (kept by the caller, so it allocates once); a
    /// parallel one gives each of rayon's tasks its own `init()`. `combine` must be
    /// associative and commutative for the result not to depend on the threads.
    pub fn map_reduce<L: Lanes, S, R: Send>(
        self,
        lanes: L,
        scratch: &mut S,
        init: impl Fn() -> S + Sync + Send,
        f: impl Fn(&mut S, usize, L::Item) -> R + Sync + Send,
        identity: impl Fn() -> R + Sync + Send,
        combine: impl Fn(R, R) -> R + Sync + Send,
    ) -> R {
        match self {
            Exec::Serial => lanes.serial().enumerate().fold(identity(), |acc, (i, x)| combine(acc, f(scratch, i, x))),
            Exec::Parallel => {
                lanes.parallel().enumerate().map_init(init, |s, (i, x)| f(s, i, x)).reduce(identity, combine)
            }
        }
    }

    /// `f(index, item)` for every item, in item order, into `out` (cleared first).
    pub fn map_collect<L: Lanes, R: Send>(
        self,
        lanes: L,
        f: impl Fn(usize, L::Item) -> R + Sync + Send,
        out: &mut Vec<R>,
    ) {
        match self {
            Exec::Serial => {
                out.clear();
                out.extend(lanes.serial().enumerate().map(|(i, x)| f(i, x)));
            }
            Exec::Parallel => lanes.parallel().enumerate().map(|(i, x)| f(i, x)).collect_into_vec(out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serial_and_parallel_passes_agree() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let n = 10_007;
        let input: Vec<f64> = (0..n).map(|i| f64::from(i as u32).sin()).collect();
        let run = |exec: Exec| {
            let mut a = vec![0.0; n];
            let mut b = vec![0_u32; n];
            exec.for_each(zip(&mut a[..], zip(&mut b[..], &input[..])), |i, (a, (b, x))| {
                *a = 2.0 * x;
                *b = i as u32;
            });
            let most = exec.map_reduce(&a[..], &mut (), || (), |(), _, a: &f64| *a, || f64::NEG_INFINITY, f64::max);
            let blocks = exec.map_reduce(
                chunks(&mut b[..], 64),
                &mut Vec::new(),
                Vec::new,
                |seen: &mut Vec<usize>, k, chunk: &mut [u32]| {
                    seen.push(k);
                    assert_eq!(chunk[0] as usize, 64 * k, "chunk k starts at robot 64 k");
                    chunk.len()
                },
                || 0,
                |x, y| x + y,
            );
            let mut sums = Vec::new();
            exec.map_collect(chunks(&mut a[..], 1000), |_, c: &mut [f64]| c.iter().sum::<f64>(), &mut sums);
            (a, b, most, blocks, sums)
        };
        let serial = run(Exec::Serial);
        let parallel = pool.install(|| run(Exec::Parallel));
        assert_eq!(serial.3, n);
        assert_eq!(serial.4.len(), 11);
        assert!(serial == parallel, "the same numbers, bit for bit");
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        assert_eq!(two.install(|| (Exec::for_robots(511), Exec::for_robots(512))), (Exec::Serial, Exec::Parallel));
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        assert_eq!(one.install(|| Exec::for_robots(1 << 20)), Exec::Serial, "one thread: serial");
    }
}
