//! STL files, binary and ASCII, to a soup of triangles (three vertices each, in file order).
//!
//! Binary: an 80-byte header, a little-endian `u32` facet count, then 50 bytes per facet
//! (normal, three vertices, all `f32`, and a 2-byte attribute). A file is taken as binary when
//! its size is exactly `84 + 50 n` for its count `n`, since some exporters begin binary headers
//! with the word `solid`; otherwise it must be ASCII (`solid … facet normal … outer loop
//! vertex … endloop endfacet … endsolid`, several solids allowed), its numbers read in single
//! precision like the binary ones. The normal records are read and ignored: orientation comes
//! from the winding (see [`super::topology`]).

use super::{Problem, P3};

/// The triangles of an STL file's bytes.
pub fn parse(bytes: &[u8]) -> Result<Vec<[P3; 3]>, Problem> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if n.checked_mul(50).and_then(|b| b.checked_add(84)) == Some(bytes.len()) {
            return binary(&bytes[84..], n);
        }
    }
    let text = std::str::from_utf8(bytes).map_err(|_| {
        Problem::Format(format!(
            "{} bytes: not a binary STL (its size is not 84 + 50 × the facet count in its header) and not ASCII text",
            bytes.len()
        ))
    })?;
    if !text.trim_start().starts_with("solid") {
        return Err(Problem::Format(
            "not a binary STL (size does not match the facet count) and the text does not begin with `solid`".into(),
        ));
    }
    ascii(text)
}

fn binary(body: &[u8], n: usize) -> Result<Vec<[P3; 3]>, Problem> {
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let rec = &body[50 * k..50 * k + 50];
        let mut t = [[0.0; 3]; 3];
        for (v, p) in t.iter_mut().enumerate() {
            for c in 0..3 {
                p[c] = f(&rec[12 + 12 * v + 4 * c..]);
            }
        }
        out.push(t);
    }
    Ok(out)
}

/// Whitespace-separated words with their line numbers (from 1).
struct Words<'a> {
    lines: std::iter::Peekable<std::iter::Enumerate<std::str::Lines<'a>>>,
    current: Option<(usize, std::str::SplitWhitespace<'a>)>,
}

impl<'a> Words<'a> {
    fn new(text: &'a str) -> Self {
        Words {
            lines: text.lines().enumerate().peekable(),
            current: None,
        }
    }

    fn next(&mut self) -> Option<(usize, &'a str)> {
        loop {
            if let Some((line, words)) = &mut self.current {
                if let Some(w) = words.next() {
                    return Some((*line, w));
                }
            }
            let (n, l) = self.lines.next()?;
            self.current = Some((n + 1, l.split_whitespace()));
        }
    }

    /// Drops the rest of the current line (a solid's name).
    fn skip_line(&mut self) {
        self.current = None;
    }
}

fn ascii(text: &str) -> Result<Vec<[P3; 3]>, Problem> {
    let mut w = Words::new(text);
    let mut out = Vec::new();
    let bad = |line: usize, want: &str, got: Option<&str>| {
        Problem::Format(match got {
            Some(g) => format!("line {line}: expected {want}, found `{g}`"),
            None => format!("the text ends where {want} was expected"),
        })
    };
    let expect = |w: &mut Words, word: &str| -> Result<usize, Problem> {
        match w.next() {
            Some((l, g)) if g == word => Ok(l),
            Some((l, g)) => Err(bad(l, &format!("`{word}`"), Some(g))),
            None => Err(bad(0, &format!("`{word}`"), None)),
        }
    };
    let number = |w: &mut Words| -> Result<f64, Problem> {
        match w.next() {
            // Single precision, as a binary file stores it: the two encodings of one mesh
            // then give the same vertices bit for bit.
            Some((l, g)) => g
                .parse::<f32>()
                .map(f64::from)
                .map_err(|_| bad(l, "a number", Some(g))),
            None => Err(bad(0, "a number", None)),
        }
    };
    let mut in_solid = false;
    loop {
        let Some((line, word)) = w.next() else {
            if in_solid {
                return Err(bad(0, "`endsolid`", None));
            }
            break;
        };
        match (in_solid, word) {
            (false, "solid") => {
                in_solid = true;
                w.skip_line();
            }
            (true, "endsolid") => {
                in_solid = false;
                w.skip_line();
            }
            (true, "facet") => {
                expect(&mut w, "normal")?;
                for _ in 0..3 {
                    number(&mut w)?;
                }
                expect(&mut w, "outer")?;
                expect(&mut w, "loop")?;
                let mut t = [[0.0; 3]; 3];
                for p in &mut t {
                    expect(&mut w, "vertex")?;
                    for c in p.iter_mut() {
                        *c = number(&mut w)?;
                    }
                }
                expect(&mut w, "endloop")?;
                expect(&mut w, "endfacet")?;
                out.push(t);
            }
            (false, g) => return Err(bad(line, "`solid`", Some(g))),
            (true, g) => return Err(bad(line, "`facet` or `endsolid`", Some(g))),
        }
    }
    Ok(out)
}

/// Writes triangles as a binary STL (normals from the winding); for tests and tools.
pub fn write_binary(triangles: &[[P3; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b[..12].copy_from_slice(b"alesph test ");
    b.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for t in triangles {
        let n = super::topology::cross(
            super::topology::sub(t[1], t[0]),
            super::topology::sub(t[2], t[0]),
        );
        for x in n.iter().chain(t.iter().flatten()) {
            b.extend_from_slice(&(*x as f32).to_le_bytes());
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

/// Writes triangles as an ASCII STL with the given normal records (for tests of files whose
/// normals are wrong) or zero normals.
pub fn write_ascii(triangles: &[[P3; 3]]) -> String {
    let mut s = String::from("solid alesph test\n");
    for t in triangles {
        s.push_str("  facet normal 0 0 0\n    outer loop\n");
        for p in t {
            s.push_str(&format!(
                "      vertex {:e} {:e} {:e}\n",
                p[0] as f32, p[1] as f32, p[2] as f32
            ));
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    s.push_str("endsolid alesph test\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_and_ascii_read_the_same_triangles() {
        let t = vec![
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [[0.5, 0.25, 1.0], [1.0, 0.125, 0.0], [0.0, 1.0, -2.5]],
        ];
        assert_eq!(parse(&write_binary(&t)).unwrap(), t);
        assert_eq!(parse(write_ascii(&t).as_bytes()).unwrap(), t);
    }

    #[test]
    fn malformed_text_names_the_line() {
        let e =
            parse(b"solid x\n facet normal 0 0 0\n outer loop\n vertex 0 0 zero\n").unwrap_err();
        assert_eq!(
            e,
            Problem::Format("line 4: expected a number, found `zero`".into())
        );
        assert!(matches!(parse(b"hello"), Err(Problem::Format(_))));
        assert!(matches!(parse(b"solid a\n"), Err(Problem::Format(_))));
    }
}
