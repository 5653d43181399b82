//! Integration tests: physics against the paper and closed forms, the CLI, and `run`
//! (incremental, atomic, killed, full disk).

mod cli;
mod common;
mod corpus;
mod dataset;
mod design;
mod diagnose;
mod extensions;
mod fit;
mod fuzz_corpus;
mod ingest;
mod lab;
mod layers;
mod physics;
mod readme;
mod report;
mod roundtrip;
mod run;
mod tables;
