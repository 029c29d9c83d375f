//! `Lcm::from_env` in its own test binary (own process), since it changes
//! the environment. The URL is memq://, never udpm.

use lcm::{Lcm, URL_ENV};

#[test]
fn from_env_and_empty_url_use_lcm_default_url() {
    std::env::set_var(URL_ENV, "memq://");
    // Never fall through to the udpm default in a test.
    assert_eq!(std::env::var(URL_ENV).as_deref(), Ok("memq://"));
    assert_eq!(Lcm::from_env().unwrap().url(), "memq://");
    assert_eq!(Lcm::new("").unwrap().url(), "memq://");
}
