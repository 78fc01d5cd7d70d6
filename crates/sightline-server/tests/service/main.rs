//! The service's integration tests, one test binary (each binary links the whole of tokio,
//! axum and Zenoh again: BENCHMARKS.md, "CI").

mod applications;
mod browser;
mod common;
mod faults;
mod limits;
mod server;
#[cfg(feature = "zenoh")]
mod zenoh_transport;
