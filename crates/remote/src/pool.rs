//! The buffers remote episodes are decoded into, used again once the learner drops them.
//!
//! A local episode lies in shared memory that stays mapped, but a remote one must be
//! written into memory of the learner's own, and fresh memory costs a page fault a page:
//! a 50x10 record is 540 pages, and the learner holds a window of records at once, so the
//! allocator hands out new pages for each. A pool that takes each buffer back when its
//! episode is dropped writes the next episode into pages already mapped.

use std::ops::Deref;
use std::sync::{Arc, Mutex};

/// Buffers to decode records into; clones share them.
#[derive(Clone, Default)]
pub struct RecordPool {
    free: Arc<Mutex<Vec<Vec<u64>>>>,
    /// Buffers kept at most (the records a learner holds at once).
    keep: usize,
}

impl RecordPool {
    /// A pool that keeps up to `keep` free buffers.
    pub fn new(keep: usize) -> Self {
        RecordPool {
            free: Arc::default(),
            keep,
        }
    }

    /// A buffer of `len` words whose contents are unspecified: one given back, the
    /// smallest that holds `len` words if any does (of those, the last given back, whose
    /// memory is the likeliest still in cache), else a new one.
    pub fn take(&self, len: usize) -> PooledWords {
        let reused = {
            let mut free = self.free.lock().unwrap_or_else(|p| p.into_inner());
            let fits = free
                .iter()
                .enumerate()
                .rev()
                .filter(|(_, b)| b.capacity() >= len)
                .min_by_key(|(_, b)| b.capacity())
                .map(|(i, _)| i);
            fits.map(|i| free.remove(i))
        };
        let mut words = reused.unwrap_or_default();
        words.resize(len, 0);
        PooledWords {
            words,
            pool: self.clone(),
        }
    }

    /// Free buffers held now.
    pub fn free(&self) -> usize {
        self.free.lock().unwrap_or_else(|p| p.into_inner()).len()
    }
}

/// A record's words, given back to their pool when dropped.
pub struct PooledWords {
    words: Vec<u64>,
    pool: RecordPool,
}

impl PooledWords {
    pub fn as_mut_slice(&mut self) -> &mut [u64] {
        &mut self.words
    }
}

impl Deref for PooledWords {
    type Target = [u64];

    fn deref(&self) -> &[u64] {
        &self.words
    }
}

impl std::fmt::Debug for PooledWords {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PooledWords({} words)", self.words.len())
    }
}

impl Drop for PooledWords {
    fn drop(&mut self) {
        let mut free = self.pool.free.lock().unwrap_or_else(|p| p.into_inner());
        if free.len() < self.pool.keep {
            free.push(std::mem::take(&mut self.words));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropped_buffer_is_used_again_and_the_pool_keeps_at_most_its_bound() {
        let pool = RecordPool::new(2);
        let a = pool.take(1000);
        let at = a.as_ptr();
        drop(a);
        assert_eq!(pool.free(), 1);
        // The smallest buffer that fits is taken; a larger request gets a new one.
        let b = pool.take(600);
        assert_eq!((b.as_ptr(), b.len()), (at, 600));
        let c = pool.take(5000);
        assert_eq!(c.len(), 5000);
        let d = pool.take(10);
        drop((b, c, d));
        assert_eq!(pool.free(), 2);
        // Of two that fit alike, the last given back.
        let pool = RecordPool::new(2);
        let (e, f) = (pool.take(600), pool.take(600));
        let last = f.as_ptr();
        drop((e, f));
        assert_eq!(pool.take(600).as_ptr(), last);
    }
}
