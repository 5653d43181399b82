//! Integration tests: physics against the paper and closed forms, and the CLI.

mod cli;
mod common;
mod corpus;
mod dataset;
mod fit;
mod fuzz_corpus;
mod ingest;
mod physics;
mod roundtrip;
