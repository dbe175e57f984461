//! facepem's integration tests: one binary, one module per area.

mod alignment;
mod arkit;
mod bad_input;
mod byo;
mod c3d_files;
mod c3d_interop;
mod cli;
mod common;
mod corpus;
mod edit;
mod facepem;
mod fidelity;
mod formats;
mod fuzz;
mod gltf;
mod grid;
mod metric;
mod plsr;
mod preprocess;
mod reliability;
mod robustness;
mod study;
mod synthesis;
mod view;
