//! The integration tests, as modules of one test crate: one binary links Rapier, Clarabel
//! and plotters once (`autotests = false` in Cargo.toml). Scenario and CLI tests drive the
//! binary (`CARGO_BIN_EXE_tactile-grasp`); the others use the library.

mod common;

mod bad_input;
mod cli;
mod closed_loop;
mod fidelity;
mod first_grasp;
mod friction_belief;
mod grasp_search;
mod hand_init;
mod kinematics;
mod lockstep;
mod mjcf;
mod montecarlo;
mod no_alloc;
mod plan;
mod published_studies;
mod rapier_patch;
mod readme_examples;
mod recorded_outputs;
mod refine;
mod replay;
mod scenario_cli;
mod scenario_fuzz;
mod sensor_model;
mod sim_contacts;
mod sim_input;
mod squeeze;
mod survey;
mod tactile;
mod true_slip;
mod wrist;
