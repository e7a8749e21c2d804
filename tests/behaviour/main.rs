//! The behaviour tests: one module (file) per behaviour, all built into one test binary so
//! that a build links one executable instead of one per file.

mod common;

mod admm_early_decision;
mod admm_infeasible;
mod admm_primitives;
mod admm_stall;
mod admm_statuses;
mod admm_torque_test;
mod campaign_shards;
mod classifier_calibration;
mod data_collection;
mod desired_wrench;
mod diverged_prefixes;
mod failed_rollouts;
mod finger_kinematics;
mod goal_search;
mod grip_squeeze;
mod ground_contacts;
mod ground_floor;
mod input_fuzz;
mod inspect_cli;
mod legal_actions;
mod library_commands;
mod mcts_search;
mod mixed_composites;
mod mode_tests_ahead;
mod motion_derivatives;
mod pinch_height;
mod plan_cli;
mod plan_file_validation;
mod policy_network;
mod policy_training;
mod pose_regression;
mod recording;
mod region_defaults;
mod robust_selection;
mod rolling_tips;
mod rollout_novelty;
mod same_seed_same_output;
mod scenario_errors;
mod sequences_left;
mod sim_backends;
mod sim_cli;
mod staged_search;
mod suite_resume;
