//! Subscriptions: a liblcm callback (the trampoline) that copies each message
//! into a bounded Rust queue, and the handles that read that queue.

use std::collections::VecDeque;
use std::ffi::{c_void, CStr, CString};
use std::os::raw::{c_char, c_int};
use std::panic::{self, AssertUnwindSafe};
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

use crate::{ffi, lock, Inner, Lcm, LcmError, Message, RecvError, Retired, HANDOFF_POLL};

/// A message as delivered to a subscription.
#[derive(Debug, Clone, PartialEq)]
pub struct Received<T> {
    /// The channel it arrived on (the subscription may match several).
    pub channel: String,
    /// When liblcm received it, in microseconds since the Unix epoch.
    pub recv_utime: i64,
    pub message: T,
}

/// What a [`RawSubscription`] yields: the undecoded bytes.
pub type RawMessage = Received<Vec<u8>>;

/// Bounded FIFO shared between the trampoline and the subscription handle.
struct Queue<I> {
    items: Mutex<VecDeque<I>>,
    ready: Condvar,
    capacity: usize,
    dropped: AtomicU64,
    /// Threads blocked in `wait`; `push` notifies only when there are some
    /// (changed under `items`' lock, so no wake-up is missed).
    waiters: AtomicUsize,
}

impl<I> Queue<I> {
    fn new(capacity: usize) -> Self {
        Self {
            items: Mutex::new(VecDeque::with_capacity(capacity.min(64))),
            ready: Condvar::new(),
            capacity,
            dropped: AtomicU64::new(0),
            waiters: AtomicUsize::new(0),
        }
    }

    /// Appends, discarding the oldest item when full: a consumer that fell
    /// behind wants the latest state, not a backlog.
    fn push(&self, item: I) {
        let mut items = lock(&self.items);
        while items.len() >= self.capacity {
            items.pop_front();
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        items.push_back(item);
        let wake = self.waiters.load(Ordering::Relaxed) > 0;
        drop(items);
        if wake {
            self.ready.notify_all();
        }
    }

    fn pop(&self) -> Option<I> {
        lock(&self.items).pop_front()
    }

    fn len(&self) -> usize {
        lock(&self.items).len()
    }

    /// Waits up to `timeout` for the queue to become non-empty.
    fn wait(&self, timeout: Duration) {
        let items = lock(&self.items);
        self.waiters.fetch_add(1, Ordering::Relaxed);
        let items = self
            .ready
            .wait_timeout_while(items, timeout, |items| items.is_empty())
            .unwrap_or_else(PoisonError::into_inner)
            .0;
        self.waiters.fetch_sub(1, Ordering::Relaxed);
        drop(items);
    }
}

/// The userdata registered with liblcm for one subscription.
struct Sink<I> {
    queue: Arc<Queue<I>>,
    convert: fn(&str, i64, &[u8]) -> I,
}

/// The `lcm_msg_handler_t` for every subscription with item type `I`.
///
/// # Safety
/// Only for liblcm to call, with `user` the `Sink<I>` registered alongside.
unsafe extern "C" fn trampoline<I: Send + 'static>(
    rbuf: *const ffi::lcm_recv_buf_t,
    channel: *const c_char,
    user: *mut c_void,
) {
    if user.is_null() {
        return;
    }
    // SAFETY: `user` is the `Sink<I>` that `subscribe_core` registered with
    // this very instantiation of the trampoline. It is freed only after
    // lcm_unsubscribe and while no lcm_handle runs (`Inner::retire`), so it
    // is alive for every call liblcm makes.
    let sink = unsafe { &*user.cast::<Sink<I>>() };
    // No panic may unwind into C; anything unexpected counts as a drop.
    let outcome = panic::catch_unwind(AssertUnwindSafe(|| {
        if rbuf.is_null() || channel.is_null() {
            return false;
        }
        // SAFETY: both pointers come from liblcm for this call; the
        // bytes are copied (converted) before returning.
        let (channel, recv_utime, data) = unsafe { received(rbuf, channel) };
        let item = (sink.convert)(&channel, recv_utime, data);
        sink.queue.push(item);
        true
    }));
    match outcome {
        Ok(true) => {}
        Ok(false) => {
            sink.queue.dropped.fetch_add(1, Ordering::Relaxed);
        }
        Err(payload) => {
            sink.queue.dropped.fetch_add(1, Ordering::Relaxed);
            // Dropping the payload could itself panic; leak it instead.
            std::mem::forget(payload);
        }
    }
}

/// The channel, receive time and bytes of a message liblcm hands a handler.
///
/// # Safety
/// `rbuf` and `channel` must be the non-null pointers liblcm passed to the
/// handler now running; the results must not outlive that call.
unsafe fn received<'a>(
    rbuf: *const ffi::lcm_recv_buf_t,
    channel: *const c_char,
) -> (std::borrow::Cow<'a, str>, i64, &'a [u8]) {
    // SAFETY: per the contract, a receive buffer valid for this call.
    let rbuf = unsafe { &*rbuf };
    let data: &[u8] = if rbuf.data.is_null() || rbuf.data_size == 0 {
        &[]
    } else {
        // SAFETY: liblcm guarantees `data` holds `data_size` readable bytes
        // for the duration of the call.
        unsafe { std::slice::from_raw_parts(rbuf.data.cast::<u8>(), rbuf.data_size as usize) }
    };
    // SAFETY: liblcm passes the NUL-terminated channel name, valid for the call.
    let channel = unsafe { CStr::from_ptr(channel) }.to_string_lossy();
    (channel, rbuf.recv_utime, data)
}

/// Frees a `Sink<I>` allocated by `subscribe_core`.
///
/// # Safety
/// `p` must come from `Box::into_raw(Box<Sink<I>>)` and be unreachable by liblcm.
unsafe fn free_sink<I>(p: *mut c_void) {
    // SAFETY: per the contract, `p` is an unaliased `Box<Sink<I>>` pointer.
    drop(unsafe { Box::from_raw(p.cast::<Sink<I>>()) });
}

fn convert_raw(channel: &str, recv_utime: i64, data: &[u8]) -> RawMessage {
    Received {
        channel: channel.to_owned(),
        recv_utime,
        message: data.to_vec(),
    }
}

fn convert_typed<T: Message>(
    channel: &str,
    recv_utime: i64,
    data: &[u8],
) -> Result<Received<T>, RecvError> {
    match panic::catch_unwind(|| T::decode(data)) {
        Ok(Ok(message)) => Ok(Received {
            channel: channel.to_owned(),
            recv_utime,
            message,
        }),
        Ok(Err(error)) => Err(RecvError::Decode {
            channel: channel.to_owned(),
            error,
        }),
        Err(payload) => {
            std::mem::forget(payload);
            Err(RecvError::DecodePanicked {
                channel: channel.to_owned(),
                type_name: T::TYPE_NAME,
            })
        }
    }
}

/// The untyped part of a subscription.
struct SubCore<I: Send + 'static> {
    lcm: Arc<Inner>,
    sub: NonNull<ffi::lcm_subscription_t>,
    /// From `Box::into_raw`; kept raw because liblcm aliases it.
    sink: *mut Sink<I>,
    queue: Arc<Queue<I>>,
    pattern: String,
}

// SAFETY: `sub` and `sink` are only used in `Drop`, which hands them to
// `Inner::retire` (unsubscribing is internally locked in liblcm, and the
// free happens under the handle lock). Everything else is `Send + Sync`
// given `I: Send`.
unsafe impl<I: Send + 'static> Send for SubCore<I> {}
// SAFETY: `&self` methods touch only the `Arc<Queue<I>>` (a Mutex) and the
// `Arc<Inner>` (itself Sync), never the raw pointers.
unsafe impl<I: Send + 'static> Sync for SubCore<I> {}

fn subscribe_core<I: Send + 'static>(
    lcm: &Lcm,
    pattern: &str,
    capacity: usize,
    convert: fn(&str, i64, &[u8]) -> I,
) -> Result<SubCore<I>, LcmError> {
    if capacity == 0 {
        return Err(LcmError::ZeroCapacity {
            pattern: pattern.to_owned(),
        });
    }
    let c_pattern = CString::new(pattern).map_err(|_| LcmError::BadChannel {
        channel: pattern.to_owned(),
        reason: "channel pattern contains a NUL byte".into(),
    })?;
    let inner = lcm.inner();
    let queue = Arc::new(Queue::new(capacity));
    let sink = Box::into_raw(Box::new(Sink {
        queue: Arc::clone(&queue),
        convert,
    }));
    // SAFETY: `inner.ptr()` is a live lcm_t; `c_pattern` is NUL-terminated
    // and liblcm copies it; `trampoline::<I>` matches `sink`'s type, and the
    // sink stays allocated until after unsubscription (see `SubCore::drop`).
    let sub = unsafe {
        ffi::lcm_subscribe(
            inner.ptr(),
            c_pattern.as_ptr(),
            trampoline::<I>,
            sink.cast::<c_void>(),
        )
    };
    let Some(sub) = NonNull::new(sub) else {
        // SAFETY: lcm_subscribe failed and so kept no reference to `sink`,
        // which came from Box::into_raw just above.
        unsafe { free_sink::<I>(sink.cast()) };
        return Err(LcmError::Subscribe {
            pattern: pattern.to_owned(),
            url: inner.url.clone(),
        });
    };
    let c_capacity = c_int::try_from(capacity).unwrap_or(c_int::MAX);
    // SAFETY: `sub` is a live subscription of this lcm_t; the call is
    // guarded by liblcm's internal mutex.
    unsafe { ffi::lcm_subscription_set_queue_capacity(sub.as_ptr(), c_capacity) };
    Ok(SubCore {
        lcm: Arc::clone(inner),
        sub,
        sink,
        queue,
        pattern: pattern.to_owned(),
    })
}

impl<I: Send + 'static> SubCore<I> {
    fn recv_timeout(&self, lcm: &Lcm, timeout: Duration) -> Result<Option<I>, LcmError> {
        if !Arc::ptr_eq(&self.lcm, lcm.inner()) {
            return Err(LcmError::ForeignLcm {
                pattern: self.pattern.clone(),
                url: lcm.url().to_owned(),
            });
        }
        self.lcm.refuse_if_dispatching()?;
        let deadline = Instant::now().checked_add(timeout);
        loop {
            if let Some(item) = self.queue.pop() {
                return Ok(Some(item));
            }
            let remaining = match deadline {
                Some(d) => d.saturating_duration_since(Instant::now()),
                None => Duration::MAX,
            };
            match self.lcm.try_acquire() {
                Some(guard) => {
                    self.lcm.handle_locked(&guard, Some(remaining))?;
                }
                // Another thread is dispatching (perhaps into our queue):
                // wait for it, and re-check now and then in case it stops.
                None => self.queue.wait(remaining.min(HANDOFF_POLL)),
            }
            if remaining.is_zero() {
                return Ok(self.queue.pop());
            }
        }
    }
}

impl<I: Send + 'static> Drop for SubCore<I> {
    fn drop(&mut self) {
        self.lcm.retire(Retired {
            sub: self.sub,
            userdata: self.sink.cast(),
            free: free_sink::<I>,
        });
    }
}

macro_rules! queue_methods {
    ($item:ty) => {
        /// Takes the oldest queued item without waiting or dispatching.
        pub fn try_recv(&self) -> Option<$item> {
            self.core.queue.pop()
        }

        /// Returns the oldest queued item, calling [`Lcm::handle_timeout`]
        /// (or, while another thread handles, waiting for it) until one
        /// arrives or `timeout` passes. `lcm` must be the instance this
        /// subscription was made on.
        pub fn recv_timeout(
            &self,
            lcm: &Lcm,
            timeout: Duration,
        ) -> Result<Option<$item>, LcmError> {
            self.core.recv_timeout(lcm, timeout)
        }

        /// How many items were discarded because the queue was full (the
        /// oldest go first). Messages liblcm drops before dispatch are not
        /// counted here.
        pub fn dropped(&self) -> u64 {
            self.core.queue.dropped.load(Ordering::Relaxed)
        }

        /// Items waiting in the queue.
        pub fn len(&self) -> usize {
            self.core.queue.len()
        }

        pub fn is_empty(&self) -> bool {
            self.len() == 0
        }

        /// The queue bound given at subscription.
        pub fn capacity(&self) -> usize {
            self.core.queue.capacity
        }

        /// The channel regex given at subscription.
        pub fn pattern(&self) -> &str {
            &self.core.pattern
        }
    };
}

/// A typed subscription. Dropping it unsubscribes; if another thread is
/// inside a handle call at that moment (possibly running this very
/// subscription's callback), liblcm is told when that call returns, and
/// the callback state is freed only then.
///
/// Items are `Err` when a message on a matching channel does not decode as
/// `T` (wrong fingerprint, truncated body...), so mismatches are visible.
pub struct Subscription<T: Message + Send + 'static> {
    core: SubCore<Result<Received<T>, RecvError>>,
}

impl<T: Message + Send + 'static> Subscription<T> {
    queue_methods!(Result<Received<T>, RecvError>);
}

impl<T: Message + Send + 'static> std::fmt::Debug for Subscription<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Subscription")
            .field("type", &T::TYPE_NAME)
            .field("pattern", &self.core.pattern)
            .field("queued", &self.len())
            .field("dropped", &self.dropped())
            .finish()
    }
}

/// An untyped subscription yielding raw bytes. Dropping it unsubscribes
/// (see [`Subscription`] for when exactly).
pub struct RawSubscription {
    core: SubCore<RawMessage>,
}

impl RawSubscription {
    queue_methods!(RawMessage);
}

impl std::fmt::Debug for RawSubscription {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawSubscription")
            .field("pattern", &self.core.pattern)
            .field("queued", &self.len())
            .field("dropped", &self.dropped())
            .finish()
    }
}

pub(crate) fn subscribe_typed<T: Message + Send + 'static>(
    lcm: &Lcm,
    pattern: &str,
    capacity: usize,
) -> Result<Subscription<T>, LcmError> {
    Ok(Subscription {
        core: subscribe_core(lcm, pattern, capacity, convert_typed::<T>)?,
    })
}

pub(crate) fn subscribe_raw(
    lcm: &Lcm,
    pattern: &str,
    capacity: usize,
) -> Result<RawSubscription, LcmError> {
    Ok(RawSubscription {
        core: subscribe_core(lcm, pattern, capacity, convert_raw)?,
    })
}

/// A callback subscription's handler: `(channel, recv_utime, data)`.
pub(crate) type Callback = Box<dyn FnMut(&str, i64, &[u8]) + Send>;

/// What a callback subscription registers with liblcm.
struct CallbackSink {
    /// Only one thread dispatches at a time (the handle gate), so the lock
    /// is never contended; it makes the `FnMut` callable through `&self`.
    callback: Mutex<Callback>,
    panicked: AtomicU64,
}

/// The `lcm_msg_handler_t` of callback subscriptions.
///
/// # Safety
/// Only for liblcm to call, with `user` the `CallbackSink` registered alongside.
unsafe extern "C" fn callback_trampoline(
    rbuf: *const ffi::lcm_recv_buf_t,
    channel: *const c_char,
    user: *mut c_void,
) {
    if user.is_null() || rbuf.is_null() || channel.is_null() {
        return;
    }
    // SAFETY: `user` is the `CallbackSink` registered with this trampoline;
    // it is freed only after unsubscription while no lcm_handle runs.
    let sink = unsafe { &*user.cast::<CallbackSink>() };
    // SAFETY: both pointers come from liblcm for this call, and the slice is
    // only lent to the callback within it.
    let (channel, recv_utime, data) = unsafe { received(rbuf, channel) };
    let outcome = panic::catch_unwind(AssertUnwindSafe(|| {
        let mut callback = lock(&sink.callback);
        (callback)(&channel, recv_utime, data);
    }));
    if let Err(payload) = outcome {
        sink.panicked.fetch_add(1, Ordering::Relaxed);
        std::mem::forget(payload);
    }
}

/// # Safety
/// `p` must come from `Box::into_raw(Box<CallbackSink>)` and be unreachable by liblcm.
unsafe fn free_callback_sink(p: *mut c_void) {
    // SAFETY: per the contract, `p` is an unaliased `Box<CallbackSink>` pointer.
    drop(unsafe { Box::from_raw(p.cast::<CallbackSink>()) });
}

/// A subscription whose callback runs inside handle calls (see
/// [`Lcm::subscribe_with`]). Dropping it unsubscribes, with the same care
/// as [`Subscription`] when another thread is dispatching.
pub struct CallbackSubscription {
    lcm: Arc<Inner>,
    sub: NonNull<ffi::lcm_subscription_t>,
    sink: *mut CallbackSink,
    pattern: String,
}

// SAFETY: the raw pointers are used only in `Drop` (handed to
// `Inner::retire`) and `panicked` (an atomic read through a sink that lives
// as long as `self`); the callback itself is `Send`.
unsafe impl Send for CallbackSubscription {}
// SAFETY: `&self` methods only read the atomic counter and the pattern.
unsafe impl Sync for CallbackSubscription {}

impl CallbackSubscription {
    /// How many times the callback panicked (each panic is caught).
    pub fn panicked(&self) -> u64 {
        // SAFETY: the sink is freed only after `self` is dropped.
        unsafe { &*self.sink }.panicked.load(Ordering::Relaxed)
    }

    /// The channel regex given at subscription.
    pub fn pattern(&self) -> &str {
        &self.pattern
    }
}

impl Drop for CallbackSubscription {
    fn drop(&mut self) {
        self.lcm.retire(Retired {
            sub: self.sub,
            userdata: self.sink.cast(),
            free: free_callback_sink,
        });
    }
}

impl std::fmt::Debug for CallbackSubscription {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CallbackSubscription")
            .field("pattern", &self.pattern)
            .field("panicked", &self.panicked())
            .finish()
    }
}

pub(crate) fn subscribe_callback(
    lcm: &Lcm,
    pattern: &str,
    callback: Callback,
) -> Result<CallbackSubscription, LcmError> {
    let c_pattern = CString::new(pattern).map_err(|_| LcmError::BadChannel {
        channel: pattern.to_owned(),
        reason: "channel pattern contains a NUL byte".into(),
    })?;
    let inner = lcm.inner();
    let sink = Box::into_raw(Box::new(CallbackSink {
        callback: Mutex::new(callback),
        panicked: AtomicU64::new(0),
    }));
    // SAFETY: `inner.ptr()` is a live lcm_t; liblcm copies the pattern;
    // `callback_trampoline` matches `sink`'s type, and the sink stays
    // allocated until after unsubscription (see `Drop`).
    let sub = unsafe {
        ffi::lcm_subscribe(
            inner.ptr(),
            c_pattern.as_ptr(),
            callback_trampoline,
            sink.cast::<c_void>(),
        )
    };
    let Some(sub) = NonNull::new(sub) else {
        // SAFETY: lcm_subscribe failed, so liblcm kept no reference to `sink`.
        unsafe { free_callback_sink(sink.cast()) };
        return Err(LcmError::Subscribe {
            pattern: pattern.to_owned(),
            url: inner.url.clone(),
        });
    };
    Ok(CallbackSubscription {
        lcm: Arc::clone(inner),
        sub,
        sink,
        pattern: pattern.to_owned(),
    })
}
