//! Learning to search (paper III-A-5, III-A-6, IV-D; SPEC §5): self-play data, the networks,
//! their training, model files, and the learned [`crate::plan::policy::PolicyValue`].
//!
//! The goal-conditioned policy-value network and the value classifier run on candle (CPU). The
//! modules depend one way: `records` (settings and summaries a model file keeps) sits below
//! `model` (files and the guide), `data` (collection, optionally guided by a model) and `train`
//! (which reads data and writes models).

pub mod calibration;
pub mod completion;
pub mod data;
pub mod error;
pub mod features;
pub mod infer;
pub mod model;
pub mod net;
pub mod recalibration;
pub mod records;
pub mod tasks;
pub mod train;

pub use data::{Dataset, Sample, TaskRecord, collect};
pub use error::{DataFault, LearnError, ModelFault, ParameterFault};
pub use model::{Learned, Model, Prediction, load_guide};
pub use net::NetConfig;
pub use records::{CollectSettings, DataSummary, FitReport, StartModel, TrainSettings};
pub use train::{EpochLog, fine_tune, train};
