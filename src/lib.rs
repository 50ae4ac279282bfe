//! Root package: hosts the integration tests in tests/.
