//! A vector that the one who writes it keeps whole and publishes to readers in shared chunks:
//! a snapshot of the map costs the chunks written since the last one, not the whole map, and
//! the writes cost no more than writes to a plain vector.

use std::sync::Arc;

/// One chunk of items as published.
type Chunk<T, const CHUNK: usize> = Arc<[T; CHUNK]>;

/// Items, either being written or published (read-only, sharing its chunks with other copies).
#[derive(Debug)]
pub(crate) enum SharedVec<T, const CHUNK: usize> {
    Working(Working<T, CHUNK>),
    Published(Published<T, CHUNK>),
}

/// A vector being written.
#[derive(Debug)]
pub(crate) struct Working<T, const CHUNK: usize> {
    items: Vec<T>,
    /// Chunks of the last publication, shared with it (fewer than `items`' when it grew since).
    published: Vec<Chunk<T, CHUNK>>,
    /// Bit `c`: chunk `c` was written since the last publication.
    dirty: Vec<u64>,
    /// Chunks of earlier publications that nothing else holds, to publish into.
    spare: Vec<Chunk<T, CHUNK>>,
}

/// A published vector.
#[derive(Debug)]
pub(crate) struct Published<T, const CHUNK: usize> {
    chunks: Arc<Vec<Chunk<T, CHUNK>>>,
    len: usize,
}

impl<T, const CHUNK: usize> Working<T, CHUNK> {
    /// `items`, of which `published` holds the chunks as last published (none if never).
    fn new(items: Vec<T>, published: Vec<Chunk<T, CHUNK>>) -> Self {
        Self {
            items,
            published,
            dirty: Vec::new(),
            spare: Vec::new(),
        }
    }
}

/// A working vector's clone is a working vector of its own; a published one's shares it.
impl<T: Copy, const CHUNK: usize> Clone for SharedVec<T, CHUNK> {
    fn clone(&self) -> Self {
        match self {
            Self::Working(working) => {
                Self::Working(Working::new(working.items.clone(), Vec::new()))
            }
            Self::Published(published) => Self::Published(Published {
                chunks: published.chunks.clone(),
                len: published.len,
            }),
        }
    }
}

impl<T: Copy, const CHUNK: usize> SharedVec<T, CHUNK> {
    pub fn new() -> Self {
        Self::Working(Working::new(Vec::new(), Vec::new()))
    }

    pub fn len(&self) -> usize {
        match self {
            Self::Working(working) => working.items.len(),
            Self::Published(published) => published.len,
        }
    }

    pub fn push(&mut self, item: T) {
        let working = self.working();
        working.items.push(item);
        working.mark(working.items.len() - 1);
    }

    /// The vector to write to; a published one is first copied out of its chunks whole.
    #[inline]
    fn working(&mut self) -> &mut Working<T, CHUNK> {
        if let Self::Published(published) = self {
            let len = published.len;
            let items = published
                .chunks
                .iter()
                .flat_map(|chunk| chunk.iter().copied())
                .take(len)
                .collect();
            let chunks = std::mem::take(&mut published.chunks);
            let chunks = Arc::try_unwrap(chunks).unwrap_or_else(|shared| (*shared).clone());
            *self = Self::Working(Working::new(items, chunks));
        }
        match self {
            Self::Working(working) => working,
            Self::Published(_) => unreachable!("made a working vector just above"),
        }
    }

    /// A published copy: the chunks written since the last one are published anew (into spare
    /// chunks where there are some), the others shared with it.
    pub fn publish(&mut self) -> Self {
        let working = match self {
            Self::Published(_) => return self.clone(),
            Self::Working(working) => working,
        };
        let chunks = working.items.len().div_ceil(CHUNK);
        working.published.truncate(chunks);
        for c in 0..chunks {
            let changed = c >= working.published.len()
                || working
                    .dirty
                    .get(c / 64)
                    .is_some_and(|w| w >> (c % 64) & 1 == 1);
            if !changed {
                continue;
            }
            let items = &working.items[c * CHUNK..working.items.len().min(c * CHUNK + CHUNK)];
            if let Some(place) = working.published.get_mut(c).and_then(Arc::get_mut) {
                // No snapshot holds the last publication's chunk any more: written in place.
                place[..items.len()].copy_from_slice(items);
                continue;
            }
            let chunk = chunk_of(working.spare.pop(), items);
            match working.published.get_mut(c) {
                Some(place) => *place = chunk,
                None => working.published.push(chunk),
            }
        }
        working.dirty.fill(0);
        Self::Published(Published {
            chunks: Arc::new(working.published.clone()),
            len: working.items.len(),
        })
    }

    /// Keeps the chunks of `old` (a publication no longer read) that nothing else holds, to
    /// publish into; the others it only releases.
    pub fn reclaim(&mut self, old: Self) {
        let (Self::Working(working), Self::Published(old)) = (self, old) else {
            return;
        };
        let Ok(chunks) = Arc::try_unwrap(old.chunks) else {
            return;
        };
        for mut chunk in chunks {
            if Arc::get_mut(&mut chunk).is_some() {
                working.spare.push(chunk);
            }
        }
    }

    /// Bytes allocated: the items, the chunks (spare ones included) and the tables of them.
    pub fn bytes_allocated(&self) -> usize {
        // Each chunk also carries Arc's two counts.
        let chunk = std::mem::size_of::<[T; CHUNK]>() + 2 * std::mem::size_of::<usize>();
        let entry = std::mem::size_of::<Chunk<T, CHUNK>>();
        match self {
            Self::Working(working) => {
                working.items.capacity() * std::mem::size_of::<T>()
                    + (working.published.len() + working.spare.len()) * chunk
                    + (working.published.capacity() + working.spare.capacity()) * entry
                    + working.dirty.capacity() * 8
            }
            Self::Published(published) => {
                published.chunks.len() * chunk + published.chunks.capacity() * entry
            }
        }
    }

    /// Bytes of the published chunks `self` does not share with `other` (at the same place),
    /// for two publications of one vector.
    pub fn bytes_not_shared_with(&self, other: &Self) -> usize {
        let (Self::Published(mine), Self::Published(theirs)) = (self, other) else {
            return self.len() * std::mem::size_of::<T>();
        };
        let unshared = mine
            .chunks
            .iter()
            .enumerate()
            .filter(|(c, chunk)| {
                theirs
                    .chunks
                    .get(*c)
                    .is_none_or(|other| !Arc::ptr_eq(chunk, other))
            })
            .count();
        unshared * std::mem::size_of::<[T; CHUNK]>()
    }
}

/// A chunk that holds `items` (a chunk's, or the last ones, fewer): `reuse` written over where
/// nothing else holds it, else a new one.
fn chunk_of<T: Copy, const CHUNK: usize>(
    reuse: Option<Chunk<T, CHUNK>>,
    items: &[T],
) -> Chunk<T, CHUNK> {
    let mut chunk = reuse.unwrap_or_else(|| Arc::new([items[0]; CHUNK]));
    match Arc::get_mut(&mut chunk) {
        Some(place) => {
            place[..items.len()].copy_from_slice(items);
            chunk
        }
        None => chunk_of(None, items),
    }
}

impl<T: Copy, const CHUNK: usize> Working<T, CHUNK> {
    #[inline]
    fn mark(&mut self, i: usize) {
        let c = i / CHUNK;
        if c / 64 >= self.dirty.len() {
            self.dirty.resize(c / 64 + 1, 0);
        }
        self.dirty[c / 64] |= 1 << (c % 64);
    }
}

impl<T, const CHUNK: usize> std::ops::Index<usize> for SharedVec<T, CHUNK> {
    type Output = T;

    #[inline]
    fn index(&self, i: usize) -> &T {
        match self {
            Self::Working(working) => &working.items[i],
            Self::Published(published) => {
                debug_assert!(i < published.len);
                &published.chunks[i / CHUNK][i % CHUNK]
            }
        }
    }
}

impl<T: Copy, const CHUNK: usize> std::ops::IndexMut<usize> for SharedVec<T, CHUNK> {
    #[inline]
    fn index_mut(&mut self, i: usize) -> &mut T {
        let working = self.working();
        working.mark(i);
        &mut working.items[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn items<const CHUNK: usize>(v: &SharedVec<u32, CHUNK>) -> Vec<u32> {
        (0..v.len()).map(|i| v[i]).collect()
    }

    /// Where a publication's first chunk lies.
    fn first_chunk(v: &SharedVec<u32, 4>) -> *const [u32; 4] {
        let SharedVec::Published(published) = v else {
            panic!("a publication is published");
        };
        Arc::as_ptr(&published.chunks[0])
    }

    #[test]
    fn a_publication_keeps_its_items_while_the_vector_changes() {
        let mut vector: SharedVec<u32, 4> = SharedVec::new();
        for i in 0..10 {
            vector.push(i);
        }
        let first = vector.publish();
        assert_eq!(items(&first), (0..10).collect::<Vec<_>>());
        vector[5] = 50;
        vector.push(10);
        let second = vector.publish();
        assert_eq!(items(&first), (0..10).collect::<Vec<_>>());
        let mut expected: Vec<u32> = (0..11).collect();
        expected[5] = 50;
        assert_eq!(items(&second), expected);
        assert_eq!(items(&vector), expected);
        // Chunk 1 (items 4-7) was written, and chunk 2 (8-11) grew: both published anew.
        assert_eq!(second.bytes_not_shared_with(&first), 2 * 4 * 4);
        // Nothing written since: the next publication shares everything.
        assert_eq!(vector.publish().bytes_not_shared_with(&second), 0);
        // A publication written to becomes a vector of its own.
        let mut own = second.clone();
        own[0] = 7;
        assert_eq!((own[0], second[0], vector[0]), (7, 0, 0));
    }

    #[test]
    fn chunks_no_publication_holds_are_published_into() {
        let mut vector: SharedVec<u32, 4> = SharedVec::new();
        for i in 0..8 {
            vector.push(i);
        }
        let first = vector.publish();
        vector[1] = 1;
        let second = vector.publish();
        // `first` alone holds its chunk 0 now: taken back, it is the next chunk 0's.
        vector.reclaim(first);
        let Some(spare) = (match &vector {
            SharedVec::Working(w) => w.spare.first().map(Arc::as_ptr),
            SharedVec::Published(_) => None,
        }) else {
            panic!("the first publication's chunk 0 was not kept");
        };
        vector[2] = 20;
        let third = vector.publish();
        assert_eq!(first_chunk(&third), spare);
        assert_eq!((items(&second)[2], items(&third)[2]), (2, 20));
        // Once no publication holds the last chunk 0, it is written in place.
        drop((second, third));
        vector[3] = 30;
        let fourth = vector.publish();
        assert_eq!(first_chunk(&fourth), spare);
        assert_eq!(items(&fourth), vec![0, 1, 20, 30, 4, 5, 6, 7]);
    }
}
