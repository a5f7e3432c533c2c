//! A reader of the protobuf wire format: only what decoding an ONNX model
//! needs (varints, fixed 32/64-bit values and length-delimited fields).

use super::NetError;

/// One field's value as it is on the wire.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Wire<'a> {
    /// Wire type 0.
    Varint(u64),
    /// Wire type 1.
    Fixed64(u64),
    /// Wire type 2: bytes, a string, a message or a packed array.
    Bytes(&'a [u8]),
    /// Wire type 5.
    Fixed32(u32),
}

impl<'a> Wire<'a> {
    /// The value as a length-delimited field.
    pub(crate) fn bytes(self, what: &str) -> Result<&'a [u8], NetError> {
        match self {
            Wire::Bytes(b) => Ok(b),
            _ => Err(malformed(what)),
        }
    }

    /// The value as a UTF-8 string.
    pub(crate) fn string(self, what: &str) -> Result<String, NetError> {
        let b = self.bytes(what)?;
        String::from_utf8(b.to_vec()).map_err(|_| malformed(what))
    }

    /// The value as a (two's complement) signed varint.
    pub(crate) fn int(self, what: &str) -> Result<i64, NetError> {
        match self {
            Wire::Varint(v) => Ok(v as i64),
            _ => Err(malformed(what)),
        }
    }

    /// A repeated signed varint field: one value, or a packed run of them.
    pub(crate) fn ints(self, what: &str, out: &mut Vec<i64>) -> Result<(), NetError> {
        match self {
            Wire::Varint(v) => out.push(v as i64),
            Wire::Bytes(mut b) => {
                while !b.is_empty() {
                    out.push(varint(&mut b).ok_or_else(|| malformed(what))? as i64);
                }
            }
            _ => return Err(malformed(what)),
        }
        Ok(())
    }

    /// A repeated `float` field: one value, or a packed run of them.
    pub(crate) fn floats(self, what: &str, out: &mut Vec<f32>) -> Result<(), NetError> {
        match self {
            Wire::Fixed32(v) => out.push(f32::from_bits(v)),
            Wire::Bytes(b) => out.extend(little_endian_f32(b, what)?),
            _ => return Err(malformed(what)),
        }
        Ok(())
    }
}

/// Little-endian 32-bit floats (an ONNX tensor's `raw_data`).
pub(crate) fn little_endian_f32(b: &[u8], what: &str) -> Result<Vec<f32>, NetError> {
    if !b.len().is_multiple_of(4) {
        return Err(malformed(what));
    }
    Ok(b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// The error for a field that is not what the format says.
pub(crate) fn malformed(what: &str) -> NetError {
    NetError(format!("not a valid ONNX model: malformed {what}"))
}

/// The fields of one message, in order: `(field number, value)`.
pub(crate) struct Fields<'a> {
    rest: &'a [u8],
    what: &'static str,
}

/// Iterate over the fields of the message `buf` (named `what` in errors).
pub(crate) fn fields<'a>(buf: &'a [u8], what: &'static str) -> Fields<'a> {
    Fields { rest: buf, what }
}

impl<'a> Iterator for Fields<'a> {
    type Item = Result<(u32, Wire<'a>), NetError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        let field = self.read();
        if field.is_err() {
            self.rest = &[];
        }
        Some(field)
    }
}

impl<'a> Fields<'a> {
    fn read(&mut self) -> Result<(u32, Wire<'a>), NetError> {
        let bad = || malformed(self.what);
        let key = varint(&mut self.rest).ok_or_else(bad)?;
        let number = u32::try_from(key >> 3).map_err(|_| bad())?;
        let value = match key & 7 {
            0 => Wire::Varint(varint(&mut self.rest).ok_or_else(bad)?),
            1 => Wire::Fixed64(u64::from_le_bytes(
                take(&mut self.rest, 8)
                    .ok_or_else(bad)?
                    .try_into()
                    .map_err(|_| bad())?,
            )),
            2 => {
                let n =
                    usize::try_from(varint(&mut self.rest).ok_or_else(bad)?).map_err(|_| bad())?;
                Wire::Bytes(take(&mut self.rest, n).ok_or_else(bad)?)
            }
            5 => Wire::Fixed32(u32::from_le_bytes(
                take(&mut self.rest, 4)
                    .ok_or_else(bad)?
                    .try_into()
                    .map_err(|_| bad())?,
            )),
            _ => return Err(bad()),
        };
        Ok((number, value))
    }
}

/// The next `n` bytes of `buf`, or `None` if it is shorter.
fn take<'a>(buf: &mut &'a [u8], n: usize) -> Option<&'a [u8]> {
    if buf.len() < n {
        return None;
    }
    let (head, tail) = buf.split_at(n);
    *buf = tail;
    Some(head)
}

/// A base-128 varint from the front of `buf` (at most ten bytes).
fn varint(buf: &mut &[u8]) -> Option<u64> {
    let mut v = 0u64;
    for (i, &b) in buf.iter().enumerate().take(10) {
        v |= u64::from(b & 0x7f) << (7 * i);
        if b & 0x80 == 0 {
            *buf = &buf[i + 1..];
            return Some(v);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_packed_runs_and_nested_messages_decode() {
        // field 1 varint 300, field 2 bytes "hi", field 3 fixed32 1.5f, field 4 packed [1, 150]
        let mut msg = vec![0x08, 0xac, 0x02, 0x12, 2, b'h', b'i', 0x1d];
        msg.extend(1.5f32.to_le_bytes());
        msg.extend([0x22, 3, 0x01, 0x96, 0x01]);
        let got: Vec<_> = fields(&msg, "test").collect::<Result<_, _>>().unwrap();
        assert_eq!(got[0], (1, Wire::Varint(300)));
        assert_eq!(got[1].1.string("s").unwrap(), "hi");
        let mut floats = vec![];
        got[2].1.floats("f", &mut floats).unwrap();
        assert_eq!(floats, vec![1.5]);
        let mut ints = vec![];
        got[3].1.ints("i", &mut ints).unwrap();
        assert_eq!(ints, vec![1, 150]);
    }

    #[test]
    fn a_truncated_message_is_an_error_not_a_panic() {
        for msg in [&[0x08, 0xac][..], &[0x12, 5, b'h'], &[0x1d, 1, 2], &[0x0f]] {
            let r: Result<Vec<_>, _> = fields(msg, "test").collect();
            assert!(r.unwrap_err().0.contains("malformed test"));
        }
    }
}
