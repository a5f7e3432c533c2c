//! How result files are written: pretty JSON (one key per line, nested
//! objects indented), except that an array whose first element is not an
//! array or object is written on one line, with everything in it. A box is
//! then `"lo": [1.25, 2.35]` rather than a line per number, and a trace
//! point a line of its own.

use std::io::{self, Write};

use serde::Serialize;
use serde_json::ser::Formatter;

#[derive(Clone, Copy)]
struct Frame {
    /// On one line.
    inline: bool,
    /// An array whose layout is not yet decided (no element yet).
    undecided: bool,
    /// Has elements or keys.
    filled: bool,
}

/// The formatter: see the module documentation.
#[derive(Default)]
struct Layout {
    stack: Vec<Frame>,
}

impl Layout {
    fn depth(&self) -> usize {
        self.stack.iter().filter(|f| !f.inline).count()
    }

    fn newline<W: ?Sized + Write>(&self, w: &mut W) -> io::Result<()> {
        w.write_all(b"\n")?;
        for _ in 0..self.depth() {
            w.write_all(b"  ")?;
        }
        Ok(())
    }

    /// A scalar value: the first element of an undecided array makes it inline.
    fn scalar(&mut self) {
        if let Some(f) = self.stack.last_mut() {
            if f.undecided {
                f.undecided = false;
                f.inline = true;
            }
        }
    }

    /// An array or object value begins: open it on a line of its own when
    /// it is the first element of an undecided array.
    fn open<W: ?Sized + Write>(&mut self, w: &mut W, bracket: &[u8]) -> io::Result<()> {
        let inline = match self.stack.last_mut() {
            Some(f) if f.undecided => {
                f.undecided = false;
                f.inline = false;
                self.newline(w)?;
                false
            }
            Some(f) => f.inline,
            None => false,
        };
        w.write_all(bracket)?;
        self.stack.push(Frame {
            inline,
            undecided: bracket == b"[" && !inline,
            filled: false,
        });
        Ok(())
    }

    fn close<W: ?Sized + Write>(&mut self, w: &mut W, bracket: &[u8]) -> io::Result<()> {
        let f = self.stack.pop().expect("balanced");
        if f.filled && !f.inline {
            self.newline(w)?;
        }
        w.write_all(bracket)
    }

    fn separate<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        let f = *self.stack.last().expect("inside a container");
        if !first {
            w.write_all(b",")?;
        }
        if f.inline {
            if !first {
                w.write_all(b" ")?;
            }
        } else if !f.undecided {
            self.newline(w)?;
        }
        Ok(())
    }
}

macro_rules! scalar {
    ($($name:ident: $t:ty),*) => {$(
        fn $name<W: ?Sized + Write>(&mut self, w: &mut W, v: $t) -> io::Result<()> {
            self.scalar();
            serde_json::ser::CompactFormatter.$name(w, v)
        }
    )*};
}

impl Formatter for Layout {
    scalar!(write_bool: bool, write_i8: i8, write_i16: i16, write_i32: i32, write_i64: i64,
        write_i128: i128, write_u8: u8, write_u16: u16, write_u32: u32, write_u64: u64,
        write_u128: u128, write_f32: f32, write_f64: f64, write_number_str: &str,
        write_raw_fragment: &str);

    fn write_null<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.scalar();
        w.write_all(b"null")
    }

    fn begin_string<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.scalar();
        w.write_all(b"\"")
    }

    fn begin_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.open(w, b"[")
    }

    fn end_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.close(w, b"]")
    }

    fn begin_array_value<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        self.separate(w, first)
    }

    fn end_array_value<W: ?Sized + Write>(&mut self, _w: &mut W) -> io::Result<()> {
        if let Some(f) = self.stack.last_mut() {
            f.filled = true;
        }
        Ok(())
    }

    fn begin_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.open(w, b"{")
    }

    fn end_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.close(w, b"}")
    }

    fn begin_object_key<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        self.separate(w, first)
    }

    fn begin_object_value<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        if let Some(f) = self.stack.last_mut() {
            f.filled = true;
        }
        w.write_all(b": ")
    }
}

/// `value` as a result file writes it (see the module documentation), with a final newline.
pub fn to_string<T: Serialize + ?Sized>(value: &T) -> serde_json::Result<String> {
    let mut buf = Vec::new();
    let mut ser = serde_json::Serializer::with_formatter(&mut buf, Layout::default());
    value.serialize(&mut ser)?;
    buf.push(b'\n');
    Ok(String::from_utf8(buf).expect("serde_json writes UTF-8"))
}

/// Write `value` to `path` as a result file (see the module documentation).
pub fn write_file<T: Serialize + ?Sized>(path: &std::path::Path, value: &T) -> io::Result<()> {
    let file = std::fs::File::create(path)?;
    let mut out = io::BufWriter::new(file);
    let mut ser = serde_json::Serializer::with_formatter(&mut out, Layout::default());
    value.serialize(&mut ser).map_err(io::Error::other)?;
    out.write_all(b"\n")?;
    out.flush()
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    #[test]
    fn scalar_arrays_on_one_line_the_rest_pretty() {
        let v = json!({
            "a": 1,
            "t": [0.0, 0.5],
            "empty": [],
            "obj": {},
            "points": [[0.0, 1.0], [0.5, 2.0]],
            "boxes": [{"t": [0, 1], "lo": [1, null], "hi": [2, "x"]}],
            "mixed": ["y", [1, 2], {"k": true}],
        });
        let s = super::to_string(&v).unwrap();
        let want = r#"{
  "a": 1,
  "t": [0.0, 0.5],
  "empty": [],
  "obj": {},
  "points": [
    [0.0, 1.0],
    [0.5, 2.0]
  ],
  "boxes": [
    {
      "t": [0, 1],
      "lo": [1, null],
      "hi": [2, "x"]
    }
  ],
  "mixed": ["y", [1, 2], {"k": true}]
}
"#;
        assert_eq!(s, want);
        let back: serde_json::Value = serde_json::from_str(&s).unwrap();
        assert_eq!(back, v);
    }
}
