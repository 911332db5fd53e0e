//! `BoundedList`: a fixed-capacity list that never allocates and whose wire form refuses
//! over-long lengths.
//!
//! Every variable-length field of a message is a `BoundedList<T, N>` with a `MAX_*` capacity,
//! so the largest datagram of each kind is known at compile time and decoding a hostile length
//! prefix cannot make the receiver allocate or read past its bound. Wire form: a `u16`
//! little-endian element count followed by that many elements.

use bincode::de::{BorrowDecoder, Decoder};
use bincode::enc::Encoder;
use bincode::error::{DecodeError, EncodeError};
use bincode::{BorrowDecode, Decode, Encode};

/// The message bincode reports when a length prefix exceeds the list's capacity; the codec
/// turns it into [`PayloadError::ListTooLong`](crate::PayloadError::ListTooLong).
pub(crate) const LIST_TOO_LONG: &str = "list length exceeds its MAX_* bound";

/// Error of [`BoundedList::push`] and [`BoundedList::from_slice`]: the list is full.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("list capacity {capacity} exceeded (tried to hold {requested} elements)")]
pub struct CapacityError {
    /// The list's capacity.
    pub capacity: usize,
    /// How many elements were asked for.
    pub requested: usize,
}

/// A list of at most `N` elements stored inline.
#[derive(Clone, Copy)]
pub struct BoundedList<T: Copy + Default, const N: usize> {
    len: u16,
    items: [T; N],
}

impl<T: Copy + Default, const N: usize> BoundedList<T, N> {
    /// Capacity of the list.
    pub const CAPACITY: usize = N;

    /// An empty list.
    pub fn new() -> Self {
        const {
            assert!(
                N <= u16::MAX as usize,
                "BoundedList capacity must fit a u16"
            )
        };
        Self {
            len: 0,
            items: [T::default(); N],
        }
    }

    /// A list holding a copy of `items`, or an error if there are more than `N`.
    pub fn from_slice(items: &[T]) -> Result<Self, CapacityError> {
        let mut list = Self::new();
        if items.len() > N {
            return Err(CapacityError {
                capacity: N,
                requested: items.len(),
            });
        }
        list.items[..items.len()].copy_from_slice(items);
        list.len = items.len() as u16;
        Ok(list)
    }

    /// A full list whose every element is `item` (used to build the largest messages).
    pub fn full(item: T) -> Self {
        Self {
            len: N as u16,
            items: [item; N],
        }
    }

    /// Appends `item`, or returns an error if the list is full.
    pub fn push(&mut self, item: T) -> Result<(), CapacityError> {
        let len = self.len();
        if len == N {
            return Err(CapacityError {
                capacity: N,
                requested: N + 1,
            });
        }
        self.items[len] = item;
        self.len += 1;
        Ok(())
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether the list is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The elements.
    pub fn as_slice(&self) -> &[T] {
        &self.items[..self.len()]
    }

    /// The elements, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        let len = self.len();
        &mut self.items[..len]
    }
}

impl<T: Copy + Default, const N: usize> Default for BoundedList<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Copy + Default + PartialEq, const N: usize> PartialEq for BoundedList<T, N> {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl<T: Copy + Default + core::fmt::Debug, const N: usize> core::fmt::Debug for BoundedList<T, N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
    }
}

impl<T: Copy + Default + Encode, const N: usize> Encode for BoundedList<T, N> {
    fn encode<E: Encoder>(&self, encoder: &mut E) -> Result<(), EncodeError> {
        self.len.encode(encoder)?;
        for item in self.as_slice() {
            item.encode(encoder)?;
        }
        Ok(())
    }
}

impl<Context, T: Copy + Default + Decode<Context>, const N: usize> Decode<Context>
    for BoundedList<T, N>
{
    fn decode<D: Decoder<Context = Context>>(decoder: &mut D) -> Result<Self, DecodeError> {
        let len = u16::decode(decoder)?;
        if len as usize > N {
            return Err(DecodeError::Other(LIST_TOO_LONG));
        }
        let mut list = Self::new();
        for slot in &mut list.items[..len as usize] {
            *slot = T::decode(decoder)?;
        }
        list.len = len;
        Ok(list)
    }
}

impl<'de, Context, T: Copy + Default + Decode<Context>, const N: usize> BorrowDecode<'de, Context>
    for BoundedList<T, N>
{
    fn borrow_decode<D: BorrowDecoder<'de, Context = Context>>(
        decoder: &mut D,
    ) -> Result<Self, DecodeError> {
        Decode::decode(decoder)
    }
}
