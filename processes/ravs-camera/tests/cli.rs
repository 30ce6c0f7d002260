//! The binary refuses a bad configuration precisely (and `cargo test` builds it for the
//! end-to-end tests in `tests/`).

#[test]
fn a_bad_config_is_refused_with_a_precise_message() {
    ravs_tests::refuses_a_bad_config(env!("CARGO_BIN_EXE_ravs-camera"));
}
