//! Physics-in-the-loop integration tests over whole scenarios live in
//! `tests/tests/`; this library will hold their shared fixtures once the
//! closed loop exists.
