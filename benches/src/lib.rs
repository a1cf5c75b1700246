//! Holds the criterion benches of the workspace under `benches/benches/`;
//! run them with `cargo bench -p benches`. Shared input generators live here.
