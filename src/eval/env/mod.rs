//! The evaluation harness as a vectorised reinforcement-learning environment: [`VecEnv`]
//! steps N episodes of the evaluation model in parallel (rayon), on benchmark courses
//! (replaying `eval`'s episodes exactly) or on random training terrains ([`source`]), with
//! documented reward terms ([`reward`]), same-step autoreset and privileged teacher outputs
//! for distillation ([`vec_env`]). The Python package wraps it as a gymnasium `VectorEnv`.

pub mod reward;
pub mod source;
pub mod vec_env;

pub use reward::{RewardConfig, RewardTerms, TERMS};
pub use source::{Arena, Source, TrainingConfig};
pub use vec_env::{
    outcome_code, Buffers, EnvConfig, ObsKind, ObsSlices, OutputLens, Outputs, VecEnv, ACTION_LEN,
    MAX_ENVS, RUNNING,
};
