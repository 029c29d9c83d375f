//! A safe binding over Debian's liblcm (LCM 1.3).
//!
//! - [`Lcm`] publishes and subscribes. Subscriptions copy (and for typed
//!   subscriptions, decode) each message into a bounded Rust-side queue, so
//!   no user code ever runs inside a liblcm callback and a slow consumer
//!   loses the *oldest* messages, counted, rather than blocking the bus.
//! - [`log`] writes event logs through liblcm and reads them in pure Rust,
//!   reporting damage instead of aborting as liblcm's reader can.
//!
//! All `unsafe` code of the project lives in this crate.
//!
//! ```
//! use std::time::Duration;
//! // memq:// is in-process only; real programs use `Lcm::from_env()`.
//! let lcm = lcm::Lcm::new("memq://")?;
//! let sub = lcm.subscribe_raw("CAMERA_.*", 4)?;
//! lcm.publish_raw("CAMERA_LEFT", b"pixels")?;
//! let msg = sub.recv_timeout(&lcm, Duration::from_secs(1))?.expect("delivered");
//! assert_eq!((msg.channel.as_str(), &msg.message[..]), ("CAMERA_LEFT", &b"pixels"[..]));
//! # Ok::<(), lcm::LcmError>(())
//! ```

mod error;
mod ffi;
pub mod log;
mod subscription;

use std::ffi::{c_void, CString};
use std::io;
use std::os::fd::{AsRawFd, RawFd};
use std::os::raw::{c_int, c_uint};
use std::ptr::NonNull;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

pub use error::{LcmError, RecvError};
pub use lcm_codec::{self as codec, DecodeError, EncodeError, Message};
pub use subscription::{CallbackSubscription, RawMessage, RawSubscription, Received, Subscription};

/// Default bus URL. `ttl=0` keeps traffic on this host; `recv_buf_size`
/// asks for a 2 MiB socket buffer because a 640x480 RGB image (~0.9 MB,
/// fragmented) does not fit Linux's default ~208 KB one and gets dropped.
pub const DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=2097152";

/// Environment variable that overrides [`DEFAULT_URL`] (the same one liblcm reads).
pub const URL_ENV: &str = "LCM_DEFAULT_URL";

/// liblcm's limit on channel name length (`LCM_MAX_CHANNEL_NAME_LENGTH`);
/// udpm refuses to send longer names and receivers drop them.
pub const MAX_CHANNEL_LEN: usize = 63;

/// liblcm's `LCM_MAX_MESSAGE_SIZE`: udpm receivers discard anything larger,
/// so the configurable maximum cannot exceed it.
pub const LCM_MAX_MESSAGE_SIZE: usize = 1 << 28;

/// Default for [`Lcm::max_message_size`]: far above any image we send, far
/// below what would make a bug allocate and fragment gigabytes.
pub const DEFAULT_MAX_MESSAGE_SIZE: usize = 64 << 20;

/// Below this `net.core.rmem_max`, a URL without `recv_buf_size` gets a warning.
const MIN_SENSIBLE_RMEM_MAX: u64 = 1 << 20;

/// How long `recv_timeout` waits for another thread's dispatch before
/// checking whether it may call `lcm_handle` itself.
const HANDOFF_POLL: Duration = Duration::from_millis(5);

thread_local! {
    /// Set while this thread is inside `lcm_handle`, i.e. running callbacks.
    static DISPATCHING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Marks the current thread as dispatching until dropped.
struct DispatchMark;

impl DispatchMark {
    fn enter() -> Self {
        DISPATCHING.with(|d| d.set(true));
        DispatchMark
    }
}

impl Drop for DispatchMark {
    fn drop(&mut self) {
        DISPATCHING.with(|d| d.set(false));
    }
}

/// `lcm_create` re-initialises static provider tables inside liblcm; two
/// concurrent calls would race on them.
static CREATE_LOCK: Mutex<()> = Mutex::new(());

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A connection to an LCM bus (one `lcm_t`).
///
/// `Send + Sync`: share it with `Arc<Lcm>` or by reference across threads.
/// Calls to [`Lcm::handle`] and friends are serialised internally; ideally one
/// thread drives them while others publish or read their subscriptions.
pub struct Lcm {
    inner: Arc<Inner>,
}

/// State shared by an [`Lcm`] and its subscriptions, which keep it (and so
/// the `lcm_t`) alive until the last of them is dropped.
pub(crate) struct Inner {
    ptr: NonNull<ffi::lcm_t>,
    url: String,
    /// Held for every `lcm_handle` call: liblcm forbids concurrent or
    /// recursive handling, and holding it proves no handler is running.
    gate: HandleGate,
    max_message_size: AtomicUsize,
    encode_buf: Mutex<Vec<u8>>,
}

/// The exclusive right to call `lcm_handle`. A flag and a condvar rather
/// than a `Mutex<()>` so that waiting for it can time out.
struct HandleGate {
    state: Mutex<GateState>,
    freed: Condvar,
}

struct GateState {
    busy: bool,
    /// Threads blocked in `acquire`; the condvar is signalled only when
    /// there are some, since every notify costs a futex syscall.
    waiters: usize,
    /// Subscriptions dropped while the gate was held; whoever holds it
    /// unsubscribes and frees them before letting go.
    retired: Vec<Retired>,
}

/// Proof that the holder is the only thread that may call `lcm_handle`.
/// Dropping it finishes retired subscriptions, then opens the gate.
pub(crate) struct HandleGuard<'a> {
    inner: &'a Inner,
}

impl HandleGate {
    fn new() -> Self {
        Self {
            state: Mutex::new(GateState {
                busy: false,
                waiters: 0,
                retired: Vec::new(),
            }),
            freed: Condvar::new(),
        }
    }
}

impl Drop for HandleGuard<'_> {
    fn drop(&mut self) {
        let gate = &self.inner.gate;
        let wake = loop {
            // Checked and cleared under the same lock that `retire` pushes
            // under, so no retired subscription is ever left behind.
            let batch = {
                let mut state = lock(&gate.state);
                if state.retired.is_empty() {
                    state.busy = false;
                    break state.waiters > 0;
                }
                std::mem::take(&mut state.retired)
            };
            for r in batch {
                // SAFETY: we still hold the gate (`busy`), so no lcm_handle
                // is running.
                unsafe { self.inner.finish(r) };
            }
        };
        if wake {
            gate.freed.notify_one();
        }
    }
}

/// A subscription whose owner is gone but which liblcm may still reference.
pub(crate) struct Retired {
    sub: NonNull<ffi::lcm_subscription_t>,
    userdata: *mut c_void,
    free: unsafe fn(*mut c_void),
}

// SAFETY: the pointers in `Retired` are used only by `Inner::finish`, which
// runs while holding the handle gate or in `Inner::drop`, so moving a
// `Retired` between threads never lets two threads use them at once. The
// userdata it frees is a `Sink<I>` with `I: Send`.
unsafe impl Send for Retired {}

// SAFETY: liblcm 1.3 guards its handler tables (subscribe, unsubscribe,
// set_queue_capacity, dispatch) with an internal recursive mutex, and every
// provider serialises publish with its own lock, so those calls may come from
// any thread at once. `lcm_handle` may not run concurrently: every call goes
// through the handle gate. `lcm_get_fileno` only reads a descriptor set at
// creation. `lcm_destroy` runs in `Drop`, when no other reference exists. The
// remaining fields are Rust types that are themselves Send + Sync.
unsafe impl Send for Inner {}
// SAFETY: see `Send` above; shared references only reach liblcm through the
// thread-safe calls listed there.
unsafe impl Sync for Inner {}

impl Inner {
    fn ptr(&self) -> *mut ffi::lcm_t {
        self.ptr.as_ptr()
    }

    /// Handling from inside a callback would wait on the gate this thread
    /// already holds: refuse instead of deadlocking.
    pub(crate) fn refuse_if_dispatching(&self) -> Result<(), LcmError> {
        if DISPATCHING.with(|d| d.get()) {
            return Err(LcmError::HandleInCallback {
                url: self.url.clone(),
            });
        }
        Ok(())
    }

    fn try_acquire(&self) -> Option<HandleGuard<'_>> {
        let mut state = lock(&self.gate.state);
        if state.busy {
            return None;
        }
        state.busy = true;
        Some(HandleGuard { inner: self })
    }

    /// Waits for the gate until `deadline` (`None`: without limit).
    fn acquire(&self, deadline: Option<Instant>) -> Option<HandleGuard<'_>> {
        let mut state = lock(&self.gate.state);
        while state.busy {
            state.waiters += 1;
            state = match deadline {
                None => self
                    .gate
                    .freed
                    .wait(state)
                    .unwrap_or_else(PoisonError::into_inner),
                Some(deadline) => {
                    let now = Instant::now();
                    if now >= deadline {
                        state.waiters -= 1;
                        return None;
                    }
                    self.gate
                        .freed
                        .wait_timeout(state, deadline - now)
                        .unwrap_or_else(PoisonError::into_inner)
                        .0
                }
            };
            state.waiters -= 1;
        }
        state.busy = true;
        Some(HandleGuard { inner: self })
    }

    /// Unsubscribes and frees one retired subscription.
    ///
    /// # Safety
    /// No `lcm_handle` may be running (hold the gate, or be in `Drop`),
    /// and `r` must come from a live subscription of this `lcm_t`.
    unsafe fn finish(&self, r: Retired) {
        // SAFETY: `r.sub` is a subscription of this lcm_t not yet
        // unsubscribed (each Retired is made once, from a dropped SubCore).
        // No dispatch is running (caller's contract), which also avoids
        // liblcm 1.3's unsafe array mutation when unsubscribing mid-dispatch.
        unsafe { ffi::lcm_unsubscribe(self.ptr(), r.sub.as_ptr()) };
        // SAFETY: the subscription is gone and no handler call is in
        // progress, so liblcm can no longer reach `userdata`; `free` is the
        // matching destructor chosen when it was allocated.
        unsafe { (r.free)(r.userdata) };
    }

    /// Called when a subscription is dropped. If another thread holds the
    /// gate it may be inside this subscription's callback right now, so the
    /// work is left to it (its guard's drop); otherwise done here.
    pub(crate) fn retire(&self, r: Retired) {
        let mut state = lock(&self.gate.state);
        state.retired.push(r);
        if state.busy {
            return;
        }
        state.busy = true;
        drop(state);
        // Dropping the guard finishes `r` and reopens the gate.
        drop(HandleGuard { inner: self });
    }

    /// One `lcm_handle`, optionally waiting at most `timeout` for input.
    /// The guard proves this thread holds the gate.
    fn handle_locked(
        &self,
        _guard: &HandleGuard<'_>,
        timeout: Option<Duration>,
    ) -> Result<bool, LcmError> {
        if let Some(timeout) = timeout {
            if !self.wait_readable(timeout)? {
                return Ok(false);
            }
        }
        let _dispatching = DispatchMark::enter();
        // SAFETY: `ptr` is a live lcm_t and the caller holds the gate,
        // so this is the only lcm_handle call in progress. Handlers cannot
        // call back into lcm_handle: every entry point checks the mark first.
        let rc = unsafe { ffi::lcm_handle(self.ptr()) };
        if rc != 0 {
            return Err(LcmError::Handle {
                url: self.url.clone(),
            });
        }
        Ok(true)
    }

    /// poll(2) rather than liblcm's select()-based lcm_handle_timeout, which
    /// overflows its fd_set when the descriptor is >= FD_SETSIZE.
    fn wait_readable(&self, timeout: Duration) -> Result<bool, LcmError> {
        // SAFETY: `ptr` is a live lcm_t; the call only reads a descriptor.
        let fd = unsafe { ffi::lcm_get_fileno(self.ptr()) };
        let deadline = Instant::now().checked_add(timeout);
        loop {
            let millis = match deadline {
                None => -1,
                Some(d) => ceil_millis(d.saturating_duration_since(Instant::now())),
            };
            let mut pfd = libc::pollfd {
                fd,
                events: libc::POLLIN,
                revents: 0,
            };
            // SAFETY: `pfd` is a valid pollfd for the duration of the call
            // and nfds is 1.
            let rc = unsafe { libc::poll(&mut pfd, 1, millis) };
            if rc > 0 {
                if pfd.revents & libc::POLLNVAL != 0 {
                    return Err(LcmError::Poll {
                        url: self.url.clone(),
                        source: io::Error::from_raw_os_error(libc::EBADF),
                    });
                }
                return Ok(true);
            }
            if rc == 0 {
                match deadline {
                    Some(d) if Instant::now() >= d => return Ok(false),
                    _ => continue,
                }
            }
            let err = io::Error::last_os_error();
            if err.kind() != io::ErrorKind::Interrupted {
                return Err(LcmError::Poll {
                    url: self.url.clone(),
                    source: err,
                });
            }
        }
    }
}

impl Drop for Inner {
    fn drop(&mut self) {
        let retired = std::mem::take(&mut lock(&self.gate.state).retired);
        for r in retired {
            // SAFETY: we are the last reference, so no lcm_handle is running.
            unsafe { self.finish(r) };
        }
        // SAFETY: `ptr` came from lcm_create and is destroyed exactly once,
        // here; every subscription holds an `Arc<Inner>`, so all of them have
        // been unsubscribed and freed above or in `retire`.
        unsafe { ffi::lcm_destroy(self.ptr()) };
    }
}

fn ceil_millis(d: Duration) -> c_int {
    let ms = d.as_nanos().div_ceil(1_000_000);
    c_int::try_from(ms).unwrap_or(c_int::MAX)
}

impl Lcm {
    /// Connects to the bus at `url` (`udpm://…`, `memq://`, `file://…`).
    /// An empty URL means [`Lcm::from_env`].
    pub fn new(url: &str) -> Result<Self, LcmError> {
        if url.is_empty() {
            return Self::from_env();
        }
        let c_url = CString::new(url).map_err(|_| LcmError::UrlHasNul {
            url: url.to_owned(),
        })?;
        let ptr = {
            let _guard = lock(&CREATE_LOCK);
            // SAFETY: `c_url` is NUL-terminated and outlives the call; the
            // lock serialises liblcm's static provider-table setup.
            unsafe { ffi::lcm_create(c_url.as_ptr()) }
        };
        let ptr = NonNull::new(ptr).ok_or_else(|| LcmError::Create {
            url: url.to_owned(),
        })?;
        warn_if_recv_buffer_small(url);
        Ok(Self {
            inner: Arc::new(Inner {
                ptr,
                url: url.to_owned(),
                gate: HandleGate::new(),
                max_message_size: AtomicUsize::new(DEFAULT_MAX_MESSAGE_SIZE),
                encode_buf: Mutex::new(Vec::new()),
            }),
        })
    }

    /// Connects to `$LCM_DEFAULT_URL` if set and non-empty, else [`DEFAULT_URL`].
    pub fn from_env() -> Result<Self, LcmError> {
        let url = std::env::var(URL_ENV)
            .ok()
            .filter(|u| !u.is_empty())
            .unwrap_or_else(|| DEFAULT_URL.to_owned());
        Self::new(&url)
    }

    /// The URL this instance was created with.
    pub fn url(&self) -> &str {
        &self.inner.url
    }

    /// Largest message [`Lcm::publish`] will send.
    pub fn max_message_size(&self) -> usize {
        self.inner.max_message_size.load(Ordering::Relaxed)
    }

    /// Sets the largest message this instance will send; at most
    /// [`LCM_MAX_MESSAGE_SIZE`], which receivers enforce anyway.
    pub fn set_max_message_size(&self, bytes: usize) -> Result<(), LcmError> {
        if bytes > LCM_MAX_MESSAGE_SIZE {
            return Err(LcmError::MaxMessageSize {
                requested: bytes,
                limit: LCM_MAX_MESSAGE_SIZE,
            });
        }
        self.inner.max_message_size.store(bytes, Ordering::Relaxed);
        Ok(())
    }

    fn check_size(&self, channel: &str, size: usize) -> Result<(), LcmError> {
        let max = self.max_message_size();
        if size > max {
            return Err(LcmError::MessageTooLarge {
                channel: channel.to_owned(),
                size,
                max,
            });
        }
        Ok(())
    }

    /// Encodes `msg` (into a buffer reused across calls) and publishes it.
    pub fn publish<T: Message>(&self, channel: &str, msg: &T) -> Result<(), LcmError> {
        let c_channel = channel_cstring(channel)?;
        self.check_size(channel, msg.encoded_size())?;
        let mut buf = lock(&self.inner.encode_buf);
        msg.encode_into(&mut buf)
            .map_err(|source| LcmError::Encode {
                channel: channel.to_owned(),
                type_name: T::TYPE_NAME,
                source,
            })?;
        self.check_size(channel, buf.len())?;
        self.publish_checked(&c_channel, channel, &buf)
    }

    /// Publishes already-encoded bytes.
    pub fn publish_raw(&self, channel: &str, data: &[u8]) -> Result<(), LcmError> {
        let c_channel = channel_cstring(channel)?;
        self.check_size(channel, data.len())?;
        self.publish_checked(&c_channel, channel, data)
    }

    fn publish_checked(
        &self,
        c_channel: &CString,
        channel: &str,
        data: &[u8],
    ) -> Result<(), LcmError> {
        // Cannot fail: check_size capped the length at LCM_MAX_MESSAGE_SIZE.
        let len = c_uint::try_from(data.len()).map_err(|_| LcmError::MessageTooLarge {
            channel: channel.to_owned(),
            size: data.len(),
            max: LCM_MAX_MESSAGE_SIZE,
        })?;
        // SAFETY: `ptr` is a live lcm_t; `c_channel` is NUL-terminated and
        // `data` is readable for `len` bytes, both for the whole call (liblcm
        // copies before returning). lcm_publish is internally locked.
        let rc = unsafe {
            ffi::lcm_publish(
                self.inner.ptr(),
                c_channel.as_ptr(),
                data.as_ptr().cast(),
                len,
            )
        };
        if rc != 0 {
            return Err(LcmError::Publish {
                channel: channel.to_owned(),
                url: self.inner.url.clone(),
            });
        }
        Ok(())
    }

    /// Subscribes to channels matching `channel_regex` (a GLib regex,
    /// anchored at both ends), decoding each message as `T`. At most
    /// `capacity` messages are kept; beyond that the oldest are dropped.
    pub fn subscribe<T: Message + Send + 'static>(
        &self,
        channel_regex: &str,
        capacity: usize,
    ) -> Result<Subscription<T>, LcmError> {
        subscription::subscribe_typed(self, channel_regex, capacity)
    }

    /// Like [`Lcm::subscribe`], keeping the raw bytes.
    /// Subscribes with a callback that liblcm runs inside [`Lcm::handle`] for
    /// every message on a matching channel, lending it the received bytes
    /// without a copy: `callback(channel, recv_utime, data)`. For relays and
    /// large messages where the queue's copy matters; otherwise prefer
    /// [`Lcm::subscribe`]. The callback may publish; handling from inside it
    /// is refused with [`LcmError::HandleInCallback`]. A panic in it is
    /// caught and counted ([`CallbackSubscription::panicked`]).
    pub fn subscribe_with<F>(
        &self,
        channel_regex: &str,
        callback: F,
    ) -> Result<CallbackSubscription, LcmError>
    where
        F: FnMut(&str, i64, &[u8]) + Send + 'static,
    {
        subscription::subscribe_callback(self, channel_regex, Box::new(callback))
    }

    pub fn subscribe_raw(
        &self,
        channel_regex: &str,
        capacity: usize,
    ) -> Result<RawSubscription, LcmError> {
        subscription::subscribe_raw(self, channel_regex, capacity)
    }

    /// Waits (without limit) for the next message and dispatches it into
    /// the matching subscriptions' queues.
    pub fn handle(&self) -> Result<(), LcmError> {
        self.inner.refuse_if_dispatching()?;
        let guard = self.inner.acquire(None).expect("no deadline");
        self.inner.handle_locked(&guard, None).map(|_| ())
    }

    /// Like [`Lcm::handle`] but gives up after `timeout` (including time
    /// spent waiting for another thread's handle call); `Ok(true)` if a
    /// message was dispatched. `Duration::ZERO` only handles what is ready.
    pub fn handle_timeout(&self, timeout: Duration) -> Result<bool, LcmError> {
        self.inner.refuse_if_dispatching()?;
        let deadline = Instant::now().checked_add(timeout);
        let Some(guard) = self.inner.acquire(deadline) else {
            return Ok(false);
        };
        let remaining = deadline.map_or(timeout, |d| d.saturating_duration_since(Instant::now()));
        self.inner.handle_locked(&guard, Some(remaining))
    }

    /// The descriptor that becomes readable when a message is ready, for
    /// poll/select loops; then call [`Lcm::handle_timeout`] with zero.
    pub fn fileno(&self) -> RawFd {
        // SAFETY: `ptr` is a live lcm_t; the call only reads a descriptor.
        unsafe { ffi::lcm_get_fileno(self.inner.ptr()) }
    }

    pub(crate) fn inner(&self) -> &Arc<Inner> {
        &self.inner
    }
}

impl AsRawFd for Lcm {
    fn as_raw_fd(&self) -> RawFd {
        self.fileno()
    }
}

impl std::fmt::Debug for Lcm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lcm").field("url", &self.inner.url).finish()
    }
}

/// Validates a channel name for publishing: non-empty, no NUL, at most
/// [`MAX_CHANNEL_LEN`] bytes (longer names are refused by udpm senders and
/// dropped by receivers, so fail the same way on every provider).
fn channel_cstring(channel: &str) -> Result<CString, LcmError> {
    let bad = |reason: String| LcmError::BadChannel {
        channel: channel.to_owned(),
        reason,
    };
    if channel.is_empty() {
        return Err(bad("channel name is empty".into()));
    }
    if channel.len() > MAX_CHANNEL_LEN {
        return Err(bad(format!(
            "channel name is {} bytes; LCM allows at most {MAX_CHANNEL_LEN}",
            channel.len()
        )));
    }
    CString::new(channel).map_err(|_| bad("channel name contains a NUL byte".into()))
}

fn warn_if_recv_buffer_small(url: &str) {
    if !url.starts_with("udpm://") {
        return;
    }
    let Ok(text) = std::fs::read_to_string("/proc/sys/net/core/rmem_max") else {
        return;
    };
    let Ok(rmem_max) = text.trim().parse::<u64>() else {
        return;
    };
    if let Some(warning) = recv_buffer_warning(url, rmem_max) {
        tracing::warn!("{warning}");
    }
}

/// Parses an integer as liblcm's `strtol(value, _, 0)` would for sane
/// input: decimal, `0x` hex or leading-`0` octal.
fn parse_c_integer(s: &str) -> Option<u64> {
    let s = s.trim();
    if let Some(hex) = s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        u64::from_str_radix(hex, 16).ok()
    } else if s.len() > 1 && s.starts_with('0') {
        u64::from_str_radix(&s[1..], 8).ok()
    } else {
        s.parse().ok()
    }
}

/// The warning to give for a `udpm://` URL whose receive buffer the kernel
/// will cap at `rmem_max` (`net.core.rmem_max`) below what large, fragmented
/// messages need; `None` if the URL is fine or not udpm. Pure, for tests.
pub fn recv_buffer_warning(url: &str, rmem_max: u64) -> Option<String> {
    let rest = url.strip_prefix("udpm://")?;
    let mut requested: Option<&str> = None;
    if let Some((_, query)) = rest.split_once('?') {
        // liblcm splits options on both '?' and '&'; the last one wins.
        for option in query.split(['?', '&']) {
            let (key, value) = option.split_once('=').unwrap_or((option, ""));
            if key == "recv_buf_size" {
                requested = Some(value);
            }
        }
    }
    let fix_both = "add recv_buf_size=2097152 to the URL and, as root, run \
                    `sysctl -w net.core.rmem_max=2097152` (persist it in /etc/sysctl.d/)";
    match requested.map(|v| (v, parse_c_integer(v))) {
        Some((value, None)) => Some(format!(
            "LCM URL {url:?}: recv_buf_size={value:?} is not a number, so liblcm keeps the \
             kernel's default receive buffer and large messages (such as camera images) \
             will be dropped; {fix_both}"
        )),
        Some((_, Some(n))) if n > rmem_max => Some(format!(
            "LCM URL {url:?} asks for a {n}-byte receive buffer but net.core.rmem_max is \
             {rmem_max}: the kernel will cap the buffer at {rmem_max} bytes and large \
             (fragmented) messages such as camera images will be dropped; fix it as root \
             with `sysctl -w net.core.rmem_max={n}` (persist it in /etc/sysctl.d/)"
        )),
        Some((_, Some(n))) if n > 0 => None,
        // Absent, or 0 which liblcm treats as "kernel default".
        _ if rmem_max < MIN_SENSIBLE_RMEM_MAX => Some(format!(
            "LCM URL {url:?} sets no recv_buf_size and net.core.rmem_max is only {rmem_max} \
             bytes: the kernel will cap the receive buffer there, and large (fragmented) \
             messages such as camera images will be dropped; {fix_both}"
        )),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warning_when_requested_buffer_exceeds_rmem_max() {
        let w = recv_buffer_warning(DEFAULT_URL, 212_992).expect("should warn");
        assert!(w.contains("212992"), "{w}");
        assert!(w.contains("sysctl -w net.core.rmem_max=2097152"), "{w}");
        assert!(w.contains("dropped"), "{w}");
    }

    #[test]
    fn no_warning_when_rmem_max_is_large_enough() {
        assert_eq!(recv_buffer_warning(DEFAULT_URL, 2_097_152), None);
        assert_eq!(recv_buffer_warning(DEFAULT_URL, 4_194_304), None);
    }

    #[test]
    fn warning_without_recv_buf_size_only_when_rmem_max_small() {
        let url = "udpm://239.255.76.67:7667?ttl=0";
        let w = recv_buffer_warning(url, 212_992).expect("should warn");
        assert!(w.contains("recv_buf_size=2097152"), "{w}");
        assert!(w.contains("sysctl -w net.core.rmem_max="), "{w}");
        assert_eq!(recv_buffer_warning(url, 4 << 20), None);
        assert!(recv_buffer_warning("udpm://", 1000).is_some());
        assert!(recv_buffer_warning("udpm://?recv_buf_size=0", 1000).is_some());
    }

    #[test]
    fn warning_parses_options_like_liblcm() {
        // Hex, '?' separators, last value wins.
        assert!(recv_buffer_warning("udpm://?recv_buf_size=0x200000", 1 << 20).is_some());
        assert_eq!(
            recv_buffer_warning("udpm://?recv_buf_size=0x200000", 2 << 20),
            None
        );
        assert_eq!(
            recv_buffer_warning(
                "udpm://?ttl=0?recv_buf_size=9999999&recv_buf_size=1000",
                2000
            ),
            None
        );
        let w = recv_buffer_warning("udpm://?recv_buf_size=big", 8 << 20).expect("warn");
        assert!(w.contains("not a number"), "{w}");
    }

    #[test]
    fn no_warning_for_other_providers() {
        assert_eq!(recv_buffer_warning("memq://", 1), None);
        assert_eq!(recv_buffer_warning("file:///tmp/x?mode=w", 1), None);
    }

    #[test]
    fn channel_validation() {
        assert!(channel_cstring("CAMERA").is_ok());
        assert!(matches!(
            channel_cstring(""),
            Err(LcmError::BadChannel { .. })
        ));
        assert!(matches!(
            channel_cstring("A\0B"),
            Err(LcmError::BadChannel { .. })
        ));
        let long = "X".repeat(MAX_CHANNEL_LEN + 1);
        let err = channel_cstring(&long).unwrap_err().to_string();
        assert!(err.contains("at most 63"), "{err}");
        assert!(channel_cstring(&long[1..]).is_ok());
    }

    #[test]
    fn ceil_millis_rounds_up_and_clamps() {
        assert_eq!(ceil_millis(Duration::ZERO), 0);
        assert_eq!(ceil_millis(Duration::from_micros(1)), 1);
        assert_eq!(ceil_millis(Duration::from_millis(7)), 7);
        assert_eq!(ceil_millis(Duration::MAX), c_int::MAX);
    }

    #[test]
    fn lcm_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Lcm>();
        check::<RawSubscription>();
    }
}
