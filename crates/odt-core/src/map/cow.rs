//! A vector whose copies share their items chunk by chunk until one of them writes to a chunk:
//! a snapshot of the map costs the chunks written since, not the whole map. The chunks a copy no
//! longer shares can be given back, to take the next writes' copies without allocating.

use std::sync::Arc;

/// Items in chunks of `CHUNK`; a clone shares every chunk, and a write to a shared chunk first
/// copies that chunk.
#[derive(Debug)]
pub(crate) struct CowVec<T, const CHUNK: usize> {
    chunks: Vec<Arc<[T; CHUNK]>>,
    len: usize,
    /// Chunks no copy holds any more, to copy shared ones into.
    spare: Vec<Arc<[T; CHUNK]>>,
}

/// A clone shares the chunks and has no spare ones.
impl<T, const CHUNK: usize> Clone for CowVec<T, CHUNK> {
    fn clone(&self) -> Self {
        Self {
            chunks: self.chunks.clone(),
            len: self.len,
            spare: Vec::new(),
        }
    }
}

impl<T: Copy, const CHUNK: usize> CowVec<T, CHUNK> {
    pub fn new() -> Self {
        Self {
            chunks: Vec::new(),
            len: 0,
            spare: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// Appends `item`; a new chunk is filled with copies of it, unused until pushed.
    pub fn push(&mut self, item: T) {
        if self.len == self.chunks.len() * CHUNK {
            self.chunks.push(Arc::new([item; CHUNK]));
        } else {
            let next = self.len;
            self.chunk_mut(next / CHUNK)[next % CHUNK] = item;
        }
        self.len += 1;
    }

    /// Keeps the chunks of `old` (a copy that is no longer read) that nothing else holds, for the
    /// next writes' copies; the others it only releases.
    pub fn reclaim(&mut self, old: Self) {
        for chunks in [old.chunks, old.spare] {
            for mut chunk in chunks {
                if Arc::get_mut(&mut chunk).is_some() {
                    self.spare.push(chunk);
                }
            }
        }
    }

    /// Chunk `c` to write to: copied first, into a spare chunk where there is one, if shared.
    #[inline]
    fn chunk_mut(&mut self, c: usize) -> &mut [T; CHUNK] {
        if Arc::strong_count(&self.chunks[c]) > 1 {
            self.unshare(c);
        }
        // Not shared (any more): no copy.
        Arc::make_mut(&mut self.chunks[c])
    }

    #[inline(never)]
    fn unshare(&mut self, c: usize) {
        let items = *self.chunks[c];
        let copy = match self.spare.pop() {
            Some(mut spare) => match Arc::get_mut(&mut spare) {
                Some(place) => {
                    *place = items;
                    spare
                }
                None => Arc::new(items),
            },
            None => Arc::new(items),
        };
        self.chunks[c] = copy;
    }

    /// Bytes allocated: the chunks (spare ones included) and the tables of them.
    pub fn bytes_allocated(&self) -> usize {
        // Each chunk also carries Arc's two counts.
        let chunk = std::mem::size_of::<[T; CHUNK]>() + 2 * std::mem::size_of::<usize>();
        let entry = std::mem::size_of::<Arc<[T; CHUNK]>>();
        (self.chunks.len() + self.spare.len()) * chunk
            + (self.chunks.capacity() + self.spare.capacity()) * entry
    }

    /// Bytes of the chunks `self` does not share with `other` (at the same place).
    pub fn bytes_not_shared_with(&self, other: &Self) -> usize {
        let unshared = self
            .chunks
            .iter()
            .enumerate()
            .filter(|(i, mine)| {
                other
                    .chunks
                    .get(*i)
                    .is_none_or(|theirs| !Arc::ptr_eq(mine, theirs))
            })
            .count();
        unshared * std::mem::size_of::<[T; CHUNK]>()
    }
}

impl<T, const CHUNK: usize> std::ops::Index<usize> for CowVec<T, CHUNK> {
    type Output = T;

    #[inline]
    fn index(&self, i: usize) -> &T {
        debug_assert!(i < self.len);
        &self.chunks[i / CHUNK][i % CHUNK]
    }
}

impl<T: Copy, const CHUNK: usize> std::ops::IndexMut<usize> for CowVec<T, CHUNK> {
    #[inline]
    fn index_mut(&mut self, i: usize) -> &mut T {
        debug_assert!(i < self.len);
        &mut self.chunk_mut(i / CHUNK)[i % CHUNK]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_copy_keeps_its_items_while_the_original_changes() {
        let mut original: CowVec<u32, 4> = CowVec::new();
        for i in 0..10 {
            original.push(i);
        }
        let copy = original.clone();
        assert_eq!(original.bytes_not_shared_with(&copy), 0);
        original[5] = 50;
        original.push(10);
        assert_eq!(
            (0..10).map(|i| copy[i]).collect::<Vec<_>>(),
            (0..10).collect::<Vec<_>>()
        );
        assert_eq!(original[5], 50);
        assert_eq!((original.len(), copy.len()), (11, 10));
        // Chunk 1 (items 4-7) was copied; chunk 2 (8-11) was shared and then written.
        assert_eq!(original.bytes_not_shared_with(&copy), 2 * 4 * 4);
        assert_eq!(copy.bytes_not_shared_with(&original), 2 * 4 * 4);
    }

    #[test]
    fn chunks_given_back_take_the_next_copies() {
        let mut original: CowVec<u32, 4> = CowVec::new();
        for i in 0..8 {
            original.push(i);
        }
        let mut copy = original.clone();
        copy[0] = 100;
        let older = original.clone();
        original[1] = 1;
        original[6] = 60;
        // `copy` holds its chunk 0 alone and shares its chunk 1 with `older`, which holds the
        // original's first chunk 0 alone: each is kept once nothing else holds it.
        original.reclaim(copy);
        assert_eq!(original.spare.len(), 1);
        original.reclaim(older);
        assert_eq!(original.spare.len(), 3);
        let newest = original.clone();
        original[2] = 20;
        assert_eq!(original.spare.len(), 2);
        assert_eq!(
            (original[0], original[1], original[2], original[6]),
            (0, 1, 20, 60)
        );
        assert_eq!((newest[0], newest[1], newest[2], newest[6]), (0, 1, 2, 60));
    }
}
