use crate::DecodeError;

/// Most elements of zero wire size (e.g. rows of length 0) one array may hold.
pub const MAX_EMPTY_ELEMENTS: i64 = 1 << 16;

/// A bounds-checked cursor over an encoded message body.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

macro_rules! read_be {
    ($name:ident, $ty:ty, $n:expr) => {
        #[inline]
        pub fn $name(&mut self, field: &'static str) -> Result<$ty, DecodeError> {
            let bytes: [u8; $n] = self
                .take(field, $n)?
                .try_into()
                .expect("take returned $n bytes");
            Ok(<$ty>::from_be_bytes(bytes))
        }
    };
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    /// Bytes not yet read.
    #[inline]
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// The next `n` bytes, borrowed.
    #[inline]
    pub fn take(&mut self, field: &'static str, n: usize) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(DecodeError::Truncated {
                field,
                needed: n,
                remaining: self.remaining(),
            });
        }
        let out = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    read_be!(i8, i8, 1);
    read_be!(u8, u8, 1);
    read_be!(i16, i16, 2);
    read_be!(i32, i32, 4);
    read_be!(i64, i64, 8);
    read_be!(f32, f32, 4);
    read_be!(f64, f64, 8);

    /// LCM booleans are one byte; any non-zero value is true (as in lcm's C and Java code).
    #[inline]
    pub fn bool(&mut self, field: &'static str) -> Result<bool, DecodeError> {
        Ok(self.u8(field)? != 0)
    }

    /// A string: int32 length counting the terminating NUL, the bytes, then NUL.
    pub fn string(&mut self, field: &'static str) -> Result<String, DecodeError> {
        let length = self.i32(field)?;
        if length < 1 {
            return Err(DecodeError::BadStringLength { field, length });
        }
        let bytes = self.take(field, length as usize)?;
        let (text, nul) = bytes.split_at(bytes.len() - 1);
        if nul != [0] {
            return Err(DecodeError::StringNotTerminated { field });
        }
        // The writer refuses these (C would silently cut the string there),
        // so accepting them would decode what cannot be sent again.
        if text.contains(&0) {
            return Err(DecodeError::StringHasNul { field });
        }
        String::from_utf8(text.to_vec()).map_err(|_| DecodeError::StringNotUtf8 { field })
    }

    /// Validate an array length read from a length field: it must not be negative and the
    /// elements (each at least `min_element_size` bytes on the wire) must fit in what
    /// remains, so that a corrupt length can never trigger a huge allocation.
    #[inline]
    pub fn array_len(
        &self,
        field: &'static str,
        length: i64,
        min_element_size: usize,
    ) -> Result<usize, DecodeError> {
        if length < 0 {
            return Err(DecodeError::NegativeLength { field, length });
        }
        let needed = length as u128 * min_element_size as u128;
        if needed > self.remaining() as u128 {
            return Err(DecodeError::LengthExceedsBuffer {
                field,
                length,
                needed,
                remaining: self.remaining(),
            });
        }
        // Elements that take no bytes on the wire (empty rows, empty structs)
        // are legal, but still cost memory: bound their count instead.
        if min_element_size == 0 && length > MAX_EMPTY_ELEMENTS {
            return Err(DecodeError::TooManyEmptyElements {
                field,
                length,
                limit: MAX_EMPTY_ELEMENTS,
            });
        }
        Ok(length as usize)
    }
}
