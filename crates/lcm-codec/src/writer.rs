use crate::EncodeError;

/// Appends big-endian LCM encodings to a byte vector.
pub struct Writer<'a> {
    buf: &'a mut Vec<u8>,
}

macro_rules! write_be {
    ($name:ident, $ty:ty) => {
        #[inline]
        pub fn $name(&mut self, value: $ty) {
            self.buf.extend_from_slice(&value.to_be_bytes());
        }
    };
}

impl<'a> Writer<'a> {
    pub fn new(buf: &'a mut Vec<u8>) -> Self {
        Self { buf }
    }

    write_be!(put_i8, i8);
    write_be!(put_u8, u8);
    write_be!(put_i16, i16);
    write_be!(put_i32, i32);
    write_be!(put_i64, i64);
    write_be!(put_u64, u64);
    write_be!(put_f32, f32);
    write_be!(put_f64, f64);

    #[inline]
    pub fn put_bool(&mut self, value: bool) {
        self.buf.push(value as u8);
    }

    /// Raw bytes: one copy, however large (image data goes through here).
    #[inline]
    pub fn put_bytes(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    pub fn put_string(&mut self, field: &'static str, s: &str) -> Result<(), EncodeError> {
        if s.as_bytes().contains(&0) {
            return Err(EncodeError::StringHasNul { field });
        }
        let length = i32::try_from(s.len() + 1).map_err(|_| EncodeError::StringTooLong {
            field,
            len: s.len(),
        })?;
        self.put_i32(length);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        Ok(())
    }
}

/// Check that a variable-length array has as many elements as its length field says.
#[inline]
pub fn check_len(
    field: &'static str,
    length_field: &'static str,
    declared: i64,
    actual: usize,
) -> Result<(), EncodeError> {
    if declared < 0 || declared as u128 != actual as u128 {
        return Err(EncodeError::LengthMismatch {
            field,
            length_field,
            declared,
            actual,
        });
    }
    Ok(())
}
