//! The crate's integration tests, in one test binary: each file under `tests/` used to be
//! its own binary, and each linked faer with thin LTO again (about 45 s apiece on two cores).

mod fuzz;
mod golden;
mod live_no_alloc;
