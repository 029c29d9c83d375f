//! LCM event logs, the format of `lcm-logger` and `lcm-logplayer`.
//!
//! Each event is: sync word `0xEDA1DA01` (u32), event number (i64),
//! timestamp in µs (i64), channel length (i32), data length (i32), the
//! channel bytes (no NUL), the data bytes; all big-endian.
//!
//! [`LogWriter`] writes through liblcm so files match its tools exactly.
//! [`LogReader`] is pure Rust because liblcm's reader stops (or asserts) at
//! the first damaged event, while a log cut short by a crash or with a
//! corrupted stretch should still give back every intact event.

use std::ffi::{c_void, CString};
use std::fs::File;
use std::io::{self, Read};
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};
use std::ptr::NonNull;

use crate::{ffi, LcmError};

/// The event sync word, big-endian on disk.
pub const SYNC_WORD: u32 = 0xEDA1_DA01;
const SYNC: [u8; 4] = SYNC_WORD.to_be_bytes();
/// Bytes before the channel name: sync, eventnum, utime, two lengths.
const HEADER_LEN: usize = 4 + 8 + 8 + 4 + 4;
/// Longest channel name the reader accepts (liblcm's reader: < 1000).
pub const MAX_LOG_CHANNEL_LEN: usize = 1000;
/// Default bound on one event's data; larger lengths are treated as damage.
pub const DEFAULT_MAX_EVENT_DATA: u64 = 256 << 20;
const CHUNK: usize = 64 << 10;
/// Event data is read in pieces of at most this much, so memory follows the
/// bytes actually present rather than a possibly corrupt length field.
const DATA_GROWTH: usize = 1 << 20;

/// Writes an event log through liblcm's `lcm_eventlog_*` API.
pub struct LogWriter {
    log: NonNull<ffi::lcm_eventlog_t>,
    path: PathBuf,
}

// SAFETY: the `lcm_eventlog_t` and its `FILE*` belong to this writer alone
// and have no thread affinity; all access goes through `&mut self` or Drop,
// so moving the writer to another thread is fine.
unsafe impl Send for LogWriter {}

impl LogWriter {
    /// Creates (or truncates) the log at `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, LcmError> {
        Self::open(path.as_ref(), c"w")
    }

    /// Opens `path` for appending, creating it if needed. Like liblcm, event
    /// numbers of the appended events start again from 0.
    pub fn append(path: impl AsRef<Path>) -> Result<Self, LcmError> {
        Self::open(path.as_ref(), c"a")
    }

    fn open(path: &Path, mode: &std::ffi::CStr) -> Result<Self, LcmError> {
        let open_err = |source| LcmError::LogOpen {
            path: path.to_owned(),
            source,
        };
        let c_path = CString::new(path.as_os_str().as_bytes()).map_err(|_| {
            open_err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "path contains a NUL byte",
            ))
        })?;
        // SAFETY: both strings are NUL-terminated and outlive the call; mode
        // is one of "w"/"a", which liblcm asserts on.
        let log = unsafe { ffi::lcm_eventlog_create(c_path.as_ptr(), mode.as_ptr()) };
        // fopen's errno, read before anything else can change it.
        let os_err = io::Error::last_os_error();
        let log = NonNull::new(log).ok_or_else(|| open_err(os_err))?;
        Ok(Self {
            log,
            path: path.to_owned(),
        })
    }

    /// The path given at creation.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one event and returns the event number liblcm gave it.
    /// The channel must be 1..1000 bytes so that liblcm's reader accepts it.
    pub fn write(&mut self, utime: i64, channel: &str, data: &[u8]) -> Result<i64, LcmError> {
        let bad = |reason: String| LcmError::LogEvent {
            path: self.path.clone(),
            channel: channel.to_owned(),
            reason,
        };
        if channel.is_empty() || channel.len() >= MAX_LOG_CHANNEL_LEN {
            return Err(bad(format!(
                "channel name is {} bytes; logs allow 1 to {}",
                channel.len(),
                MAX_LOG_CHANNEL_LEN - 1
            )));
        }
        let datalen = i32::try_from(data.len()).map_err(|_| {
            bad(format!(
                "data is {} bytes; the log format allows at most {}",
                data.len(),
                i32::MAX
            ))
        })?;
        let mut event = ffi::lcm_eventlog_event_t {
            eventnum: 0,
            timestamp: utime,
            // Cannot truncate: checked against MAX_LOG_CHANNEL_LEN above.
            channellen: channel.len() as i32,
            datalen,
            channel: channel.as_ptr().cast_mut().cast(),
            data: data.as_ptr().cast_mut().cast::<c_void>(),
        };
        // SAFETY: `log` is live and ours; `event` points at `channel` and
        // `data` with their exact lengths, which liblcm only reads (fwrite);
        // it writes only `event.eventnum`.
        let rc = unsafe { ffi::lcm_eventlog_write_event(self.log.as_ptr(), &mut event) };
        if rc != 0 {
            return Err(LcmError::LogWrite {
                path: self.path.clone(),
                source: io::Error::last_os_error(),
            });
        }
        Ok(event.eventnum)
    }

    /// Flushes the C library's stdio buffer to the file.
    pub fn flush(&mut self) -> Result<(), LcmError> {
        // SAFETY: `log` is live; its `f` is the open FILE* liblcm created.
        let rc = unsafe { libc::fflush((*self.log.as_ptr()).f) };
        if rc != 0 {
            return Err(LcmError::LogWrite {
                path: self.path.clone(),
                source: io::Error::last_os_error(),
            });
        }
        Ok(())
    }

    /// Flushes, reporting any error, then closes (Drop closes silently).
    pub fn close(mut self) -> Result<(), LcmError> {
        self.flush()
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        // SAFETY: `log` came from lcm_eventlog_create and is destroyed
        // exactly once, here (fflush + fclose + free).
        unsafe { ffi::lcm_eventlog_destroy(self.log.as_ptr()) };
    }
}

impl std::fmt::Debug for LogWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogWriter")
            .field("path", &self.path)
            .finish()
    }
}

/// One intact event read from a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEvent {
    /// Byte offset of its sync word in the stream.
    pub offset: u64,
    pub eventnum: i64,
    /// Timestamp in microseconds since the Unix epoch.
    pub utime: i64,
    pub channel: String,
    pub data: Vec<u8>,
}

/// What the reader yields: an event, or a stretch of bytes it had to skip.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LogItem {
    Event(LogEvent),
    Damage {
        /// Where the skipped bytes start.
        offset: u64,
        skipped_bytes: u64,
        reason: String,
    },
}

/// Reads an event log from any byte stream, reporting damage as
/// [`LogItem::Damage`] and resynchronising on the next sync word.
///
/// Buffers internally, so a bare `File` is fine.
pub struct LogReader<R> {
    inner: R,
    /// Read buffer; `buf[pos..end]` is not yet consumed. Its length only
    /// grows, so refills do not re-zero it.
    buf: Vec<u8>,
    pos: usize,
    end: usize,
    /// Stream offset of `buf[pos]`.
    offset: u64,
    max_data_len: u64,
    done: bool,
    /// Events recovered from inside a damaged event since the last intact
    /// one (see [`MAX_NESTED_RECOVERIES`]).
    nested: u32,
}

/// A crash-truncated write hides the next event or two inside it; a chain
/// of fake headers nested one inside the next (only crafted input has one)
/// would make recovery re-read the rest of the input once per level, which
/// is quadratic. Past this depth the reader stops looking inside damaged
/// events and resynchronises instead.
pub const MAX_NESTED_RECOVERIES: u32 = 8;

impl LogReader<File> {
    /// Opens a log file for reading.
    pub fn open(path: impl AsRef<Path>) -> io::Result<Self> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|e| {
            io::Error::new(e.kind(), format!("could not open event log {path:?}: {e}"))
        })?;
        Ok(Self::new(file))
    }
}

impl<B: AsRef<[u8]>> LogReader<io::Cursor<B>> {
    /// Reads a log held in memory.
    pub fn from_bytes(bytes: B) -> Self {
        Self::new(io::Cursor::new(bytes))
    }
}

/// Outcome of checking the 28 header bytes at some position.
enum Header {
    Valid {
        eventnum: i64,
        utime: i64,
        channel_len: usize,
        data_len: usize,
    },
    Invalid(String),
}

fn parse_header(h: &[u8], max_data_len: u64) -> Header {
    let i64_at = |at: usize| i64::from_be_bytes(h[at..at + 8].try_into().expect("8 bytes"));
    let i32_at = |at: usize| i32::from_be_bytes(h[at..at + 4].try_into().expect("4 bytes"));
    let channel_len = i32_at(20);
    let data_len = i32_at(24);
    if channel_len <= 0 || channel_len as usize > MAX_LOG_CHANNEL_LEN {
        return Header::Invalid(format!(
            "invalid channel length {channel_len} (must be 1 to {MAX_LOG_CHANNEL_LEN})"
        ));
    }
    if data_len < 0 || data_len as u64 > max_data_len {
        return Header::Invalid(format!(
            "invalid data length {data_len} (must be 0 to {max_data_len})"
        ));
    }
    Header::Valid {
        eventnum: i64_at(4),
        utime: i64_at(12),
        channel_len: channel_len as usize,
        data_len: data_len as usize,
    }
}

/// The header and channel bytes of an event that parsed as valid, rebuilt
/// (only needed on the rare damage paths, so not copied for every event).
fn encode_head(eventnum: i64, utime: i64, channel: &str, data_len: usize) -> Vec<u8> {
    let mut head = Vec::with_capacity(HEADER_LEN + channel.len());
    head.extend_from_slice(&SYNC);
    head.extend_from_slice(&eventnum.to_be_bytes());
    head.extend_from_slice(&utime.to_be_bytes());
    // Both lengths were parsed from i32 fields, so they fit.
    head.extend_from_slice(&(channel.len() as i32).to_be_bytes());
    head.extend_from_slice(&(data_len as i32).to_be_bytes());
    head.extend_from_slice(channel.as_bytes());
    head
}

fn find_sync(hay: &[u8]) -> Option<usize> {
    hay.windows(4).position(|w| w == SYNC)
}

impl<R: Read> LogReader<R> {
    /// Reads from `inner` starting at stream offset 0.
    pub fn new(inner: R) -> Self {
        Self {
            inner,
            buf: vec![0; CHUNK],
            pos: 0,
            end: 0,
            offset: 0,
            max_data_len: DEFAULT_MAX_EVENT_DATA,
            done: false,
            nested: 0,
        }
    }

    /// Data lengths above `bytes` are treated as corruption (they are
    /// validated before anything is allocated). Default 256 MiB.
    pub fn with_max_data_len(mut self, bytes: u64) -> Self {
        self.max_data_len = bytes.min(i32::MAX as u64);
        self
    }

    /// Stream offset of the next unread byte.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    /// Iterates over the intact events only, dropping damage reports.
    pub fn events(self) -> impl Iterator<Item = io::Result<LogEvent>> {
        self.filter_map(|item| match item {
            Ok(LogItem::Event(e)) => Some(Ok(e)),
            Ok(LogItem::Damage { .. }) => None,
            Err(e) => Some(Err(e)),
        })
    }

    fn avail(&self) -> usize {
        self.end - self.pos
    }

    fn rest(&self) -> &[u8] {
        &self.buf[self.pos..self.end]
    }

    fn consume(&mut self, n: usize) {
        debug_assert!(n <= self.avail());
        self.pos += n;
        self.offset += n as u64;
    }

    /// Makes at least `n` unconsumed bytes available; false at EOF first.
    fn fill_to(&mut self, n: usize) -> io::Result<bool> {
        while self.avail() < n {
            if self.pos > 0 {
                self.buf.copy_within(self.pos..self.end, 0);
                self.end -= self.pos;
                self.pos = 0;
            }
            if self.buf.len() < n {
                self.buf.resize(n.max(CHUNK), 0);
            }
            let got = loop {
                match self.inner.read(&mut self.buf[self.end..]) {
                    Ok(got) => break got,
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                    Err(e) => return Err(e),
                }
            };
            if got == 0 {
                return Ok(false);
            }
            self.end += got;
        }
        Ok(true)
    }

    /// Reads into `out` directly from the stream until full or EOF; returns
    /// how much was read (`read_exact` would not say).
    fn read_direct(&mut self, out: &mut [u8]) -> io::Result<usize> {
        let mut done = 0;
        while done < out.len() {
            match self.inner.read(&mut out[done..]) {
                Ok(0) => break,
                Ok(n) => done += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        self.offset += done as u64;
        Ok(done)
    }

    /// Puts `bytes` back in front of the unconsumed input.
    fn unread(&mut self, bytes: &[u8]) {
        let mut buf = Vec::with_capacity((bytes.len() + self.avail()).max(CHUNK));
        buf.extend_from_slice(bytes);
        buf.extend_from_slice(self.rest());
        self.end = buf.len();
        buf.resize(buf.capacity(), 0);
        self.buf = buf;
        self.pos = 0;
        self.offset -= bytes.len() as u64;
    }

    /// Skips to the next sync word (or EOF) and reports the skipped span,
    /// which starts at `start` (bytes before the current position included).
    fn skip_to_sync(&mut self, start: u64, reason: String) -> io::Result<LogItem> {
        let found = loop {
            if let Some(i) = find_sync(self.rest()) {
                self.consume(i);
                break true;
            }
            // Keep a possible partial sync word for the next fill.
            let keep = self.avail().min(3);
            self.consume(self.avail() - keep);
            if !self.fill_to(keep + 1)? {
                self.consume(self.avail());
                break false;
            }
        };
        let skipped = self.offset - start;
        let reason = if found {
            format!(
                "{reason}; skipped {skipped} bytes to the next sync word at offset {}",
                self.offset
            )
        } else {
            format!("{reason}; no further sync word before end of input ({skipped} bytes skipped)")
        };
        Ok(LogItem::Damage {
            offset: start,
            skipped_bytes: skipped,
            reason,
        })
    }

    /// Where, in `span` (the bytes of a suspect event from just after its
    /// first byte) followed by the unconsumed input, a plausible event
    /// starts. Used when an event turns out not to end where it claims,
    /// typically a write cut short by a crash with later events after it.
    fn find_embedded(&mut self, span: &[u8]) -> io::Result<Option<usize>> {
        if self.nested >= MAX_NESTED_RECOVERIES {
            return Ok(None);
        }
        let found = self.scan_embedded(span)?;
        if found.is_some() {
            self.nested += 1;
        }
        Ok(found)
    }

    fn scan_embedded(&mut self, span: &[u8]) -> io::Result<Option<usize>> {
        // A candidate's header may run past the span; buffer enough of what
        // follows that the answer never depends on how reads were chunked.
        self.fill_to(HEADER_LEN)?;
        let tail = self.rest();
        let mut from = 0;
        while let Some(i) = find_sync(&span[from..]) {
            let at = from + i;
            let mut header = [0u8; HEADER_LEN];
            let mut n = 0;
            for (dst, src) in header.iter_mut().zip(span[at..].iter().chain(tail.iter())) {
                *dst = *src;
                n += 1;
            }
            if n == HEADER_LEN
                && matches!(
                    parse_header(&header, self.max_data_len),
                    Header::Valid { .. }
                )
            {
                return Ok(Some(at));
            }
            from = at + 1;
        }
        Ok(None)
    }

    /// The input ends inside the event at `start`, whose bytes so far are
    /// `event` (header onwards). Recover a later event hidden in it, if
    /// any; otherwise report the truncation and stop.
    fn truncated(&mut self, start: u64, event: &[u8], what: &str) -> io::Result<LogItem> {
        if let Some(at) = self.find_embedded(&event[1..])? {
            self.unread(&event[1 + at..]);
            return Ok(LogItem::Damage {
                offset: start,
                skipped_bytes: 1 + at as u64,
                reason: format!(
                    "event at offset {start} is cut short ({what}) and another event \
                     starts inside it at offset {}",
                    start + 1 + at as u64
                ),
            });
        }
        self.done = true;
        Ok(LogItem::Damage {
            offset: start,
            skipped_bytes: event.len() as u64,
            reason: format!(
                "truncated: input ends inside the {what} of the event at offset {start} \
                 ({} bytes present)",
                event.len()
            ),
        })
    }

    fn next_item(&mut self) -> io::Result<Option<LogItem>> {
        let start = self.offset;
        if !self.fill_to(4)? {
            let n = self.avail();
            if n == 0 {
                return Ok(None);
            }
            let partial_sync = SYNC.starts_with(self.rest());
            self.consume(n);
            self.done = true;
            let reason = if partial_sync {
                "truncated: input ends inside a sync word".to_owned()
            } else {
                format!("{n} stray bytes at end of input")
            };
            return Ok(Some(LogItem::Damage {
                offset: start,
                skipped_bytes: n as u64,
                reason,
            }));
        }
        if self.rest()[..4] != SYNC {
            return self
                .skip_to_sync(start, format!("no sync word at offset {start}"))
                .map(Some);
        }
        if !self.fill_to(HEADER_LEN)? {
            let event = self.rest().to_vec();
            self.consume(event.len());
            return self.truncated(start, &event, "header").map(Some);
        }
        let (eventnum, utime, channel_len, data_len) =
            match parse_header(&self.rest()[..HEADER_LEN], self.max_data_len) {
                Header::Valid {
                    eventnum,
                    utime,
                    channel_len,
                    data_len,
                } => (eventnum, utime, channel_len, data_len),
                Header::Invalid(why) => {
                    // Resync from the byte after this sync word.
                    self.consume(1);
                    return self
                        .skip_to_sync(start, format!("event at offset {start}: {why}"))
                        .map(Some);
                }
            };
        let head_len = HEADER_LEN + channel_len;
        if !self.fill_to(head_len)? {
            let event = self.rest().to_vec();
            self.consume(event.len());
            return self.truncated(start, &event, "channel name").map(Some);
        }
        let channel = match std::str::from_utf8(&self.rest()[HEADER_LEN..head_len]) {
            Ok(channel) => channel.to_owned(),
            Err(_) => {
                self.consume(1);
                return self
                    .skip_to_sync(
                        start,
                        format!("event at offset {start}: channel name is not UTF-8"),
                    )
                    .map(Some);
            }
        };
        self.consume(head_len);

        // Fill from the buffer, then straight from the stream, growing with
        // what actually arrives: a corrupt length in a short file must not
        // cost the claimed size in memory.
        let buffered = data_len.min(self.avail());
        let mut data = Vec::with_capacity(buffered.max(data_len.min(DATA_GROWTH)));
        data.extend_from_slice(&self.rest()[..buffered]);
        self.consume(buffered);
        while data.len() < data_len {
            let old = data.len();
            let want = (data_len - old).min(DATA_GROWTH);
            data.resize(old + want, 0);
            let n = self.read_direct(&mut data[old..])?;
            data.truncate(old + n);
            if n < want {
                break;
            }
        }
        let got = data.len();
        if got < data_len {
            data.truncate(got);
            let mut event = encode_head(eventnum, utime, &channel, data_len);
            event.extend_from_slice(&data);
            return self.truncated(start, &event, "data").map(Some);
        }

        // An intact event is followed by a sync word or the end. If not, its
        // length may be wrong (an interrupted write, then later events):
        // prefer an event found inside it. Otherwise the garbage follows
        // this event and the next call reports it.
        if self.fill_to(4)? && self.rest()[..4] != SYNC {
            let mut span = encode_head(eventnum, utime, &channel, data_len);
            span.remove(0);
            span.extend_from_slice(&data);
            if let Some(at) = self.find_embedded(&span)? {
                self.unread(&span[at..]);
                return Ok(Some(LogItem::Damage {
                    offset: start,
                    skipped_bytes: 1 + at as u64,
                    reason: format!(
                        "event at offset {start} (channel {channel:?}, {data_len} data bytes) \
                         is not followed by a sync word and another event starts inside it \
                         at offset {}",
                        start + 1 + at as u64
                    ),
                }));
            }
        }
        self.nested = 0;
        Ok(Some(LogItem::Event(LogEvent {
            offset: start,
            eventnum,
            utime,
            channel,
            data,
        })))
    }
}

impl<R: Read> Iterator for LogReader<R> {
    type Item = io::Result<LogItem>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_item() {
            Ok(Some(item)) => Some(Ok(item)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

impl<R> std::fmt::Debug for LogReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogReader")
            .field("offset", &self.offset)
            .field("max_data_len", &self.max_data_len)
            .finish()
    }
}
