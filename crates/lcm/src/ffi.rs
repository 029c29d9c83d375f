//! Hand-written declarations for the parts of liblcm 1.3 (`lcm/lcm.h`,
//! `lcm/eventlog.h`) that this crate uses. Kept private: every call goes
//! through a safe wrapper in this crate.

#![allow(non_camel_case_types)]

use std::marker::{PhantomData, PhantomPinned};
use std::os::raw::{c_char, c_int, c_uint, c_void};

/// Opaque `lcm_t`.
#[repr(C)]
pub struct lcm_t {
    _data: [u8; 0],
    _marker: PhantomData<(*mut u8, PhantomPinned)>,
}

/// Opaque `lcm_subscription_t` (owned by the `lcm_t`).
#[repr(C)]
pub struct lcm_subscription_t {
    _data: [u8; 0],
    _marker: PhantomData<(*mut u8, PhantomPinned)>,
}

/// `lcm_recv_buf_t`: valid only for the duration of a handler call.
#[repr(C)]
pub struct lcm_recv_buf_t {
    pub data: *mut c_void,
    pub data_size: u32,
    pub recv_utime: i64,
    pub lcm: *mut lcm_t,
}

/// `lcm_msg_handler_t`.
pub type lcm_msg_handler_t = unsafe extern "C" fn(
    rbuf: *const lcm_recv_buf_t,
    channel: *const c_char,
    user_data: *mut c_void,
);

/// `lcm_eventlog_t`; its fields are public in the C header too.
#[repr(C)]
pub struct lcm_eventlog_t {
    pub f: *mut libc::FILE,
    pub eventcount: i64,
}

/// `lcm_eventlog_event_t`.
#[repr(C)]
pub struct lcm_eventlog_event_t {
    pub eventnum: i64,
    pub timestamp: i64,
    pub channellen: i32,
    pub datalen: i32,
    pub channel: *mut c_char,
    pub data: *mut c_void,
}

extern "C" {
    pub fn lcm_create(provider: *const c_char) -> *mut lcm_t;
    pub fn lcm_destroy(lcm: *mut lcm_t);
    pub fn lcm_get_fileno(lcm: *mut lcm_t) -> c_int;
    pub fn lcm_subscribe(
        lcm: *mut lcm_t,
        channel: *const c_char,
        handler: lcm_msg_handler_t,
        userdata: *mut c_void,
    ) -> *mut lcm_subscription_t;
    pub fn lcm_unsubscribe(lcm: *mut lcm_t, handler: *mut lcm_subscription_t) -> c_int;
    pub fn lcm_publish(
        lcm: *mut lcm_t,
        channel: *const c_char,
        data: *const c_void,
        datalen: c_uint,
    ) -> c_int;
    pub fn lcm_handle(lcm: *mut lcm_t) -> c_int;
    pub fn lcm_subscription_set_queue_capacity(
        handler: *mut lcm_subscription_t,
        num_messages: c_int,
    ) -> c_int;

    pub fn lcm_eventlog_create(path: *const c_char, mode: *const c_char) -> *mut lcm_eventlog_t;
    pub fn lcm_eventlog_write_event(
        eventlog: *mut lcm_eventlog_t,
        event: *mut lcm_eventlog_event_t,
    ) -> c_int;
    pub fn lcm_eventlog_destroy(eventlog: *mut lcm_eventlog_t);
}
