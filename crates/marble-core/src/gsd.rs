//! The GSD file layer (HOOMD-blue's format, read by OVITO, freud, MDAnalysis), written from its
//! public specification (file layer version 2.0): a writer for `marble export` and a reader for
//! `marble analyze` of other engines' files.
//!
//! Layout: a 256-byte header (`QQQQQII64s64s80s`: magic 0x65DF65DF65DF65DF, index location and
//! allocated entries, namelist location and allocated 64-byte entries, schema and file-layer
//! versions, application, schema, reserved), the data chunks, an index of 32-byte entries
//! (`QQqIHBB`: frame, N, location, M, name id, type, flags) sorted by frame and ended by a zero
//! location, and the name list as NUL-terminated strings (version 2; version 1 files hold one
//! name per 64-byte slot, which the reader reads the same way). A chunk is an N × M array of one
//! type; the "hoomd" schema gives the names (`configuration/step`, `particles/position`, …) and
//! says that a chunk missing from a frame takes its value from frame 0, else its default.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Magic number of a GSD file.
pub const MAGIC: u64 = 0x65DF_65DF_65DF_65DF;

/// The typed data of one chunk (row major, N rows of M columns).
#[derive(Clone, Debug, PartialEq)]
pub enum Data {
    U8(Vec<u8>),
    I8(Vec<i8>),
    U32(Vec<u32>),
    I32(Vec<i32>),
    U64(Vec<u64>),
    F32(Vec<f32>),
    F64(Vec<f64>),
}

impl Data {
    /// The GSD type id.
    pub fn type_id(&self) -> u8 {
        match self {
            Data::U8(_) => 1,
            Data::U32(_) => 3,
            Data::U64(_) => 4,
            Data::I8(_) => 5,
            Data::I32(_) => 7,
            Data::F32(_) => 9,
            Data::F64(_) => 10,
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Data::U8(v) => v.len(),
            Data::I8(v) => v.len(),
            Data::U32(v) => v.len(),
            Data::I32(v) => v.len(),
            Data::U64(v) => v.len(),
            Data::F32(v) => v.len(),
            Data::F64(v) => v.len(),
        }
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn bytes(&self) -> Vec<u8> {
        match self {
            Data::U8(v) => v.clone(),
            Data::I8(v) => v.iter().map(|x| *x as u8).collect(),
            Data::U32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::I32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::U64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
}

/// Bytes of one value of a GSD type (0 for an unknown type).
pub fn type_size(type_id: u8) -> usize {
    match type_id {
        1 | 5 | 11 => 1,
        2 | 6 => 2,
        3 | 7 | 9 => 4,
        4 | 8 | 10 => 8,
        _ => 0,
    }
}

/// Converts raw little-endian values of a GSD type to f64.
fn to_f64(type_id: u8, b: &[u8]) -> Vec<f64> {
    let n = type_size(type_id);
    b.chunks_exact(n)
        .map(|c| match type_id {
            1 | 11 => c[0] as f64,
            5 => c[0] as i8 as f64,
            2 => u16::from_le_bytes([c[0], c[1]]) as f64,
            6 => i16::from_le_bytes([c[0], c[1]]) as f64,
            3 => u32::from_le_bytes(c.try_into().unwrap()) as f64,
            7 => i32::from_le_bytes(c.try_into().unwrap()) as f64,
            9 => f32::from_le_bytes(c.try_into().unwrap()) as f64,
            4 => u64::from_le_bytes(c.try_into().unwrap()) as f64,
            8 => i64::from_le_bytes(c.try_into().unwrap()) as f64,
            _ => f64::from_le_bytes(c.try_into().unwrap()),
        })
        .collect()
}

/// Writes a GSD file frame by frame; the index and name list go at the end ([`Writer::finish`]).
pub struct Writer {
    path: PathBuf,
    f: BufWriter<File>,
    names: Vec<String>,
    index: Vec<(u64, u64, u64, u32, u16, u8)>,
    at: u64,
    frame: u64,
    schema: (String, u32, u32),
}

impl Writer {
    /// Creates the file for a schema (`"hoomd"`, version (1, 4)).
    ///
    /// # Errors
    /// The file cannot be created, naming it.
    pub fn create(path: &Path, schema: &str, version: (u32, u32)) -> Result<Writer, String> {
        let file = File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut f = BufWriter::new(file);
        f.write_all(&[0u8; 256])
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Writer {
            path: path.to_path_buf(),
            f,
            names: Vec::new(),
            index: Vec::new(),
            at: 256,
            frame: 0,
            schema: (schema.to_string(), version.0, version.1),
        })
    }

    fn err(&self, e: std::io::Error) -> String {
        format!("{}: {e}", self.path.display())
    }

    /// Writes one chunk of the current frame: `rows` × `cols` values.
    ///
    /// # Errors
    /// The data do not hold rows × cols values, or a write error.
    pub fn chunk(&mut self, name: &str, rows: u64, cols: u32, data: &Data) -> Result<(), String> {
        if data.len() as u64 != rows * cols as u64 {
            return Err(format!(
                "{}: chunk {name} holds {} values, not {rows} × {cols}",
                self.path.display(),
                data.len()
            ));
        }
        let id = match self.names.iter().position(|x| x == name) {
            Some(i) => i,
            None => {
                self.names.push(name.to_string());
                self.names.len() - 1
            }
        };
        let bytes = data.bytes();
        self.f.write_all(&bytes).map_err(|e| self.err(e))?;
        self.index
            .push((self.frame, rows, self.at, cols, id as u16, data.type_id()));
        self.at += bytes.len() as u64;
        Ok(())
    }

    /// Ends the current frame.
    pub fn end_frame(&mut self) {
        self.frame += 1;
    }

    /// Writes the index, the name list and the header.
    ///
    /// # Errors
    /// A write error, naming the file.
    pub fn finish(mut self, application: &str) -> Result<(), String> {
        let index_location = self.at;
        let index_entries = (self.index.len() as u64 + 1).max(self.frame + 1);
        let mut b: Vec<u8> = Vec::with_capacity(32 * index_entries as usize);
        for (frame, n, loc, m, id, ty) in &self.index {
            b.extend_from_slice(&frame.to_le_bytes());
            b.extend_from_slice(&n.to_le_bytes());
            b.extend_from_slice(&(*loc as i64).to_le_bytes());
            b.extend_from_slice(&m.to_le_bytes());
            b.extend_from_slice(&id.to_le_bytes());
            b.extend_from_slice(&[*ty, 0]);
        }
        b.resize(32 * index_entries as usize, 0);
        let namelist_location = index_location + 32 * index_entries;
        for n in &self.names {
            b.extend_from_slice(n.as_bytes());
            b.push(0);
        }
        let namelist_bytes = b.len() as u64 - 32 * index_entries;
        let namelist_entries = namelist_bytes.div_ceil(64) + 1;
        b.resize((32 * index_entries + 64 * namelist_entries) as usize, 0);
        self.f.write_all(&b).map_err(|e| self.err(e))?;
        let mut h: Vec<u8> = Vec::with_capacity(256);
        for v in [
            MAGIC,
            index_location,
            index_entries,
            namelist_location,
            namelist_entries,
        ] {
            h.extend_from_slice(&v.to_le_bytes());
        }
        h.extend_from_slice(&((self.schema.1 << 16) | self.schema.2).to_le_bytes());
        h.extend_from_slice(&(2u32 << 16).to_le_bytes()); // file layer 2.0
        let mut app = application.as_bytes().to_vec();
        app.resize(64, 0);
        h.extend_from_slice(&app);
        let mut schema = self.schema.0.as_bytes().to_vec();
        schema.resize(64, 0);
        h.extend_from_slice(&schema);
        h.resize(256, 0);
        self.f.seek(SeekFrom::Start(0)).map_err(|e| self.err(e))?;
        self.f.write_all(&h).map_err(|e| self.err(e))?;
        self.f.flush().map_err(|e| self.err(e))?;
        Ok(())
    }
}

/// One index entry of a chunk.
#[derive(Clone, Copy, Debug)]
pub struct Entry {
    pub rows: u64,
    pub cols: u32,
    pub type_id: u8,
    location: u64,
}

/// Random-access reader of a GSD file: the index in memory, chunk data read on demand.
pub struct Reader {
    path: PathBuf,
    file: File,
    len: u64,
    /// Schema name from the header (e.g. "hoomd").
    pub schema: String,
    /// Application that wrote the file.
    pub application: String,
    /// Number of frames (one more than the largest frame of the index).
    pub n_frames: u64,
    names: Vec<String>,
    chunks: HashMap<(u64, usize), Entry>,
}

impl Reader {
    /// Opens a GSD file and reads its index.
    ///
    /// # Errors
    /// Missing file, wrong magic, or an index or name list that does not fit the file: one line
    /// naming the file.
    pub fn open(path: &Path) -> Result<Reader, String> {
        let name = path.display().to_string();
        let mut file = File::open(path).map_err(|e| format!("{name}: cannot open: {e}"))?;
        let len = file.metadata().map_err(|e| format!("{name}: {e}"))?.len();
        let mut h = [0u8; 256];
        if len < 256 || file.read_exact(&mut h).is_err() {
            return Err(format!(
                "{name}: not a GSD file (shorter than the 256-byte header)"
            ));
        }
        let u64_at = |b: &[u8], o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        if u64_at(&h, 0) != MAGIC {
            return Err(format!(
                "{name}: not a GSD file (magic {:#018x}, expected 0x65df65df65df65df)",
                u64_at(&h, 0)
            ));
        }
        let (index_loc, index_n, names_loc, names_n) = (
            u64_at(&h, 8),
            u64_at(&h, 16),
            u64_at(&h, 24),
            u64_at(&h, 32),
        );
        let text = |b: &[u8]| {
            String::from_utf8_lossy(b.split(|c| *c == 0).next().unwrap_or(&[])).into_owned()
        };
        let application = text(&h[48..112]);
        let schema = text(&h[112..176]);
        let fits = |loc: u64, n: u64, size: u64| {
            n.checked_mul(size)
                .and_then(|b| b.checked_add(loc))
                .is_some_and(|end| end <= len)
        };
        if !fits(index_loc, index_n, 32) || !fits(names_loc, names_n, 64) {
            return Err(format!(
                "{name}: corrupt GSD header (index or name list beyond the file's {len} bytes)"
            ));
        }
        let mut names_b = vec![0u8; (64 * names_n) as usize];
        file.seek(SeekFrom::Start(names_loc))
            .and_then(|_| file.read_exact(&mut names_b))
            .map_err(|e| format!("{name}: {e}"))?;
        let names: Vec<String> = names_b
            .split(|c| *c == 0)
            .filter(|s| !s.is_empty())
            .map(|s| String::from_utf8_lossy(s).into_owned())
            .collect();
        let mut index_b = vec![0u8; (32 * index_n) as usize];
        file.seek(SeekFrom::Start(index_loc))
            .and_then(|_| file.read_exact(&mut index_b))
            .map_err(|e| format!("{name}: {e}"))?;
        let mut chunks = HashMap::new();
        let mut n_frames = 0;
        for e in index_b.chunks_exact(32) {
            let location = u64_at(e, 16);
            if location == 0 {
                break;
            }
            let frame = u64_at(e, 0);
            let rows = u64_at(e, 8);
            let cols = u32::from_le_bytes(e[24..28].try_into().unwrap());
            let id = u16::from_le_bytes(e[28..30].try_into().unwrap()) as usize;
            let type_id = e[30];
            let size = type_size(type_id) as u64;
            if size == 0 || id >= names.len() || !fits(location, rows * cols as u64, size) {
                return Err(format!(
                    "{name}: corrupt GSD index (entry of frame {frame}: name id {id}, type {type_id}, {rows} × {cols} at {location})"
                ));
            }
            chunks.insert(
                (frame, id),
                Entry {
                    rows,
                    cols,
                    type_id,
                    location,
                },
            );
            n_frames = n_frames.max(frame + 1);
        }
        Ok(Reader {
            path: path.to_path_buf(),
            file,
            len,
            schema,
            application,
            n_frames,
            names,
            chunks,
        })
    }

    /// Path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The chunk `name` of `frame` as written in that frame, if it is.
    pub fn entry(&self, frame: u64, name: &str) -> Option<Entry> {
        let id = self.names.iter().position(|n| n == name)?;
        self.chunks.get(&(frame, id)).copied()
    }

    /// The chunk `name` as the hoomd schema reads it for `frame`: that frame's, else frame 0's.
    /// Returns the frame it comes from and its entry.
    pub fn entry_or_first(&self, frame: u64, name: &str) -> Option<(u64, Entry)> {
        self.entry(frame, name)
            .map(|e| (frame, e))
            .or_else(|| self.entry(0, name).map(|e| (0, e)))
    }

    /// Rows `[row, row + count)` of a chunk, as f64 (row major).
    ///
    /// # Errors
    /// Rows beyond the chunk, or a read error.
    pub fn read_rows(&mut self, e: &Entry, row: u64, count: u64) -> Result<Vec<f64>, String> {
        if row + count > e.rows {
            return Err(format!(
                "{}: rows {row}..{} beyond a chunk of {} rows",
                self.path.display(),
                row + count,
                e.rows
            ));
        }
        let size = type_size(e.type_id) as u64;
        let start = e.location + row * e.cols as u64 * size;
        let bytes = count * e.cols as u64 * size;
        debug_assert!(start + bytes <= self.len);
        let mut b = vec![0u8; bytes as usize];
        self.file
            .seek(SeekFrom::Start(start))
            .and_then(|_| self.file.read_exact(&mut b))
            .map_err(|err| format!("{}: {err}", self.path.display()))?;
        Ok(to_f64(e.type_id, &b))
    }

    /// A whole chunk as f64.
    ///
    /// # Errors
    /// A read error.
    pub fn read(&mut self, e: &Entry) -> Result<Vec<f64>, String> {
        self.read_rows(e, 0, e.rows)
    }

    /// A chunk of characters (`particles/types`: one NUL-padded name per row) as strings.
    ///
    /// # Errors
    /// A read error.
    pub fn read_strings(&mut self, e: &Entry) -> Result<Vec<String>, String> {
        let v = self.read(e)?;
        Ok(v.chunks(e.cols.max(1) as usize)
            .map(|row| {
                row.iter()
                    .take_while(|c| **c != 0.0)
                    .map(|c| (*c as u8) as char)
                    .collect()
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Chunks written by the writer are read back with their shapes, types and values, a chunk
    /// missing from a later frame is taken from frame 0, and a truncated file is refused.
    #[test]
    fn written_chunks_read_back() {
        let dir = std::env::temp_dir().join(format!("marble-gsd-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.gsd");
        let mut w = Writer::create(&p, "hoomd", (1, 4)).unwrap();
        w.chunk("configuration/step", 1, 1, &Data::U64(vec![7]))
            .unwrap();
        w.chunk(
            "particles/types",
            2,
            4,
            &Data::I8(b"ab\0\0cde\0".iter().map(|c| *c as i8).collect()),
        )
        .unwrap();
        w.chunk(
            "particles/image",
            2,
            3,
            &Data::I32(vec![1, -2, 3, 0, 0, -7]),
        )
        .unwrap();
        w.end_frame();
        w.chunk("configuration/step", 1, 1, &Data::U64(vec![9]))
            .unwrap();
        w.chunk("log/x", 1, 1, &Data::F64(vec![0.1])).unwrap();
        assert!(w.chunk("bad", 2, 2, &Data::F32(vec![1.0])).is_err());
        w.end_frame();
        w.finish("test").unwrap();
        let mut r = Reader::open(&p).unwrap();
        assert_eq!((r.n_frames, r.schema.as_str()), (2, "hoomd"));
        let e = r.entry(1, "configuration/step").unwrap();
        assert_eq!(r.read(&e).unwrap(), vec![9.0]);
        let (from, e) = r.entry_or_first(1, "particles/image").unwrap();
        assert_eq!((from, e.rows, e.cols, e.type_id), (0, 2, 3, 7));
        assert_eq!(r.read_rows(&e, 1, 1).unwrap(), vec![0.0, 0.0, -7.0]);
        let e = r.entry(0, "particles/types").unwrap();
        assert_eq!(r.read_strings(&e).unwrap(), vec!["ab", "cde"]);
        assert_eq!(r.read(&r.entry(1, "log/x").unwrap()).unwrap(), vec![0.1f64]);
        assert!(r.entry(0, "log/x").is_none());
        let b = std::fs::read(&p).unwrap();
        std::fs::write(dir.join("cut.gsd"), &b[..b.len() - 40]).unwrap();
        let e = Reader::open(&dir.join("cut.gsd")).err().unwrap();
        assert!(e.contains("cut.gsd: corrupt GSD header"), "{e}");
        std::fs::write(dir.join("no.gsd"), [0u8; 300]).unwrap();
        let e = Reader::open(&dir.join("no.gsd")).err().unwrap();
        assert!(e.contains("not a GSD file"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
